"""ZeroMQ PUB side of proto v1.

A PUB socket never blocks the sender: with a small send high-water mark a slow or dead
subscriber just loses frames (counted as dropped by ZeroMQ, invisible to us), so the
pipeline's timing cannot depend on any client.
"""
from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
import zmq

from ..protocol import v1
from ..protocol.v1 import conf_to_u8
from . import security

if TYPE_CHECKING:
    from ..fusion.compose import ComposedPose


class BindError(RuntimeError):
    """The endpoint cannot be bound (port in use, bad address, permission)."""


def endpoint(host: str, port: int) -> str:
    return f"tcp://[{host}]:{port}" if ":" in host else f"tcp://{host}:{port}"


def check_bindable(host: str, port: int) -> None:
    """Fail early, before any stage starts, if the endpoint is taken."""
    ctx: zmq.Context = zmq.Context.instance()
    s = ctx.socket(zmq.PUB)
    s.setsockopt(zmq.LINGER, 0)
    try:
        s.bind(endpoint(host, port))
    except zmq.ZMQError as e:
        raise BindError(f"cannot bind ZeroMQ publisher to {endpoint(host, port)}: {e.strerror}") from None
    finally:
        s.close(0)


class PosePublisher:
    def __init__(self, host: str, port: int, send_hwm: int, user: str, auth: str = "none",
                 curve_secret_key: str = "", curve_clients_dir: str = "",
                 allow_ips: list[str] | None = None) -> None:
        self.user = user
        self._ctx = zmq.Context(1)
        self._sock = self._ctx.socket(zmq.PUB)
        self._sock.setsockopt(zmq.SNDHWM, send_hwm)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._auth = None
        if ":" in host:
            self._sock.setsockopt(zmq.IPV6, 1)
        try:
            self._auth = security.apply_server_auth(self._sock, self._ctx, auth, curve_secret_key,
                                                    curve_clients_dir, allow_ips or [])
            self._sock.bind(endpoint(host, port))
        except security.KeyError_ as e:
            self.close()
            raise BindError(str(e)) from None
        except zmq.ZMQError as e:
            self.close()
            raise BindError(f"cannot bind ZeroMQ publisher to {endpoint(host, port)}: {e.strerror}") from None
        self.seq = 0
        self.dropped = 0
        self._status_seq = 0

    def send_pose(self, t_sample: int, root: np.ndarray, quats: np.ndarray, src: np.ndarray,
                  conf_u8: np.ndarray, flags: int, trackers: dict[str, np.ndarray] | None = None) -> int:
        """Encode and send one frame; returns t_pub (CLOCK_MONOTONIC ns)."""
        self.seq += 1
        t_pub = time.monotonic_ns()
        frame = v1.PoseFrame(seq=self.seq, t_sample=t_sample, t_pub=t_pub, t_wall=time.time_ns(),
                             root=root, quats=quats, src=src, conf=conf_u8, flags=flags,
                             user=self.user, trackers=trackers or {})
        self._send(v1.POSE_TOPIC, v1.encode_pose(frame))
        return t_pub

    def send(self, pose: ComposedPose) -> int:
        """Publish one fused pose; returns t_pub (CLOCK_MONOTONIC ns)."""
        return self.send_pose(pose.t_sample, pose.root, pose.quats, pose.src, conf_to_u8(pose.conf), pose.flags,
                              pose.trackers)

    def prewarm(self, pose: ComposedPose) -> None:
        """Encode ``pose`` as a frame and discard it (nothing is sent, ``seq`` is not
        used): warms the encoder's caches before the next frame is due."""
        v1.encode_pose(v1.PoseFrame(seq=0, t_sample=pose.t_sample, t_pub=0, t_wall=0, root=pose.root,
                                    quats=pose.quats, src=pose.src, conf=conf_to_u8(pose.conf), flags=pose.flags,
                                    user=self.user, trackers=pose.trackers))

    def send_status(self, stages: dict[str, dict]) -> None:
        self._status_seq += 1
        s = v1.StatusFrame(seq=self._status_seq, t_pub=time.monotonic_ns(), t_wall=time.time_ns(),
                           stages=stages, user=self.user)
        self._send(v1.STATUS_TOPIC, v1.encode_status(s))

    def _send(self, topic: bytes, payload: bytes) -> None:
        try:
            self._sock.send_multipart((topic, payload), flags=zmq.NOBLOCK, copy=len(payload) < 4096)
        except zmq.Again:
            self.dropped += 1

    def close(self) -> None:
        if self._auth is not None:
            self._auth.stop()
            self._auth = None
        self._sock.close(0)
        self._ctx.term()
