#!/usr/bin/env python3
"""Baseline for the C# client's latency benchmark: the same measurement with pyzmq (libzmq)
and the daemon's Python decoder. Writes one JSON object like tests/unity/bench/Bench.cs."""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import zmq

from virtooair.protocol import v1


def pct(s: list[float], p: float) -> float:
    import math
    return s[max(0, min(len(s) - 1, math.ceil(p / 100 * len(s)) - 1))]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--endpoint", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--vector", required=True)
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--timeout", type=float, default=60)
    a = ap.parse_args()

    msg = Path(a.vector).read_bytes()
    runs = []
    for _ in range(15):
        t = time.perf_counter_ns()
        for _ in range(2000):
            v1.decode_pose(msg)
        runs.append((time.perf_counter_ns() - t) / 1e3 / 2000)
    decode_us = statistics.median(runs)

    ctx = zmq.Context(1)
    s = ctx.socket(zmq.SUB)
    s.setsockopt(zmq.LINGER, 0)
    s.setsockopt(zmq.SUBSCRIBE, v1.POSE_TOPIC)
    s.connect(a.endpoint)
    lat: list[float] = []
    seen = 0
    first = last = None
    deadline = time.monotonic() + a.timeout
    while len(lat) < a.frames:
        if time.monotonic() > deadline:
            print(f"py_subscriber: only {len(lat)} frames", file=sys.stderr)
            return 1
        if not s.poll(200):
            continue
        topic, payload = s.recv_multipart()
        if topic != v1.POSE_TOPIC:
            continue
        f = v1.decode_pose(payload)
        now = time.time_ns()
        first = f.seq if first is None else first
        last = f.seq
        seen += 1
        if seen > a.warmup:
            lat.append((now - f.t_wall) / 1e6)
    s.close(0)
    ctx.term()
    lat.sort()
    out = {"n": len(lat), "p50_ms": pct(lat, 50), "p90_ms": pct(lat, 90), "p99_ms": pct(lat, 99),
           "max_ms": lat[-1], "mean_ms": statistics.fmean(lat), "lost_frames": (last - first + 1) - seen,
           "decode_us_median": decode_us, "runtime": f"python {sys.version.split()[0]}, pyzmq {zmq.__version__}"}
    Path(a.out).write_text(json.dumps(out) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
