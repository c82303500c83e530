"""`virtooair soak`: a long replay + camera run checking memory, drops and latency drift."""
from __future__ import annotations

import argparse
from pathlib import Path

from .. import exit_codes


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("soak", help="long-running stability check (memory, dropped frames, latency drift)")
    p.add_argument("--minutes", type=float, default=30.0)
    p.add_argument("--no-camera", action="store_true", help="tracker replay only")
    p.add_argument("--report", type=Path, default=Path("out/soak.json"))
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from ..bench.soak import format_report, soak
    r = soak(args.minutes * 60.0, camera=not args.no_camera, out=args.report)
    print(format_report(r))
    print(f"wrote {args.report}")
    return exit_codes.OK if r["ok"] else exit_codes.FAIL
