"""The compiled hot path: the per-sample arithmetic of the 90 Hz chain in C.

Why C through ctypes: it needs nothing beyond a C compiler (Debian's ``gcc``) and the
standard library — no extra Python package, no Python headers, no JIT warm-up in each
stage process (a restarted stage is serving again within its 1 s budget).  The Python
modules stay the reference implementation (``tests/native`` holds the compiled code to
them on thousands of samples); ``[hot_path] compiled`` picks one:

- ``auto`` (default): the library when it builds and loads, else the Python reference
  (logged once);
- ``on``: the library or a configuration error;
- ``off``: the Python reference.

``load`` builds the library on first use when it is missing (``native.build``); the
supervisor does that once before starting the stages, ``make`` does it at install.
"""
from __future__ import annotations

import ctypes
import logging
from pathlib import Path

ABI_VERSION = 1
MODES = ("auto", "on", "off")
log = logging.getLogger("virtooair.native")


class NativeUnavailable(RuntimeError):
    """``compiled = "on"`` and the library cannot be built or loaded."""


_lib: ctypes.CDLL | None = None
_why: str | None = None


def _open(path: Path) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(path))
    lib.vt_abi_version.restype = ctypes.c_int
    got = lib.vt_abi_version()
    if got != ABI_VERSION:
        raise OSError(f"{path} has ABI {got}, expected {ABI_VERSION}")
    return lib


def load(mode: str = "auto") -> ctypes.CDLL | None:
    """The library, or None (mode ``off``, or ``auto`` and it is unavailable: the reason is
    logged once and kept in ``unavailable_reason()``).  Raises NativeUnavailable for ``on``."""
    global _lib, _why
    if mode not in MODES:
        raise ValueError(f"hot_path.compiled must be one of {MODES}, got {mode!r}")
    if mode == "off":
        return None
    if _lib is None and _why is None:
        from . import build as _build  # here, not at import: `python -m virtooair.native.build` runs it
        path: Path | None = None
        try:
            path = _build.build()
            _lib = _open(path)
        except (_build.BuildError, OSError) as e:
            # a library that exists but does not load: say why (mode/owner, noexec, ...)
            _why = _build.describe_load_error(path, e) if path is not None and isinstance(e, OSError) else str(e)
            log.warning("compiled hot path unavailable, using the Python reference: %s", _why)
    if _lib is None and mode == "on":
        raise NativeUnavailable(f"hot_path.compiled = \"on\" but the compiled library is unavailable: {_why}")
    return _lib


def unavailable_reason() -> str | None:
    return _why


def address(a) -> int:
    """Address of a C-contiguous numpy array's data, for the ``c_void_p`` arguments
    (taken once per buffer: the per-call cost of ``.ctypes`` is microseconds)."""
    if not a.flags["C_CONTIGUOUS"]:
        raise ValueError("native buffers must be C-contiguous")
    return int(a.ctypes.data)
