"""`virtooair run`: the daemon."""
from __future__ import annotations

import argparse
import logging

from . import _config_args

log = logging.getLogger("virtooair")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run the daemon (synthetic source by default: no VR hardware needed)")
    _config_args.add(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    cfg, code = _config_args.resolve(args)
    if cfg is None:
        return code
    from ..supervisor import Supervisor
    return Supervisor(cfg).run()
