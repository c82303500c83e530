"""Start a real daemon in a subprocess on free ports, for integration tests."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import zmq

from virtooair.protocol import v1


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Daemon:
    proc: subprocess.Popen
    zmq_port: int
    metrics_port: int
    instance: str
    log_path: Path
    args: list[str] = field(default_factory=list)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 10.0) -> float:
        t0 = time.monotonic()
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return time.monotonic() - t0

    def segments(self) -> list[str]:
        return sorted(p.name for p in Path("/dev/shm").glob(f"vt_{self.instance}*"))


def start(tmp_path: Path, *extra: str, instance: str | None = None, zmq_port: int | None = None,
          metrics_port: int | None = None) -> Daemon:
    zport, mport = zmq_port or free_port(), metrics_port or free_port()
    instance = instance or "t-" + uuid.uuid4().hex[:8]
    log_path = tmp_path / f"daemon-{instance}-{time.monotonic_ns()}.log"
    args = [sys.executable, "-m", "virtooair", "run", "--instance", instance, "--zmq-port", str(zport),
            "--metrics-port", str(mport), *extra]
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    return Daemon(proc, zport, mport, instance, log_path, args)


class Subscriber:
    def __init__(self, port: int) -> None:
        self.ctx = zmq.Context(1)
        self.sock = self.ctx.socket(zmq.SUB)
        self.sock.setsockopt(zmq.SUBSCRIBE, v1.POSE_TOPIC)
        self.sock.setsockopt(zmq.SUBSCRIBE, v1.STATUS_TOPIC)
        self.sock.setsockopt(zmq.RCVHWM, 10000)
        self.sock.connect(f"tcp://127.0.0.1:{port}")

    def frames(self, seconds: float) -> tuple[list[v1.PoseFrame], list[v1.StatusFrame]]:
        poses, statuses = [], []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if self.sock.poll(50):
                topic, payload = self.sock.recv_multipart()
                if topic == v1.POSE_TOPIC:
                    poses.append(v1.decode_pose(payload))
                elif topic == v1.STATUS_TOPIC:
                    statuses.append(v1.decode_status(payload))
        return poses, statuses

    def wait_first(self, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            p, _ = self.frames(0.2)
            if p:
                return True
        return False

    def close(self) -> None:
        self.sock.close(0)
        self.ctx.term()
