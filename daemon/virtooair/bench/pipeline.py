"""Synthetic sample -> published frame latency at 90 Hz: a real daemon in a subprocess,
measured from the frames themselves (t_pub - t_sample, both CLOCK_MONOTONIC on this
host) and at a subscriber (receive - t_sample)."""
from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
import uuid

import numpy as np
import zmq

from ..protocol import v1
from . import BenchOptions, Result


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_daemon(extra: list[str] | None = None) -> tuple[subprocess.Popen, int, int, str]:
    zport, mport = free_port(), free_port()
    instance = "bench-" + uuid.uuid4().hex[:6]
    cmd = [sys.executable, "-m", "virtooair", "run", "--instance", instance, "--zmq-port", str(zport),
           "--metrics-port", str(mport)] + (extra or [])
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return proc, zport, mport, instance


def stop_daemon(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(5)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def collect(port: int, seconds: float, warmup: float = 1.0) -> tuple[np.ndarray, np.ndarray, int, int]:
    ctx = zmq.Context(1)
    s = ctx.socket(zmq.SUB)
    s.setsockopt(zmq.SUBSCRIBE, v1.POSE_TOPIC)
    s.connect(f"tcp://127.0.0.1:{port}")
    pub, recv = [], []
    gaps, last = 0, None
    t_end = time.monotonic() + warmup + seconds
    t_start = time.monotonic() + warmup
    while time.monotonic() < t_end:
        if not s.poll(200):
            continue
        topic, payload = s.recv_multipart()
        now = time.monotonic_ns()
        if topic != v1.POSE_TOPIC:
            continue
        f = v1.decode_pose(payload)
        if time.monotonic() < t_start:
            last = f.seq
            continue
        if last is not None and f.seq != last + 1:
            gaps += f.seq - last - 1
        last = f.seq
        pub.append((f.t_pub - f.t_sample) / 1e6)
        recv.append((now - f.t_sample) / 1e6)
    s.close(0)
    ctx.term()
    return np.array(pub), np.array(recv), gaps, len(pub)


def run(opts: BenchOptions) -> list[Result]:
    secs = 5.0 if opts.quick else opts.seconds
    # The core path (tracking -> fusion -> ZeroMQ, ground truth published); the learned
    # upper body's extra hop is measured by bench/upper_body.py.
    proc, zport, _, _ = start_daemon(["--set", "upper_body.enabled=false"])
    try:
        pub, recv, gaps, n = collect(zport, secs, warmup=2.0)
    finally:
        stop_daemon(proc)
    g = "core pipeline at 90 Hz (synthetic source -> fusion -> ZeroMQ, real daemon, upper body off)"
    p99 = float(np.percentile(pub, 99)) if pub.size else float("inf")
    return [
        Result(g, "sample -> published (t_pub - t_sample)", "ms", pub, target="p99 <= 1 ms",
               target_ok=p99 <= 1.0, extra={"seq_gaps": gaps, "frames_per_s": n / secs}),
        Result(g, "sample -> decoded at a Python subscriber", "ms", recv),
    ]
