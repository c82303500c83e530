"""`virtooair view [SESSION.vts]`: the live 3-D view in a web browser (or a session's playback)."""
from __future__ import annotations

import argparse
import logging
from typing import Any

from .. import exit_codes
from . import _config_args

log = logging.getLogger("virtooair")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view", help="serve a live 3-D view of the daemon (or play a session file) in a web browser",
        description="Subscribes to the daemon's ZeroMQ stream and serves a web page (default "
                    "http://127.0.0.1:8090/) with the body in 3-D, each joint's source, the devices and the "
                    "stages' state.  With a session file it plays that recording instead (straight from the "
                    "file, with play/pause and a timeline).  The page cannot change the daemon.")
    p.add_argument("session", nargs="?", help="session file (.vts) to play, or \"demo\" for the embedded demo; "
                                              "default: live from the daemon")
    p.add_argument("--host", dest="view_host", help="address the page is served on [view.host]")
    p.add_argument("--port", dest="view_port", type=int, help="port of the page [view.port]")
    _config_args.add_daemon(p, "view")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    extra: dict[str, Any] = {k: v for k, v in (("view.host", args.view_host), ("view.port", args.view_port))
                             if v is not None}
    cfg, code = _config_args.resolve_daemon(args, extra)
    if cfg is None:
        return code
    try:
        from ..view import server
    except ImportError as e:  # aiohttp is a declared dependency; a broken install says so
        log.error("the view needs aiohttp (pip install aiohttp): %s", e)
        return exit_codes.CONFIG
    timeline = None
    if args.session:
        from ..session import SessionError, load
        from ..sources.driver_replay import resolve
        from ..view.playback import Timeline
        try:
            session = load(resolve(args.session))
        except SessionError as e:
            log.error("%s", e)
            return exit_codes.CONFIG
        if len(session.samples) == 0:
            log.error("%s: no tracker samples to play%s", session.path,
                      f" ({'; '.join(session.warnings)})" if session.warnings else "")
            return exit_codes.CONFIG
        timeline = Timeline(session)
    return server.serve(cfg, timeline)
