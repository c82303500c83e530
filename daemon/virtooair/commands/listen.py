"""`virtooair listen`: reference subscriber; prints frames/s, seq gaps and latency."""
from __future__ import annotations

import argparse
import json
import logging
import sys
import time

import numpy as np

from .. import exit_codes
from ..protocol import v1
from ..publish.subscriber import POSE_AND_STATUS, StreamStats, Subscriber, receive_latency_ms
from ..publish.zmq_publisher import endpoint
from . import _config_args

log = logging.getLogger("virtooair")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("listen", help="subscribe to a daemon and print frames/s, seq gaps and latency",
                       description="Connects to the daemon that --config describes (default: the built-in "
                                   "127.0.0.1:5556), or to --zmq-host / --zmq-port, the flags `run` takes.")
    _config_args.add_daemon(p, "listen", deprecated={"--host": "--zmq-host", "--port": "--zmq-port"})
    p.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: never)")
    p.add_argument("--count", type=int, default=0, help="stop after this many pose frames (0: never)")
    p.add_argument("--json", action="store_true", help="one JSON line per second instead of text")
    p.set_defaults(func=main)


class Stats:
    """Frame rate and latency over a reporting window; seq, gaps and bad frames since start."""

    def __init__(self, stream: StreamStats) -> None:
        self.stream = stream
        self.frames = 0
        self.lat: list[float] = []

    def add(self, f: v1.PoseFrame, t_recv: int) -> None:
        self.frames += 1
        self.lat.append(receive_latency_ms(f, t_recv))

    def report(self, dt: float) -> dict:
        lat = np.array(self.lat) if self.lat else np.array([np.nan])
        out = {"fps": self.frames / dt, "seq": self.stream.last_seq, "gaps": self.stream.gaps,
               "bad": self.stream.bad, "latency_ms_p50": float(np.nanpercentile(lat, 50)),
               "latency_ms_p99": float(np.nanpercentile(lat, 99))}
        self.frames, self.lat = 0, []
        return out


def main(args: argparse.Namespace) -> int:
    cfg, code = _config_args.resolve_daemon(args)
    if cfg is None:
        return code
    host, port = cfg.publish.host, cfg.publish.port
    if cfg.publish.auth == "curve":
        log.warning("publish.auth = curve: listen subscribes without CURVE keys, so that daemon will not let it in")
    print(f"listening to {endpoint(host, port)}", file=sys.stderr, flush=True)
    sub = Subscriber(port, host, topics=POSE_AND_STATUS, rcvhwm=1000)
    st = Stats(sub.stats)
    start = last = time.monotonic()
    status = None
    try:
        while True:
            now = time.monotonic()
            if args.duration and now - start >= args.duration:
                break
            for m in sub.recv(0.1):
                if m.pose is not None:
                    st.add(m.pose, m.t_recv)
                elif m.status is not None:
                    status = m.status
                else:
                    print(f"bad frame: {m.error}", file=sys.stderr)
                if args.count and sub.stats.poses >= args.count:
                    break
            if args.count and sub.stats.poses >= args.count:
                break
            if now - last >= 1.0:
                r = st.report(now - last)
                last = now
                if status is not None:
                    r["stages"] = {k: v["state"] for k, v in status.stages.items()}
                    detail = {k: ", ".join(v[d] for d in ("status", "budget") if d in v)
                              for k, v in status.stages.items() if "status" in v or "budget" in v}
                    if detail:  # e.g. legs: "ok, lite @ 20 fps, no background model"
                        r["stage_status"] = detail
                print(json.dumps(r) if args.json else
                      f"{r['fps']:6.1f} frames/s  seq {r['seq']}  gaps {r['gaps']}  bad {r['bad']}  "
                      f"latency p50 {r['latency_ms_p50']:.3f} ms p99 {r['latency_ms_p99']:.3f} ms"
                      + (f"  stages {r['stages']}" if "stages" in r else "")
                      + (f"  status {r['stage_status']}" if "stage_status" in r else ""), flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        sub.close()
    return exit_codes.OK if sub.stats.poses or not args.count else exit_codes.FAIL
