"""Synthetic sample -> published frame latency at 90 Hz: a real daemon in a subprocess,
measured from the frames themselves (t_pub - t_sample, both CLOCK_MONOTONIC on this
host) and at a subscriber (receive - t_sample)."""
from __future__ import annotations

import signal
import subprocess
import sys
import time
import uuid

import numpy as np

from ..net import free_port
from ..publish.subscriber import Subscriber, publish_latency_ms, receive_latency_ms
from . import BenchOptions, Result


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
    """(sample -> published ms, sample -> received ms, seq gaps, frames) after ``warmup`` s."""
    pub, recv = [], []
    gaps_at_start = 0
    t_start = time.monotonic_ns() + int(warmup * 1e9)
    t_end = t_start + int(seconds * 1e9)
    with Subscriber(port) as sub:
        while time.monotonic_ns() < t_end:
            for m in sub.recv(0.2):
                if m.pose is None:
                    continue
                if m.t_recv < t_start:  # warm-up frames only set the seq the gap count starts from
                    gaps_at_start = sub.stats.gaps
                    continue
                pub.append(publish_latency_ms(m.pose))
                recv.append(receive_latency_ms(m.pose, m.t_recv))
        gaps = sub.stats.gaps - gaps_at_start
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
