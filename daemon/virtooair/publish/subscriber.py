"""The one ZeroMQ subscriber for proto v1, used by `virtooair listen`, the benchmarks,
the soak, the replay collector and the tests.

It keeps the accounting every client needs in one place: exact topic match (ZeroMQ's
SUBSCRIBE is only a prefix filter), decoding that never raises unless asked to, seq
gaps, held frames (``Flag.STALE_INPUT``: fusion re-sent the last pose because no new
sample arrived) and latencies from ``t_sample``.
"""
from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import zmq

from ..protocol import v1
from . import security
from .zmq_publisher import endpoint

POSE_AND_STATUS: tuple[bytes, ...] = (v1.POSE_TOPIC, v1.STATUS_TOPIC)


def is_held(f: v1.PoseFrame) -> bool:
    """A re-sent pose: it carries no new sample, so it has no sample latency."""
    return bool(f.flags & v1.Flag.STALE_INPUT)


def publish_latency_ms(f: v1.PoseFrame) -> float:
    """Sample -> publish, as the daemon stamped it (both CLOCK_MONOTONIC on its host)."""
    return (f.t_pub - f.t_sample) / 1e6


def receive_latency_ms(f: v1.PoseFrame, t_recv_ns: int) -> float:
    """Sample -> taken off the socket here; meaningful only on the daemon's host."""
    return (t_recv_ns - f.t_sample) / 1e6


@dataclass(frozen=True)
class Raw:
    """One message as it came off the socket, not decoded yet."""
    t_recv: int  # CLOCK_MONOTONIC ns
    topic: bytes
    payload: bytes


@dataclass(frozen=True)
class Message:
    """One decoded message: exactly one of ``pose``, ``status`` or ``error`` is set."""
    t_recv: int  # CLOCK_MONOTONIC ns
    pose: v1.PoseFrame | None = None
    status: v1.StatusFrame | None = None
    error: str | None = None  # why the payload is not proto v1


@dataclass
class StreamStats:
    """What a subscriber has seen since it connected (counts only grow)."""
    poses: int = 0  # pose frames decoded, held ones included
    held: int = 0  # of those, STALE_INPUT frames
    gaps: int = 0  # seq numbers skipped; a seq going backwards (publisher restarted) counts as one
    bad: int = 0  # messages that were not proto v1 (wrong number of parts, or a ProtocolError)
    statuses: int = 0
    last_seq: int | None = None

    def add_pose(self, f: v1.PoseFrame) -> None:
        # held frames take seq numbers too, so they take part in the gap count
        if self.last_seq is not None and f.seq != self.last_seq + 1:
            self.gaps += f.seq - self.last_seq - 1 if f.seq > self.last_seq else 1
        self.last_seq = f.seq
        self.poses += 1
        self.held += is_held(f)


RECONNECT_MIN_MS = 10
RECONNECT_MAX_MS = 100


class Subscriber:
    """A SUB socket connected to a daemon's PUB endpoint, with its ``stats``.

    ``curve`` = (server public key file, client secret key file) makes it a CURVE
    client; an ``ip`` allow-list needs nothing on this side.  ``strict`` makes a
    malformed payload raise ``v1.ProtocolError`` (tests) instead of being counted.
    """

    def __init__(self, port: int, host: str = "127.0.0.1", *, topics: Iterable[bytes] = (v1.POSE_TOPIC,),
                 rcvhwm: int = 1000, curve: tuple[Path, Path] | None = None, strict: bool = False) -> None:
        self.topics = frozenset(topics)
        if not self.topics:
            raise ValueError("subscribe to at least one topic")
        self.strict = strict
        self.stats = StreamStats()
        self._ctx = zmq.Context(1)
        self._sock = self._ctx.socket(zmq.SUB)
        try:
            self._sock.setsockopt(zmq.LINGER, 0)
            self._sock.setsockopt(zmq.RCVHWM, rcvhwm)
            # A daemon's publisher that dies is replaced by its standby within milliseconds
            # (stages.standby): reconnect that soon, backing off to ZeroMQ's default 100 ms
            # while nothing listens (not further: a replay that starts later is short).
            self._sock.setsockopt(zmq.RECONNECT_IVL, RECONNECT_MIN_MS)
            self._sock.setsockopt(zmq.RECONNECT_IVL_MAX, RECONNECT_MAX_MS)
            if ":" in host:
                self._sock.setsockopt(zmq.IPV6, 1)
            if curve is not None:
                security.apply_client_curve(self._sock, Path(curve[0]), Path(curve[1]))
            for t in sorted(self.topics):
                self._sock.setsockopt(zmq.SUBSCRIBE, t)
            self._sock.connect(endpoint(host, port))
        except BaseException:
            self.close()
            raise

    def recv_raw(self, timeout_s: float) -> list[Raw]:
        """Wait up to ``timeout_s`` for a message, then take everything queued.

        Wrong part counts are counted bad; other topics that share a prefix are dropped.
        """
        out: list[Raw] = []
        if not self._sock.poll(max(0, int(timeout_s * 1000))):
            return out
        while True:
            try:
                parts = self._sock.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                return out
            t_recv = time.monotonic_ns()
            if len(parts) != 2:
                self.stats.bad += 1
            elif parts[0] in self.topics:
                out.append(Raw(t_recv, parts[0], parts[1]))

    def decode(self, raw: Raw) -> Message:
        """Decode one message and count it (in arrival order when decoding later)."""
        try:
            if raw.topic == v1.POSE_TOPIC:
                f = v1.decode_pose(raw.payload)
                self.stats.add_pose(f)
                return Message(raw.t_recv, pose=f)
            s = v1.decode_status(raw.payload)
            self.stats.statuses += 1
            return Message(raw.t_recv, status=s)
        except v1.ProtocolError as e:
            if self.strict:
                raise
            self.stats.bad += 1
            return Message(raw.t_recv, error=str(e))

    def recv(self, timeout_s: float) -> list[Message]:
        """``recv_raw`` then ``decode``: every message queued, or [] after ``timeout_s``."""
        return [self.decode(r) for r in self.recv_raw(timeout_s)]

    def frames(self, seconds: float) -> tuple[list[v1.PoseFrame], list[v1.StatusFrame]]:
        """Everything received during ``seconds``."""
        poses: list[v1.PoseFrame] = []
        statuses: list[v1.StatusFrame] = []
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            for m in self.recv(min(0.05, left)):
                if m.pose is not None:
                    poses.append(m.pose)
                elif m.status is not None:
                    statuses.append(m.status)
        return poses, statuses

    def wait_first(self, timeout_s: float) -> bool:
        """Has a pose frame arrived within ``timeout_s``? (It is consumed.)"""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            p, _ = self.frames(0.2)
            if p:
                return True
        return False

    def close(self) -> None:
        if not self._sock.closed:
            self._sock.close(0)
        self._ctx.term()

    def __enter__(self) -> Subscriber:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
