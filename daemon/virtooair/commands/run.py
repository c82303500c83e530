"""`virtooair run`: the daemon."""
from __future__ import annotations

import argparse
import logging

from .. import config
from . import _config_args

log = logging.getLogger("virtooair")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run the daemon (synthetic source by default: no VR hardware needed)")
    _config_args.add(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    try:
        cfg = _config_args.load(args)
    except config.ConfigError as e:
        log.error("config: %s", e)
        return 2
    if args.print_config:
        print(config.to_toml(cfg), end="")
        return 0
    from ..supervisor import Supervisor
    return Supervisor(cfg).run()
