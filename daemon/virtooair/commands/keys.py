"""`virtooair keys NAME`: create a CURVE key pair for authenticated links."""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

from .. import exit_codes

log = logging.getLogger("virtooair")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("keys", help="create a CURVE key pair (NAME.key public, NAME.key_secret private)")
    p.add_argument("name")
    p.add_argument("--dir", type=Path, default=Path("keys"))
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from ..publish.security import KeyError_, create_keypair
    try:
        pub, sec = create_keypair(args.dir, args.name)
    except (KeyError_, OSError) as e:
        log.error("%s", e)
        return exit_codes.CONFIG
    print(f"public key: {pub}  (give it to the peer: it goes in their curve_clients_dir)")
    print(f"secret key: {sec}  (keep it private; mode 0600)")
    return 0
