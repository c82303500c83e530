"""`virtooair doctor`: what the configured pipeline needs, what is there, and what to do."""
from __future__ import annotations

import argparse
import json
import logging

from . import _config_args

log = logging.getLogger("virtooair")
_MARK = {"ok": "[ ok ]", "warn": "[warn]", "FAIL": "[FAIL]", "info": "[info]"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("doctor", help="check SteamVR, USB devices, cameras, models, ports and calibration")
    _config_args.add(p)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=main)


def render(findings, source: str) -> str:
    lines, section = [], None
    for f in findings:
        if f.section != section:
            section = f.section
            lines.append(f"\n{section}")
        lines.append(f"  {_MARK.get(f.status, f.status)} {f.message}")
        lines += [f"         {d}" for d in f.details]
        if f.fix and f.status != "ok":
            lines.append(f"         → {f.fix}")
    bad = [f for f in findings if f.required and f.status == "FAIL"]
    lines.append("")
    lines.append(f"source {source!r}: " + ("ready" if not bad else
                                           f"{len(bad)} problem(s) to fix before `virtooair run`"))
    return "\n".join(lines).lstrip("\n")


def main(args: argparse.Namespace) -> int:
    cfg, code = _config_args.resolve(args)
    if cfg is None:
        return code
    from .. import diagnostics
    findings = diagnostics.run_all(cfg)
    code = diagnostics.exit_code(findings)
    if args.json:
        print(json.dumps({"source": cfg.source.kind, "ok": code == 0,
                          "findings": [f.to_dict() for f in findings]}, indent=1))
    else:
        print(render(findings, cfg.source.kind))
    return code
