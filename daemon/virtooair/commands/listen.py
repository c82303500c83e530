"""`virtooair listen`: reference subscriber; prints frames/s, seq gaps and latency."""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import zmq

from .. import exit_codes
from ..protocol import v1
from ..publish.zmq_publisher import endpoint


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("listen", help="subscribe to a daemon and print frames/s, seq gaps and latency")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=5556)
    p.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: never)")
    p.add_argument("--count", type=int, default=0, help="stop after this many pose frames (0: never)")
    p.add_argument("--json", action="store_true", help="one JSON line per second instead of text")
    p.set_defaults(func=main)


class Stats:
    """Frame rate, seq gaps and latency over a reporting window."""

    def __init__(self) -> None:
        self.last_seq: int | None = None
        self.frames = self.gaps = self.bad = self.total = 0
        self.lat: list[float] = []

    def add(self, f: v1.PoseFrame, t_recv: int) -> None:
        if self.last_seq is not None and f.seq != self.last_seq + 1:
            self.gaps += max(0, f.seq - self.last_seq - 1) if f.seq > self.last_seq else 1
        self.last_seq = f.seq
        self.frames += 1
        self.total += 1
        self.lat.append((t_recv - f.t_sample) * 1e-6)

    def report(self, dt: float) -> dict:
        lat = np.array(self.lat) if self.lat else np.array([np.nan])
        out = {"fps": self.frames / dt, "seq": self.last_seq, "gaps": self.gaps, "bad": self.bad,
               "latency_ms_p50": float(np.nanpercentile(lat, 50)), "latency_ms_p99": float(np.nanpercentile(lat, 99))}
        self.frames, self.lat = 0, []
        return out


def main(args: argparse.Namespace) -> int:
    ctx = zmq.Context(1)
    s = ctx.socket(zmq.SUB)
    s.setsockopt(zmq.LINGER, 0)
    s.setsockopt(zmq.RCVHWM, 1000)
    s.setsockopt(zmq.SUBSCRIBE, v1.POSE_TOPIC)
    s.setsockopt(zmq.SUBSCRIBE, v1.STATUS_TOPIC)
    s.connect(endpoint(args.host, args.port))
    st = Stats()
    start = last = time.monotonic()
    status = None
    try:
        while True:
            now = time.monotonic()
            if args.duration and now - start >= args.duration:
                break
            if s.poll(100):
                parts = s.recv_multipart()
                t_recv = time.monotonic_ns()
                if len(parts) != 2:
                    st.bad += 1
                    continue
                topic, payload = parts
                try:
                    if topic == v1.POSE_TOPIC:  # exact match: SUBSCRIBE is a prefix filter
                        st.add(v1.decode_pose(payload), t_recv)
                    elif topic == v1.STATUS_TOPIC:
                        status = v1.decode_status(payload)
                except v1.ProtocolError as e:
                    st.bad += 1
                    print(f"bad frame: {e}", file=sys.stderr)
                if args.count and st.total >= args.count:
                    break
            if now - last >= 1.0:
                r = st.report(now - last)
                last = now
                if status is not None:
                    r["stages"] = {k: v["state"] for k, v in status.stages.items()}
                print(json.dumps(r) if args.json else
                      f"{r['fps']:6.1f} frames/s  seq {r['seq']}  gaps {r['gaps']}  bad {r['bad']}  "
                      f"latency p50 {r['latency_ms_p50']:.3f} ms p99 {r['latency_ms_p99']:.3f} ms"
                      + (f"  stages {r['stages']}" if "stages" in r else ""), flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        s.close(0)
        ctx.term()
    return exit_codes.OK if st.total or not args.count else exit_codes.FAIL
