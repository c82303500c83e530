"""CPU used by a reader waiting on a ring that receives nothing, beside a naive reader
that polls with 1 ms sleeps (the usual alternative to a futex)."""
from __future__ import annotations

import multiprocessing as mp
import time
import uuid

import numpy as np

from ..shm import layouts
from ..shm.ring import Ring
from . import BenchOptions, Result


def _waiter(name: str, seconds: float, mode: str, q) -> None:
    r = Ring.attach(name, layouts.POSE, timeout_s=5)
    cpu0, t0 = time.process_time(), time.monotonic()
    samples = []
    while time.monotonic() - t0 < seconds:
        c1, t1 = time.process_time(), time.monotonic()
        if mode == "futex":
            r.next(0, timeout_s=0.5)
        else:
            end = t1 + 0.5
            while time.monotonic() < end and r.write_seq == 0:
                time.sleep(0.001)
        samples.append(100.0 * (time.process_time() - c1) / max(time.monotonic() - t1, 1e-9))
    q.put((np.array(samples), 100.0 * (time.process_time() - cpu0) / (time.monotonic() - t0)))
    r.close()


def _measure(mode: str, seconds: float) -> tuple[np.ndarray, float]:
    name = f"vt_bench{uuid.uuid4().hex[:8]}_idle"
    w = Ring.create(name, layouts.POSE, 8)
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_waiter, args=(name, seconds, mode, q))
    p.start()
    out = q.get(timeout=seconds + 30)
    p.join(10)
    w.unlink()
    w.close()
    return out


def run(opts: BenchOptions) -> list[Result]:
    secs = 2.0 if opts.quick else 5.0
    fut, fut_total = _measure("futex", secs)
    poll, poll_total = _measure("poll", secs)
    g = "idle waiting reader CPU (per 0.5 s window)"
    return [
        Result(g, "futex wait (virtooair ring)", "%", fut, target="< 1 % CPU",
               target_ok=fut_total < 1.0, extra={"total_cpu_percent": fut_total}),
        Result(g, "poll with 1 ms sleeps (naive)", "%", poll, extra={"total_cpu_percent": poll_total}),
    ]
