"""Start a real daemon in a subprocess on free ports, for integration tests."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from virtooair.net import free_port
from virtooair.publish import subscriber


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


class Subscriber(subscriber.Subscriber):
    """Pose and status frames of a test daemon on loopback; a malformed frame fails the test."""

    def __init__(self, port: int) -> None:
        super().__init__(port, topics=subscriber.POSE_AND_STATUS, rcvhwm=10000, strict=True)
