#!/usr/bin/env python3
"""proto v1 test publisher for the Unity client's integration test and latency benchmark.

A pyzmq PUB bound to --endpoint that publishes PoseFrames made with the daemon's own
encoder (virtooair.protocol.v1.encode_pose) at --rate Hz, plus a StatusFrame per second.
--noise also publishes traffic a client must drop: topic "pose.v10" (which a "pose.v1"
subscription receives, ZeroMQ matching by prefix) and an undecodable "pose.v1" payload.
It always exits after --seconds, so a crashed test cannot leave it running.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from pathlib import Path

import numpy as np
import zmq

from virtooair.protocol import v1


def frame(seq: int, t_sample: int) -> v1.PoseFrame:
    # a slowly turning pelvis and a waving left elbow, so consecutive frames differ
    a = seq * 0.01
    quats = np.zeros((v1.NUM_JOINTS, 4), dtype=np.float32)
    quats[:, 3] = 1.0
    quats[0] = (0.0, math.sin(a / 2), 0.0, math.cos(a / 2))
    quats[18] = (0.0, math.sin(0.5 * math.sin(a)), 0.0, math.cos(0.5 * math.sin(a)))
    return v1.PoseFrame(seq=seq, t_sample=t_sample, t_pub=0, t_wall=0,
                        root=np.array([0.1 * math.sin(a), 0.956, -0.5]), quats=quats,
                        src=np.full(v1.NUM_JOINTS, 1, np.uint8), conf=np.full(v1.NUM_JOINTS, 255, np.uint8),
                        flags=int(v1.Flag.HMD_TRACKED | v1.Flag.SYNTHETIC))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--endpoint", required=True, help="bind address, e.g. tcp://127.0.0.1:5556")
    p.add_argument("--rate", type=float, default=90.0, help="pose frames per second")
    p.add_argument("--seconds", type=float, default=30.0, help="exit after this long (safety net)")
    p.add_argument("--seq-start", type=int, default=0)
    p.add_argument("--noise", action="store_true", help="also publish messages a client must drop")
    p.add_argument("--ready-file", help="written once the socket is bound")
    a = p.parse_args()

    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    ctx = zmq.Context(1)
    s = ctx.socket(zmq.PUB)
    s.setsockopt(zmq.LINGER, 0)
    s.setsockopt(zmq.SNDHWM, 1000)
    try:
        s.bind(a.endpoint)
    except zmq.ZMQError as e:
        print(f"publisher: cannot bind {a.endpoint}: {e}", file=sys.stderr)
        return 2
    if a.ready_file:
        Path(a.ready_file).write_text("ok\n")
    period = 1e9 / a.rate
    t0 = time.monotonic_ns()
    end = t0 + int(a.seconds * 1e9)
    seq = a.seq_start
    next_t = t0
    next_status = t0
    status_seq = 0
    while True:
        now = time.monotonic_ns()
        if now >= end:
            break
        if now < next_t:
            time.sleep(min(next_t - now, 2_000_000) / 1e9)
            continue
        next_t += period
        f = frame(seq, now)
        f.t_pub = time.monotonic_ns()
        f.t_wall = time.time_ns()
        s.send_multipart([v1.POSE_TOPIC, v1.encode_pose(f)])
        seq += 1
        if a.noise and seq % 10 == 0:
            s.send_multipart([b"pose.v10", v1.encode_pose(f)])
            s.send_multipart([v1.POSE_TOPIC, b"\x81\xa1v\x02"])
        if now >= next_status:
            next_status += 1_000_000_000
            status_seq += 1
            st = v1.StatusFrame(seq=status_seq, t_pub=time.monotonic_ns(), t_wall=time.time_ns(),
                                stages={"publisher": {"state": "running", "restarts": 0, "pid": 0}})
            s.send_multipart([v1.STATUS_TOPIC, v1.encode_status(st)])
    s.close(0)
    ctx.term()
    return 0


if __name__ == "__main__":
    sys.exit(main())
