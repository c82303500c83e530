"""Collect the frames a replay publishes (ZeroMQ SUB in a thread) for the latency report.

The receive loop only stores (receive time, payload); decoding happens after the run,
so the collector keeps up with a replay at full speed.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from ..protocol import v1
from ..publish.subscriber import Raw, Subscriber, is_held


@dataclass
class Frames:
    seq: np.ndarray
    t_sample: np.ndarray
    t_pub: np.ndarray
    t_recv: np.ndarray
    poses: list[v1.PoseFrame]
    bad: int = 0
    held: int = 0  # STALE_INPUT frames (the fusion stage holding the last pose), left out of the numbers


class FrameCollector(threading.Thread):
    def __init__(self, host: str, port: int) -> None:
        super().__init__(name="replay-collector", daemon=True)
        self._sub = Subscriber(port, host, rcvhwm=1_000_000)
        self._raw: list[Raw] = []
        self._halt = threading.Event()
        self.first = threading.Event()  # set when the first pose frame arrived

    def run(self) -> None:
        while not self._halt.is_set():
            got = self._sub.recv_raw(0.05)
            if got:
                self._raw.extend(got)
                self.first.set()

    def stop(self, drain_s: float = 0.3) -> Frames:
        time.sleep(drain_s)  # frames still in flight on loopback
        self._halt.set()
        self.join(5)
        self._sub.close()
        poses, recv = [], []
        for raw in self._raw:
            p = self._sub.decode(raw).pose
            if p is None or is_held(p):  # held: a re-sent pose (input stopped), not a sample's latency
                continue
            poses.append(p)
            recv.append(raw.t_recv)
        arr = lambda xs: np.array(xs, dtype=np.int64)  # noqa: E731
        st = self._sub.stats
        return Frames(arr([p.seq for p in poses]), arr([p.t_sample for p in poses]), arr([p.t_pub for p in poses]),
                      arr(recv), poses, st.bad, st.held)
