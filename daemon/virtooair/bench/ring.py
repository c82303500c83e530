"""Ring hop latency writer -> reader in another process, beside the same payload over
ZeroMQ ipc:// and tcp://127.0.0.1 with msgpack (the paper's IPC path), in one run."""
from __future__ import annotations

import multiprocessing as mp
import os
import tempfile
import time
import uuid

import msgpack
import numpy as np
import zmq

from ..net import free_port
from ..shm import layouts
from ..shm.ring import Ring
from . import BenchOptions, Result

PAYLOAD = layouts.POSE  # a pose record: what stages hand each other per frame


def _ring_reader(name: str, n: int, q) -> None:
    r = Ring.attach(name, PAYLOAD, timeout_s=5)
    lat = np.empty(n)
    after, got = 0, 0
    while got < n:
        res = r.next(after, timeout_s=5.0, copy=True)
        now = time.monotonic_ns()
        if res is None:
            break
        after = res.seq
        lat[got] = (now - int(res.record["t_out"])) / 1e3
        got += 1
    q.put(lat[:got])
    r.close()


def _zmq_reader(ep: str, n: int, q) -> None:
    ctx = zmq.Context(1)
    s = ctx.socket(zmq.SUB)
    s.setsockopt(zmq.SUBSCRIBE, b"")
    s.connect(ep)
    q.put("ready")
    lat = np.empty(n)
    got = 0
    while got < n and s.poll(5000):
        msg = s.recv()
        now = time.monotonic_ns()
        d = msgpack.unpackb(msg, raw=False)
        np.frombuffer(d["quats"], dtype="<f4")
        lat[got] = (now - d["t_out"]) / 1e3
        got += 1
    q.put(lat[:got])
    s.close(0)
    ctx.term()


def _pace(i: int, t0: float, period: float) -> None:
    d = t0 + i * period - time.monotonic()
    if d > 0:
        time.sleep(d)


def bench_ring(n: int, period: float) -> np.ndarray:
    name = f"vt_bench{uuid.uuid4().hex[:8]}_ring"
    w = Ring.create(name, PAYLOAD, 64)
    q = mp.get_context("spawn").Queue()
    p = mp.get_context("spawn").Process(target=_ring_reader, args=(name, n, q))
    p.start()
    time.sleep(1.0)  # reader attached and waiting
    rec = np.zeros((), PAYLOAD)
    rec["quats"][:, 3] = 1
    t0 = time.monotonic()
    for i in range(n):
        _pace(i, t0, period)
        v = w.claim()
        v[...] = rec
        v["t_out"] = time.monotonic_ns()
        w.commit()
    lat = q.get(timeout=30)
    p.join(10)
    w.unlink()
    w.close()
    return lat


def bench_zmq(ep: str, n: int, period: float) -> np.ndarray:
    ctx = zmq.Context(1)
    s = ctx.socket(zmq.PUB)
    s.bind(ep)
    q = mp.get_context("spawn").Queue()
    p = mp.get_context("spawn").Process(target=_zmq_reader, args=(ep, n, q))
    p.start()
    q.get(timeout=30)
    time.sleep(1.0)  # subscription propagated
    quats = np.zeros((24, 4), "<f4")
    quats[:, 3] = 1
    body = {"t_sample": 0, "root": [0.0, 0.9, 0.0], "quats": quats.tobytes(), "src": bytes(24),
            "conf": bytes(24), "flags": 0}
    t0 = time.monotonic()
    for i in range(n):
        _pace(i, t0, period)
        body["t_out"] = time.monotonic_ns()
        s.send(msgpack.packb(body, use_bin_type=True))
    lat = q.get(timeout=30)
    p.join(10)
    s.close(0)
    ctx.term()
    return lat


def run(opts: BenchOptions) -> list[Result]:
    n = 300 if opts.quick else opts.samples
    period = 1 / 500  # 500 Hz: faster than the pipeline, slow enough to not queue up
    tmp = tempfile.mkdtemp(prefix="vtbench-")
    ring = bench_ring(n, period)
    ipc = bench_zmq(f"ipc://{tmp}/bench.sock", n, period)
    tcp = bench_zmq(f"tcp://127.0.0.1:{free_port()}", n, period)
    os.rmdir(tmp) if not os.listdir(tmp) else None
    g = "ring hop (writer -> reader process, pose record)"
    ring_p99 = float(np.percentile(ring, 99)) if ring.size else float("inf")
    tcp_p99 = float(np.percentile(tcp, 99)) if tcp.size else 0.0
    return [
        Result(g, "shm ring (seqlock + futex wake)", "us", ring, target="p99 <= 50 us and >= 10x below tcp",
               target_ok=ring_p99 <= 50 and tcp_p99 >= 10 * ring_p99, baseline="zmq tcp://127.0.0.1 + msgpack"),
        Result(g, "zmq ipc:// + msgpack", "us", ipc, baseline="zmq tcp://127.0.0.1 + msgpack"),
        Result(g, "zmq tcp://127.0.0.1 + msgpack", "us", tcp),
    ]

