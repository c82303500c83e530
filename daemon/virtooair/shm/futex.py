"""Cross-process wake-ups on a 32-bit word in shared memory (Linux futex).

A waiting reader sleeps in the kernel (0 % CPU) until the writer bumps the word and
calls ``wake``.  Shared (non-private) futex operations work across processes that map
the same memory.  Where the syscall is unavailable (non-Linux), ``wait`` falls back to
short sleeps so behaviour stays correct, only less efficient.
"""
from __future__ import annotations

import ctypes
import errno
import os
import platform
import time

_SYS_FUTEX = {"x86_64": 202, "amd64": 202, "aarch64": 98, "arm64": 98, "armv7l": 240, "i686": 240}
FUTEX_WAIT = 0
FUTEX_WAKE = 1
_INT_MAX = 0x7FFFFFFF


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


try:
    _libc = ctypes.CDLL(None, use_errno=True)
    _syscall = _libc.syscall
    _syscall.restype = ctypes.c_long
    _NR = _SYS_FUTEX.get(platform.machine().lower())
    AVAILABLE = _NR is not None and os.uname().sysname == "Linux"
except (OSError, AttributeError):  # pragma: no cover - non-Linux
    AVAILABLE = False
    _NR = None


def wait(addr: int, expected: int, timeout_s: float | None) -> bool:
    """Sleep while the uint32 at ``addr`` equals ``expected`` (or until timeout).

    Returns False on timeout, True when woken or when the value already differs.
    Spurious wake-ups are possible: callers re-check their condition.
    """
    if not AVAILABLE or _NR is None:  # AVAILABLE implies a syscall number; the check tells mypy
        time.sleep(min(timeout_s if timeout_s is not None else 0.001, 0.001))
        return True
    ts_ptr = None
    if timeout_s is not None:
        timeout_s = max(timeout_s, 0.0)
        sec = int(timeout_s)
        ts = _Timespec(sec, int((timeout_s - sec) * 1e9))
        ts_ptr = ctypes.byref(ts)
    r = _syscall(ctypes.c_long(_NR), ctypes.c_void_p(addr), ctypes.c_int(FUTEX_WAIT),
                 ctypes.c_uint(expected & 0xFFFFFFFF), ts_ptr, None, ctypes.c_int(0))
    if r == 0:
        return True
    err = ctypes.get_errno()
    if err == errno.ETIMEDOUT:
        return False
    return True  # EAGAIN (value changed) or EINTR: let the caller re-check


def wake(addr: int) -> None:
    """Wake every process waiting on the word at ``addr``."""
    if AVAILABLE and _NR is not None:
        _syscall(ctypes.c_long(_NR), ctypes.c_void_p(addr), ctypes.c_int(FUTEX_WAKE),
                 ctypes.c_int(_INT_MAX), None, None, ctypes.c_int(0))
