"""`virtooair stage NAME`: run one stage process (started by the supervisor)."""
from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("stage", help="(internal) run one stage process; the supervisor uses it")
    p.add_argument("name")
    p.add_argument("--config-json", type=Path, required=True)
    p.add_argument("--topology-json", type=Path, required=True, help="the topology the supervisor resolved")
    p.add_argument("--standby-lock", type=Path, default=None,
                   help="a stage with a warm standby: run only while holding this file's lock")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from ..stages.base import stage_main
    return stage_main(args.name, args.config_json, args.topology_json, args.standby_lock)
