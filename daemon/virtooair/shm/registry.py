"""Which rings a daemon instance has, who owns their lifetime, and stale-segment cleanup.

The supervisor takes an exclusive lock for its instance (so a second daemon with the
same instance name is refused), removes every ``vt_<instance>_*`` segment left behind by
a daemon that was killed, creates the rings, and unlinks them on shutdown.
"""
from __future__ import annotations

import fcntl
import logging
import os
from pathlib import Path

from .ring import segment_name

log = logging.getLogger(__name__)
SHM_DIR = Path("/dev/shm")


class InstanceLock:
    """flock on a file in /dev/shm; held for the supervisor's lifetime."""

    def __init__(self, instance: str) -> None:
        self.instance = instance
        self.path = SHM_DIR / f"vt_{instance}.lock"
        self._fd: int | None = None

    def acquire(self) -> bool:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return False
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return True

    def holder_pid(self) -> int | None:
        try:
            return int(self.path.read_text().strip() or 0) or None
        except (OSError, ValueError):
            return None

    def release(self) -> None:
        if self._fd is not None:
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass
            os.close(self._fd)
            self._fd = None


def instance_segments(instance: str) -> list[Path]:
    prefix = segment_name(instance, "")
    return sorted(p for p in SHM_DIR.glob(prefix + "*") if p.is_file())


def remove_stale(instance: str) -> int:
    """Unlink all segments of ``instance``; call only while holding its lock."""
    n = 0
    for p in instance_segments(instance):
        try:
            p.unlink()
            n += 1
        except FileNotFoundError:
            pass
        except PermissionError as e:
            raise PermissionError(f"cannot remove stale shared memory {p}: {e}") from e
    if n:
        log.warning("removed %d stale shared-memory segment(s) of instance %r left by a killed daemon",
                    n, instance)
    return n
