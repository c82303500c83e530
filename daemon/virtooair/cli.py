"""`virtooair` command line: one module per sub-command in virtooair/commands/.

Each command module defines ``register(subparsers) -> None`` that adds its parser and
sets ``func`` (args -> exit code).  Exit codes (all in ``exit_codes``): 0 ok, 1 runtime
failure, 2 bad configuration or usage (the message names the problem), 3 a replay budget
exceeded, 4 a recording that ended early.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys

from . import exit_codes

# Command modules, imported lazily by name so `virtooair listen` does not load onnxruntime.
COMMANDS: tuple[str, ...] = (
    "run", "stage", "listen", "bench", "record", "replay", "eval", "train", "keys", "relay",
    "doctor", "calibrate", "camera", "soak", "export", "view",
)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="virtooair", description=__doc__.splitlines()[0])
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"virtooair.commands.{name}").register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    if not getattr(args, "func", None):
        parser.print_help()
        return exit_codes.CONFIG
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return exit_codes.INTERRUPTED


if __name__ == "__main__":
    raise SystemExit(main())
