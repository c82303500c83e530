"""Which of a stage's two processes is the active one: the holder of an ``flock`` on a
file in the supervisor's run folder.

The merged fusion stage (upper body + fusion + publisher) is the one process every
published frame goes through, so it runs twice: the standby loads the models and warms
up exactly as the active one does, then blocks on the lock.  The kernel drops a lock the
instant its holder dies (SIGKILL and segfaults included), so the standby takes over
within milliseconds, binds the publisher and serves; clients see one ZeroMQ reconnect
instead of a restart that reloads the models.  The supervisor then starts a new standby.
"""
from __future__ import annotations

import fcntl
import os
import threading
from collections.abc import Callable
from pathlib import Path

_POLL_S = 0.1      # how often a waiting standby looks whether it was asked to stop


class StandbyLock:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
        self._got = threading.Event()

    def _block(self) -> None:
        fcntl.flock(self._fd, fcntl.LOCK_EX)        # returns when the holder is gone
        self._got.set()

    def acquire(self, stopping: Callable[[], bool]) -> bool:
        """Block until this process holds the lock (True) or ``stopping()`` (False).

        The blocking ``flock`` runs in a daemon thread: the main thread stays free to
        notice a stop request (SIGTERM sets a flag, it does not interrupt ``flock``), and
        a stopped standby's process exit ends the thread."""
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            pass
        threading.Thread(target=self._block, name="standby-lock", daemon=True).start()
        while not self._got.wait(_POLL_S):
            if stopping():
                return False
        return not stopping()
