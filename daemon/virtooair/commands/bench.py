"""`virtooair bench`: run the benchmarks, print tables, write JSON."""
from __future__ import annotations

import argparse
import importlib
from pathlib import Path

from .. import exit_codes


def register(sub: argparse._SubParsersAction) -> None:
    from ..bench import MODULES
    p = sub.add_parser("bench", help="benchmarks: terminal tables and a JSON file")
    p.add_argument("--out", type=Path, default=Path("out/bench.json"))
    p.add_argument("--only", default="", help=f"comma-separated subset of: {', '.join(MODULES)}")
    p.add_argument("--quick", action="store_true", help="fewer samples (smoke run)")
    p.add_argument("--samples", type=int, default=2000)
    p.add_argument("--seconds", type=float, default=10.0)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from ..bench import MODULES, BenchOptions, report
    names = [n for n in (args.only.split(",") if args.only else MODULES) if n]
    unknown = [n for n in names if n not in MODULES]
    if unknown:
        print(f"unknown benchmark(s): {', '.join(unknown)}; choose from {', '.join(MODULES)}")
        return exit_codes.CONFIG
    opts = BenchOptions(quick=args.quick, samples=args.samples, seconds=args.seconds)
    results = []
    for n in names:
        print(f"running {n} ...", flush=True)
        results += importlib.import_module(f"virtooair.bench.{n}").run(opts)
    doc = report.to_dict(results)
    report.print_tables(doc)
    report.write_json(doc, args.out)
    print(f"\nwrote {args.out}")
    return 0
