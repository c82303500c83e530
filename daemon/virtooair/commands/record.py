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
    sup = Supervisor(cfg)
    code = sup.run()
    if code != exit_codes.OK:
        return code         # the daemon's own failure (config, ports, ...) says more than the file
    return outcome(args.out, cfg.record.duration_s, sup.final_stats.get("recorder", {}))


def outcome(path: Path, asked_s: float, recorder: dict[str, int]) -> int:
    """OK when the recorder wrote until it was asked to stop (duration reached, Ctrl-C,
    the pipeline ended); INCOMPLETE when it stopped early (a write error such as a full
    disk, a crash and restart, a file left without its end marker).  Logs how much was kept."""
    from ..session import SessionError, load
    from ..stages.recorder import restart_path
    restarts = recorder.get("restarts", 0)
    if not path.exists():
        log.error("%s: nothing was recorded", path)
        return exit_codes.INCOMPLETE
    try:
        s = load(path)
    except SessionError as e:
        log.error("%s", e)
        return exit_codes.FAIL
    kept = (f"{s.duration_s:.1f} s" + (f" of the {asked_s:g} s asked" if asked_s else "") +
            f" ({len(s.samples)} tracker samples, {len(s.camera)} camera frames, {path.stat().st_size} bytes) "
            f"in {path}")
    why = []
    if recorder.get("errors"):
        why.append("a write error stopped it (logged above)")
    if restarts:
        more = [str(q) for q in (restart_path(path, n) for n in range(1, restarts + 1)) if q.exists()]
        why.append(f"the recorder crashed and was restarted {restarts} time(s)" +
                   (f"; what it recorded after that is in {', '.join(more)}" if more else ""))
    if s.end is None and not why:
        why.append("the file has no end marker (the recorder did not close it)")
    if why:
        log.error("recording ended early: %s; kept %s (exit code %d)", "; ".join(why), kept, exit_codes.INCOMPLETE)
        return exit_codes.INCOMPLETE
    log.info("recorded %s", kept)
    return exit_codes.OK
