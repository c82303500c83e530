"""`virtooair record --out FILE`: run the pipeline and record its sensor streams."""
from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from .. import exit_codes
from . import _config_args

log = logging.getLogger("virtooair")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="run the daemon and record tracker samples / camera frames to a session file",
                       description="Runs the configured pipeline (synthetic source by default, --source openvr "
                                   "for a Vive) exactly like `run`, with a recorder stage writing a session file "
                                   "(format: proto/session_v1.md). Stop with Ctrl-C or --duration.")
    p.add_argument("--out", type=Path, required=True, help="session file to write (.vts)")
    p.add_argument("--duration", type=float, default=None, help="seconds to record, then stop [record.duration_s]")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists [record.overwrite]")
    p.add_argument("--fsync", choices=("chunk", "interval", "never"), help="[record.fsync]")
    p.add_argument("--camera-codec", choices=("jpeg", "png"), help="camera frames: jpeg or lossless png")
    _config_args.add(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    extra: dict[str, Any] = {"record.file": str(args.out)}
    if args.duration is not None:
        extra["record.duration_s"] = args.duration
    if args.force:
        extra["record.overwrite"] = True
    if args.fsync:
        extra["record.fsync"] = args.fsync
    if args.camera_codec:
        extra["record.camera_codec"] = args.camera_codec
    cfg, code = _config_args.resolve(args, extra)
    if cfg is None:
        return code
    from ..supervisor import Supervisor
    code = Supervisor(cfg).run()
    if code == 0 and args.out.exists():
        from ..session import SessionError, load
        try:
            s = load(args.out)
            log.info("%s: %d tracker samples, %d camera frames, %.1f s, %d bytes", args.out, len(s.samples),
                     len(s.camera), s.duration_s, args.out.stat().st_size)
        except SessionError as e:
            log.error("%s", e)
            return exit_codes.FAIL
    return code
