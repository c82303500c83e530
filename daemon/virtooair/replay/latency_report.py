"""Latency report of a replay: terminal table, JSON, self-contained HTML, budget gate.

Sources of numbers, and how exact they are:

* end to end, sample -> publish: every published frame's ``t_pub - t_sample`` (exact,
  both CLOCK_MONOTONIC on this host); sample -> subscriber adds ZeroMQ delivery to a
  Python subscriber in the replay process;
* per stage and camera frame -> legs published: the stages' fixed-bucket histograms
  in the telemetry table, so quantiles are interpolated inside a bucket the way
  Prometheus's histogram_quantile does (marked ``"bucketed": true``) and ``max`` is
  the upper edge of the highest non-empty bucket;
* frames dropped: samples injected but not published, ZeroMQ refusals, ring overruns,
  and seq gaps / frames missing at the subscriber.
"""
from __future__ import annotations

import html
import json
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..shm.telemetry import BUCKETS, COUNTERS, HISTOGRAMS
from .collect import Frames

STATS = ("p50", "p90", "p99", "max", "mean")
_HIST_LABEL = {"stage": "input -> output", "publish": "sample -> publish", "camera": "camera frame -> legs"}


def exact_stats(ms: np.ndarray) -> dict[str, float] | None:
    if ms.size == 0:
        return None
    return {"n": int(ms.size), "p50": float(np.percentile(ms, 50)), "p90": float(np.percentile(ms, 90)),
            "p99": float(np.percentile(ms, 99)), "max": float(ms.max()), "mean": float(ms.mean())}


def bucket_quantile(q: float, counts: np.ndarray) -> float:
    """histogram_quantile over BUCKETS (+Inf last), in seconds."""
    total = counts.sum()
    if total == 0:
        return float("nan")
    edges = (0.0,) + BUCKETS
    rank, cum = q * total, 0
    for i, n in enumerate(counts):
        if cum + n >= rank and n > 0:
            if i >= len(BUCKETS):
                return BUCKETS[-1]
            return edges[i] + (edges[i + 1] - edges[i]) * (rank - cum) / n
        cum += n
    return BUCKETS[-1]


def bucket_stats(counts: np.ndarray, total_s: float) -> dict[str, Any] | None:
    n = int(counts.sum())
    if n == 0:
        return None
    top = int(np.flatnonzero(counts)[-1])
    mx = BUCKETS[top] if top < len(BUCKETS) else float("inf")
    return {"n": n, **{k: bucket_quantile(q, counts) * 1e3 for k, q in (("p50", .5), ("p90", .9), ("p99", .99))},
            "max": mx * 1e3, "mean": total_s / n * 1e3, "bucketed": True}


def stage_table(rows: np.ndarray) -> dict[str, dict]:
    out = {}
    for r in rows:
        name = bytes(r["name"]).decode()
        if not name:
            continue
        hists = {}
        for hi, h in enumerate(HISTOGRAMS):
            st = bucket_stats(np.asarray(r["hist_buckets"][hi]), float(r["hist_sum"][hi]))
            if st is not None:
                hists[h] = st
        out[name] = {"latency_ms": hists, "counters": {c: int(r["counters"][i]) for i, c in enumerate(COUNTERS)},
                     "restarts": int(r["restarts"])}
    return out


def build(frames: Frames, rows: np.ndarray, session: dict[str, Any], wall_s: float) -> dict[str, Any]:
    stages = stage_table(rows)
    injected = sum(s["counters"]["frames_out"] for n, s in stages.items() if n == "tracking")
    published = sum(s["counters"]["published"] for s in stages.values())
    order = np.argsort(frames.seq, kind="stable")
    seq = frames.seq[order]
    held = int(getattr(frames, "held", 0))
    # seq numbers of held (STALE_INPUT) frames are not gaps: those frames arrived, left out on purpose
    gaps = max(0, (int(np.clip(np.diff(seq) - 1, 0, None).sum()) if seq.size > 1 else 0) - held)
    pub_ms = (frames.t_pub - frames.t_sample)[order] * 1e-6
    recv_ms = (frames.t_recv - frames.t_sample)[order] * 1e-6
    cam = [s["latency_ms"]["camera"] for s in stages.values() if "camera" in s["latency_ms"]]
    return {
        "session": session,
        "run": {"wall_s": wall_s, "samples_injected": injected, "frames_published": published,
                "frames_received": int(seq.size), "held_frames": held, "undecodable": frames.bad,
                "publish_rate_hz": published / wall_s if wall_s > 0 else 0.0},
        "end_to_end": {"sample_to_publish_ms": exact_stats(pub_ms), "sample_to_subscriber_ms": exact_stats(recv_ms)},
        "camera_to_legs_ms": cam[0] if cam else None,
        "dropped": {
            "not_published": max(0, injected - published),
            "zmq_refused": sum(s["counters"]["dropped"] for s in stages.values()),
            "ring_overruns": sum(s["counters"]["overruns"] for s in stages.values()),
            "subscriber_seq_gaps": gaps,
            "subscriber_missing": max(0, published - int(seq.size)),
        },
        "stages": stages,
        "series": {"t_s": (((frames.t_sample[order] - frames.t_sample[order].min()) * 1e-9).round(6).tolist()
                           if seq.size else []),
                   "sample_to_publish_ms": pub_ms.round(5).tolist()},
    }


def total_dropped(rep: dict[str, Any]) -> int:
    d = rep["dropped"]
    return d["not_published"] + d["zmq_refused"] + d["ring_overruns"]


# ---- budgets ---------------------------------------------------------------------------
_UNITS = {"ns": 1e-6, "us": 1e-3, "µs": 1e-3, "ms": 1.0, "s": 1e3}
_BUDGET_RE = re.compile(r"^(?:(?P<scope>[a-z_][a-z0-9_-]*)\.)?(?P<stat>p50|p90|p99|max|mean|dropped)="
                        r"(?P<val>[0-9]*\.?[0-9]+)(?P<unit>ns|us|µs|ms|s)?$")


@dataclass(frozen=True)
class Budget:
    scope: str  # e2e | subscriber | camera | <stage name>
    stat: str
    limit: float  # ms, or a count for "dropped"
    text: str


def parse_budgets(texts: list[str]) -> list[Budget]:
    """``p99=1ms``, ``max=5ms``, ``fusion.p99=500us``, ``camera.p90=40ms``, ``dropped=0``
    (comma-separated or repeated); raises ValueError naming the bad one."""
    out = []
    for t in (x.strip() for text in texts for x in text.split(",")):
        if not t:
            continue
        m = _BUDGET_RE.match(t)
        if not m:
            raise ValueError(f"budget {t!r}: expected [SCOPE.]STAT=VALUE[UNIT], e.g. p99=1ms, fusion.max=2ms, "
                             "dropped=0 (STAT: p50 p90 p99 max mean dropped; UNIT: ns us ms s)")
        stat, unit = m["stat"], m["unit"]
        if stat == "dropped" and unit:
            raise ValueError(f"budget {t!r}: dropped is a count, without unit")
        if stat != "dropped" and not unit:
            raise ValueError(f"budget {t!r}: give a unit (ns, us, ms, s)")
        limit = float(m["val"]) * (_UNITS[unit] if unit else 1.0)
        out.append(Budget(m["scope"] or "e2e", stat, limit, t))
    return out


def check(rep: dict[str, Any], budgets: list[Budget]) -> list[dict[str, Any]]:
    res = []
    for b in budgets:
        if b.stat == "dropped":
            val: float | None = float(total_dropped(rep))
        else:
            if b.scope == "e2e":
                st = rep["end_to_end"]["sample_to_publish_ms"]
            elif b.scope == "subscriber":
                st = rep["end_to_end"]["sample_to_subscriber_ms"]
            elif b.scope == "camera":
                st = rep["camera_to_legs_ms"]
            else:
                stage = rep["stages"].get(b.scope, {}).get("latency_ms", {})
                st = stage.get("stage")
            val = None if st is None else st[b.stat]
        ok = val is not None and val <= b.limit
        res.append({"budget": b.text, "value": val, "limit": b.limit, "ok": ok,
                    "why": "" if val is not None else f"no {b.scope} measurements in this run"})
    return res


# ---- rendering ------------------------------------------------------------------------
def _f(x: float | None) -> str:
    if x is None or x != x:
        return "-"
    if x == float("inf"):
        return ">1000"
    return f"{x:.3f}" if x < 10 else f"{x:.1f}"


def table(rep: dict[str, Any]) -> str:
    lines = []
    s, r = rep["session"], rep["run"]
    lines.append(f"replay of {s.get('file')} ({s.get('samples')} samples, {s.get('duration_s', 0):.1f} s recorded) "
                 f"at speed {s.get('speed')}: {r['wall_s']:.2f} s, {r['frames_published']} published "
                 f"({r['publish_rate_hz']:.0f}/s), {r['frames_received']} received"
                 + (f" (+{r['held_frames']} held re-sends, not counted)" if r.get("held_frames") else ""))
    head = f"{'latency (ms)':<44} {'n':>7} {'p50':>8} {'p90':>8} {'p99':>8} {'max':>8}"
    lines += [head, "-" * len(head)]

    def row(label: str, st: dict | None) -> None:
        if st is None:
            lines.append(f"{label:<44} {'0':>7}  (none)")
        else:
            lines.append(f"{label:<44} {st['n']:>7} {_f(st['p50']):>8} {_f(st['p90']):>8} {_f(st['p99']):>8} "
                         f"{_f(st['max']):>8}")
    e = rep["end_to_end"]
    row("end to end: sample -> publish", e["sample_to_publish_ms"])
    row("end to end: sample -> subscriber", e["sample_to_subscriber_ms"])
    if rep["camera_to_legs_ms"] is not None:
        row("camera frame -> legs published (bucketed)", rep["camera_to_legs_ms"])
    for name, st in rep["stages"].items():
        for h, v in st["latency_ms"].items():
            row(f"stage {name}: {_HIST_LABEL.get(h, h)} (bucketed)", v)
    d = rep["dropped"]
    lines.append(f"dropped: {d['not_published']} not published, {d['zmq_refused']} refused by ZeroMQ, "
                 f"{d['ring_overruns']} ring overruns; at the subscriber {d['subscriber_seq_gaps']} seq gaps, "
                 f"{d['subscriber_missing']} missing")
    for c in rep.get("budget", {}).get("checks", []):
        lines.append(f"budget {c['budget']:<20} {'OK' if c['ok'] else 'EXCEEDED'}  value {_f(c['value'])} "
                     f"limit {_f(c['limit'])} {c['why']}")
    return "\n".join(lines)


def to_json(rep: dict[str, Any]) -> str:
    def clean(o: Any) -> Any:
        if isinstance(o, float) and (o != o or o in (float("inf"), float("-inf"))):
            return None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, list):
            return [clean(v) for v in o]
        return o
    return json.dumps(clean(rep), indent=1) + "\n"


def _svg_series(t: np.ndarray, y: np.ndarray, w: int = 860, h: int = 260) -> str:
    pad_l, pad_b, pad_t, pad_r = 56, 30, 12, 30
    if t.size == 0:
        return f'<svg width="{w}" height="{h}"><text x="20" y="40">no frames</text></svg>'
    # Keep spikes when downsampling: min and max of each pixel column.
    cols = min(t.size, w - pad_l - pad_r)
    idx = np.minimum(((t - t.min()) / max(np.ptp(t), 1e-9) * (cols - 1)).astype(int), cols - 1)
    lo = np.full(cols, np.inf)
    hi = np.full(cols, -np.inf)
    np.minimum.at(lo, idx, y)
    np.maximum.at(hi, idx, y)
    keep = np.isfinite(lo)
    ymax = float(np.percentile(y, 99.9)) * 1.15 or 1.0
    ymax = max(ymax, float(y.max()) if y.max() < 3 * ymax else ymax)
    X = lambda c: pad_l + c * (w - pad_l - pad_r) / max(cols - 1, 1)  # noqa: E731
    Y = lambda v: pad_t + (h - pad_t - pad_b) * (1 - min(v, ymax) / ymax)  # noqa: E731
    pts = []
    for c in np.flatnonzero(keep):
        pts.append(f"{X(c):.1f},{Y(lo[c]):.1f}")
        pts.append(f"{X(c):.1f},{Y(hi[c]):.1f}")
    grid = "".join(f'<line x1="{pad_l}" x2="{w - pad_r}" y1="{Y(v):.1f}" y2="{Y(v):.1f}" stroke="#ddd"/>'
                   f'<text x="{pad_l - 6}" y="{Y(v) + 4:.1f}" text-anchor="end" font-size="11">{v:.3g}</text>'
                   for v in np.linspace(0, ymax, 5))
    t_end = float(np.ptp(t))
    xt = "".join(f'<text x="{pad_l + f * (w - pad_l - pad_r):.1f}" y="{h - 8}" text-anchor="middle" '
                 f'font-size="11">{f * t_end:.1f} s</text>' for f in (0, .25, .5, .75, 1))
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" role="img" '
            f'aria-label="latency over time">{grid}{xt}'
            f'<polyline fill="none" stroke="#1565c0" stroke-width="1" points="{" ".join(pts)}"/>'
            f'<text x="14" y="{h / 2}" font-size="11" text-anchor="middle" '
            f'transform="rotate(-90 14,{h / 2})">ms</text></svg>')


def _svg_hist(y: np.ndarray, w: int = 860, h: int = 220, bins: int = 60) -> str:
    pad_l, pad_b, pad_r = 56, 30, 30
    if y.size == 0:
        return f'<svg width="{w}" height="{h}"><text x="20" y="40">no frames</text></svg>'
    hi = float(np.percentile(y, 99.9)) or float(y.max()) or 1.0
    counts, edges = np.histogram(np.minimum(y, hi), bins=bins, range=(0, hi))
    top = counts.max() or 1
    bw = (w - pad_l - pad_r) / bins
    bars = "".join(f'<rect x="{pad_l + i * bw:.1f}" y="{10 + (h - pad_b - 10) * (1 - c / top):.1f}" '
                   f'width="{max(bw - 1, 1):.1f}" height="{(h - pad_b - 10) * c / top:.1f}" fill="#43a047">'
                   f'<title>{edges[i]:.3f}-{edges[i + 1]:.3f} ms: {c}</title></rect>' for i, c in enumerate(counts))
    xt = "".join(f'<text x="{pad_l + f * (w - pad_l - pad_r):.1f}" y="{h - 8}" text-anchor="middle" '
                 f'font-size="11">{f * hi:.3g} ms</text>' for f in (0, .25, .5, .75, 1))
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" role="img" '
            f'aria-label="latency histogram">{bars}{xt}'
            f'<text x="{pad_l}" y="10" font-size="11">{top} frames</text></svg>')


def to_html(rep: dict[str, Any]) -> str:
    t = np.asarray(rep["series"]["t_s"], dtype=float)
    y = np.asarray(rep["series"]["sample_to_publish_ms"], dtype=float)
    esc = html.escape
    ok = rep.get("budget", {}).get("ok", True)
    verdict = '<b class="ok">within budget</b>' if ok else '<b class="bad">BUDGET EXCEEDED</b>'
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>virtooair replay latency</title>
<style>body{{font-family:system-ui,sans-serif;margin:24px;color:#222}}pre{{background:#f6f6f6;padding:12px;
overflow-x:auto}}h2{{font-size:1.05em;margin-top:1.6em}}.bad{{color:#c62828}}.ok{{color:#2e7d32}}</style></head>
<body><h1>virtooair replay latency</h1>
<p>{esc(str(rep["session"].get("file")))} &mdash; {verdict}</p>
<h2>Sample &rarr; publish latency over the replay (ms; min/max per pixel column)</h2>{_svg_series(t, y)}
<h2>Histogram of sample &rarr; publish latency</h2>{_svg_hist(y)}
<h2>Summary</h2><pre>{esc(table(rep))}</pre>
</body></html>
"""
