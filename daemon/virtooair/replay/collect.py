"""Collect the frames a replay publishes (ZeroMQ SUB in a thread) for the latency report.

The receive loop only stores (receive time, payload); decoding happens after the run,
so the collector keeps up with a replay at full speed.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np
import zmq

from ..protocol import v1
from ..publish.zmq_publisher import endpoint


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
        self._ctx = zmq.Context(1)
        self._sock = self._ctx.socket(zmq.SUB)
        self._sock.setsockopt(zmq.RCVHWM, 1_000_000)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.setsockopt(zmq.SUBSCRIBE, v1.POSE_TOPIC)
        self._sock.connect(endpoint(host, port))
        self._raw: list[tuple[int, bytes]] = []
        self._halt = threading.Event()
        self.first = threading.Event()  # set when the first pose frame arrived

    def run(self) -> None:
        s = self._sock
        while not self._halt.is_set():
            if not s.poll(50):
                continue
            while True:  # drain everything queued before polling again
                try:
                    parts = s.recv_multipart(zmq.NOBLOCK)
                except zmq.Again:
                    break
                if len(parts) == 2 and parts[0] == v1.POSE_TOPIC:
                    self._raw.append((time.monotonic_ns(), parts[1]))
                    self.first.set()

    def stop(self, drain_s: float = 0.3) -> Frames:
        time.sleep(drain_s)  # frames still in flight on loopback
        self._halt.set()
        self.join(5)
        self._sock.close(0)
        self._ctx.term()
        poses, recv, bad, held = [], [], 0, 0
        for t, payload in self._raw:
            try:
                p = v1.decode_pose(payload)
            except v1.ProtocolError:
                bad += 1
                continue
            if p.flags & v1.Flag.STALE_INPUT:  # re-sent held pose (input stopped): not a sample's latency
                held += 1
                continue
            poses.append(p)
            recv.append(t)
        arr = lambda xs: np.array(xs, dtype=np.int64)  # noqa: E731
        return Frames(arr([p.seq for p in poses]), arr([p.t_sample for p in poses]), arr([p.t_pub for p in poses]),
                      arr(recv), poses, bad, held)
