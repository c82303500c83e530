"""Slow and many subscribers against a live daemon (synthetic source, 90 Hz, all stages):
sample -> publish latency seen by one good subscriber alone and while ten subscribers
that never read are attached.  Windows alternate (A B A B ...) so drift of a shared
machine hits both sides alike.

A PUB socket drops frames for a subscriber whose queue is full instead of waiting for
it, so the stuck ones should not move the good subscriber's numbers.
"""
from __future__ import annotations

import numpy as np
import zmq

from ..publish.subscriber import Subscriber, is_held, publish_latency_ms
from . import BenchOptions, Result
from .pipeline import start_daemon, stop_daemon

G = "slow subscribers: sample -> published at 90 Hz (live daemon, all stages)"
STUCK = 10
ALONE = "1 subscriber"
LOADED = f"1 subscriber + {STUCK} that never read"


def _window(sub: Subscriber, seconds: float) -> list[float]:
    poses, _ = sub.frames(seconds)
    return [publish_latency_ms(f) for f in poses if not is_held(f)]


def attach_stuck(ctx: zmq.Context, port: int, n: int = STUCK) -> list[zmq.Socket]:
    """``n`` subscribers on loopback that never read (the fault test uses them too)."""
    socks = []
    for _ in range(n):
        s = ctx.socket(zmq.SUB)
        s.setsockopt(zmq.RCVHWM, 10)
        s.setsockopt(zmq.SUBSCRIBE, b"")
        s.setsockopt(zmq.LINGER, 0)
        s.connect(f"tcp://127.0.0.1:{port}")
        socks.append(s)
    return socks


def run(opts: BenchOptions) -> list[Result]:
    rounds, window = (2, 3.0) if opts.quick else (4, max(3.0, opts.seconds / 4))
    proc, zport, _, _ = start_daemon()
    ctx = zmq.Context()
    alone: list[float] = []
    loaded: list[float] = []
    try:
        with Subscriber(zport) as sub:
            if not sub.wait_first(30):
                raise RuntimeError("the daemon published no frame in 30 s")
            sub.frames(1.0)  # settle; read so that no backlog lands in the first window
            gaps0 = sub.stats.gaps
            for _ in range(rounds):
                alone += _window(sub, window)
                stuck = attach_stuck(ctx, zport)
                try:
                    sub.frames(0.5)  # while they connect; read, so no backlog lands in a window
                    loaded += _window(sub, window)
                finally:
                    for s in stuck:
                        s.close(0)
                sub.frames(0.5)
            gaps = sub.stats.gaps - gaps0
    finally:
        ctx.term()
        stop_daemon(proc)
    a, b = np.array(alone), np.array(loaded)
    p99_a = float(np.percentile(a, 99)) if a.size else float("inf")
    p99_b = float(np.percentile(b, 99)) if b.size else float("inf")
    secs = rounds * window
    return [
        Result(G, ALONE, "ms", a, extra={"frames_per_s": a.size / secs}),
        Result(G, LOADED, "ms", b, baseline=ALONE, target="p99 <= 1.1x alone + 0.3 ms",
               target_ok=p99_b <= 1.10 * p99_a + 0.3,
               extra={"frames_per_s": b.size / secs, "seq_gaps_good_subscriber": gaps}),
    ]
