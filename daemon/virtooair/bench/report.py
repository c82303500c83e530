"""Render benchmark results: a terminal table per group and a JSON document."""
from __future__ import annotations

import json
import platform
import time
from pathlib import Path

from . import Result


def _fmt(x: float) -> str:
    if x != x:  # NaN
        return "-"
    return f"{x:.1f}" if abs(x) >= 10 else f"{x:.3g}"


def to_dict(results: list[Result]) -> dict:
    by_name = {(r.group, r.name): r for r in results}
    out = []
    for r in results:
        st = r.stats()
        d = {"group": r.group, "name": r.name, "unit": r.unit, **st, "target": r.target,
             "target_ok": r.target_ok, **{k: v for k, v in r.extra.items() if k != "quantiles"}}
        if r.baseline and (r.group, r.baseline) in by_name and st.get("n"):
            b = by_name[(r.group, r.baseline)].stats()
            if b.get("n") and st["median"] > 0 and st["p99"] > 0:
                d["baseline"] = r.baseline
                d["baseline_over_this_median"] = b["median"] / st["median"]
                d["baseline_over_this_p99"] = b["p99"] / st["p99"]
        out.append(d)
    return {"when": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "host": platform.node(),
            "python": platform.python_version(), "cpus": __import__("os").cpu_count(), "results": out}


def print_tables(doc: dict) -> None:
    groups: dict[str, list[dict]] = {}
    for d in doc["results"]:
        groups.setdefault(d["group"], []).append(d)
    for g, rows in groups.items():
        print(f"\n== {g} ==")
        head = (f"{'benchmark':<38} {'unit':>4} {'n':>6} {'median':>9} {'p90':>9} {'p99':>9} {'max':>9}  "
                f"{'vs baseline':<22} target")
        print(head)
        print("-" * len(head))
        for d in rows:
            if not d.get("n"):
                print(f"{d['name']:<38} {'':>4} {0:>6}  (no samples)")
                continue
            ratio = ""
            if "baseline" in d:
                ratio = f"{d['baseline_over_this_p99']:.1f}x lower p99"
            ok = "" if d["target_ok"] is None else (" OK" if d["target_ok"] else " MISSED")
            print(f"{d['name']:<38} {d['unit']:>4} {d['n']:>6} {_fmt(d['median']):>9} {_fmt(d['p90']):>9} "
                  f"{_fmt(d['p99']):>9} {_fmt(d['max']):>9}  {ratio:<22} {d['target']}{ok}")


def write_json(doc: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1) + "\n")
