"""Append-only session writer (proto/session_v1.md).

Every chunk is written with one ``os.write`` loop on an O_APPEND descriptor, so a crash
leaves at most one partial chunk at the end (the reader replays up to it).  fsync
policy: ``chunk`` (every chunk: safest, slowest), ``interval`` (at most once a second:
a power cut loses <= 1 s), ``never`` (the OS decides; a clean close still fsyncs).
A write error (disk full, I/O error) raises ``RecordingError`` once and leaves the
writer closed: the caller stops recording, nothing else.
"""
from __future__ import annotations

import errno
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..shm import layouts
from . import format as fmt
from .records import frame_to_map, sample_to_map

FSYNC_POLICIES = ("chunk", "interval", "never")


class RecordingError(RuntimeError):
    """Recording stopped (the message says why: disk full, permission, I/O error)."""


def _describe(e: OSError, path: Path) -> str:
    if e.errno == errno.ENOSPC:
        return f"disk full while writing {path}; recording stopped (the file holds what was written so far)"
    if e.errno == errno.EDQUOT:
        return f"disk quota exceeded while writing {path}; recording stopped"
    return f"cannot write {path}: {e.strerror or e}; recording stopped"


class SessionWriter:
    def __init__(self, path: str | Path, metadata: dict[str, Any] | None = None, *, fsync: str = "interval",
                 overwrite: bool = False, compress: bool = True) -> None:
        if fsync not in FSYNC_POLICIES:
            raise ValueError(f"fsync policy {fsync!r} is not one of {', '.join(FSYNC_POLICIES)}")
        self.path = Path(path)
        self.fsync = fsync
        self.compress = compress
        self.counts = {"tracker": 0, "camera": 0, "chunks": 0, "bytes": 0}
        self._last_sync = time.monotonic()
        self._t_first: int | None = None
        self._t_last = 0
        flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | (os.O_TRUNC if overwrite else os.O_EXCL)
        try:
            self._fd: int | None = os.open(self.path, flags | getattr(os, "O_CLOEXEC", 0), 0o644)
        except FileExistsError:
            raise RecordingError(f"{self.path} exists; choose another file or pass --force") from None
        except OSError as e:
            raise RecordingError(f"cannot create {self.path}: {e.strerror or e}") from None
        self._write(fmt.file_header())
        meta = {"format_version": f"{fmt.FORMAT_MAJOR}.{fmt.FORMAT_MINOR}", "created_by": f"virtooair {__version__}",
                "created_wall_ns": time.time_ns(), "host_os": platform.system(),
                "max_devices": layouts.MAX_DEVICES, "tracker_roles": list(layouts.TRACKER_ROLES)}
        meta.update(metadata or {})
        self.write_chunk(fmt.ChunkType.HEADER, time.monotonic_ns(), meta)

    @property
    def closed(self) -> bool:
        return self._fd is None

    def _write(self, data: bytes) -> None:
        if self._fd is None:
            raise RecordingError(f"{self.path}: recording already stopped")
        view = memoryview(data)
        try:
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
            if self.fsync == "chunk" or (self.fsync == "interval" and time.monotonic() - self._last_sync >= 1.0):
                os.fsync(self._fd)
                self._last_sync = time.monotonic()
        except OSError as e:
            self._abort()
            raise RecordingError(_describe(e, self.path)) from None
        self.counts["bytes"] += len(data)

    def _abort(self) -> None:
        fd, self._fd = self._fd, None
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass

    def write_chunk(self, ctype: int, t_ns: int, payload: dict[str, Any] | bytes, compress: bool = False) -> None:
        self._write(fmt.encode_chunk(ctype, t_ns, payload, compress))
        self.counts["chunks"] += 1

    def write_config(self, cfg: dict[str, Any]) -> None:
        self.write_chunk(fmt.ChunkType.CONFIG, time.monotonic_ns(), cfg)

    def write_calibration(self, t_ns: int, calib: dict[str, Any]) -> None:
        self.write_chunk(fmt.ChunkType.CALIBRATION, t_ns, calib)

    def write_sample(self, rec: np.ndarray) -> None:
        t = int(rec["t_sample"])
        self.write_chunk(fmt.ChunkType.TRACKER, t, sample_to_map(rec), self.compress)
        self._span(t)
        self.counts["tracker"] += 1

    def write_frame(self, bgr: np.ndarray, t_capture: int, frame_index: int, flags: int = 0,
                    codec: str = "jpeg", jpeg_quality: int = 90) -> None:
        self.write_chunk(fmt.ChunkType.CAMERA, t_capture,
                         frame_to_map(bgr, t_capture, frame_index, flags, codec, jpeg_quality))
        self._span(t_capture)
        self.counts["camera"] += 1

    def _span(self, t: int) -> None:
        if self._t_first is None:
            self._t_first = t
        self._t_last = max(self._t_last, t)

    def close(self, reason: str = "stopped", extra: dict[str, Any] | None = None) -> None:
        """Write the end marker, fsync and close.  Safe to call twice or after an error."""
        if self._fd is None:
            return
        end = {"reason": reason, "tracker_samples": self.counts["tracker"], "camera_frames": self.counts["camera"],
               "duration_ns": (self._t_last - self._t_first) if self._t_first is not None else 0, **(extra or {})}
        try:
            self.write_chunk(fmt.ChunkType.END, time.monotonic_ns(), end)
            if self._fd is not None:
                os.fsync(self._fd)
        except OSError as e:
            raise RecordingError(_describe(e, self.path)) from None
        finally:
            self._abort()

    def __enter__(self) -> SessionWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close("stopped" if exc[0] is None else "error")
