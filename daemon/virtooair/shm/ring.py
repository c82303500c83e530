"""Single-writer, many-reader ring buffer in POSIX shared memory.

Layout: a 64-byte header, then ``slots`` fixed-size slots, each a 64-byte slot header
(the seqlock word) followed by one record of a numpy structured dtype.  Items are
numbered from 1; item ``s`` lives in slot ``s % slots``.

Seqlock per slot: the writer stores ``2s-1`` (odd: being written), copies the record,
then stores ``2s`` (even: holds item s).  A reader copies the record between two reads
of the lock and accepts it only if both equal ``2s`` — so it never returns a torn slot
and knows when the writer lapped it (overrun).  Readers wait on a futex word in the
header, so a waiting reader costs no CPU.  Ordering relies on x86-64's total store
order / aarch64's ordered numpy calls being separate C calls; each store is one
aligned 8-byte write.

Segments are named ``vt_<instance>_<ring>`` so a restarted stage re-attaches; the
supervisor creates and unlinks them (see ``shm.registry``).
"""
from __future__ import annotations

import _posixshmem  # CPython's POSIX shm module, the one multiprocessing.shared_memory uses
import os
import sys
import threading
import time
import zlib
from dataclasses import dataclass
from multiprocessing import resource_tracker, shared_memory
from typing import Any, Final, TypeAlias

import numpy as np

from . import futex

MAGIC: Final[bytes] = b"VTRING1\0"
VERSION: Final[int] = 1
HEADER_BYTES: Final[int] = 64
SLOT_HEADER_BYTES: Final[int] = 64
_HDR = np.dtype([
    ("magic", "S8"), ("version", "<u4"), ("slots", "<u4"), ("stride", "<u8"),
    ("layout", "<u8"), ("creator_pid", "<u4"), ("wake", "<u4"), ("write_seq", "<u8"),
    ("pad", "u1", (16,)),
])
assert _HDR.itemsize == HEADER_BYTES
assert _HDR.fields is not None  # a structured dtype always has fields; numpy's stubs say Optional
_WAKE_OFFSET: Final[int] = _HDR.fields["wake"][1]


class RingError(RuntimeError):
    """A ring could not be created or attached (missing, wrong layout, ...)."""


class Overrun(Exception):
    """The requested item was overwritten before it could be read."""


def segment_name(instance: str, ring: str) -> str:
    return f"vt_{instance}_{ring}"


def layout_hash(dtype: np.dtype) -> int:
    return zlib.crc32(repr((dtype.descr, dtype.itemsize)).encode()) | (dtype.itemsize << 32)


def open_segment(name: str, create: bool, size: int = 0) -> shared_memory.SharedMemory:
    """SharedMemory without the resource tracker.

    Python < 3.13 registers every create *and attach* with the resource tracker, which
    then unlinks the segment when any attaching process exits.  Segment lifetime is the
    supervisor's job, so registration is suppressed (``track=False`` on 3.13+).
    """
    if sys.version_info >= (3, 13):
        return shared_memory.SharedMemory(name=name, create=create, size=size, track=False)
    with _NO_TRACK:
        orig = resource_tracker.register
        resource_tracker.register = lambda *a, **k: None
        try:
            return shared_memory.SharedMemory(name=name, create=create, size=size)
        finally:
            resource_tracker.register = orig


_NO_TRACK = threading.Lock()


def unlink_segment(name: str) -> None:
    """shm_unlink without telling the resource tracker (it never knew the segment)."""
    try:
        _posixshmem.shm_unlink("/" + name.lstrip("/"))
    except FileNotFoundError:
        pass


Record: TypeAlias = np.void | np.ndarray
"""One ring item as a reader gets it: a copy (np.void) or a 0-d view into the slot."""


@dataclass
class ReadResult:
    seq: int
    record: Record
    missed: int  # items skipped since the requested one because the writer lapped us


class Ring:
    """Handle on a ring segment; use ``Ring.create`` (writer side owner) or ``Ring.attach``."""

    def __init__(self, shm: shared_memory.SharedMemory, dtype: np.dtype, owner: bool) -> None:
        self._shm = shm
        self.dtype = np.dtype(dtype)
        self.owner = owner
        self.name = shm.name
        self._hdr = np.ndarray((), dtype=_HDR, buffer=shm.buf, offset=0)
        self.slots = int(self._hdr["slots"])
        stride = int(self._hdr["stride"])
        self._locks = np.ndarray((self.slots,), dtype="<u8", buffer=shm.buf, offset=HEADER_BYTES,
                                 strides=(stride,))
        self._records = np.ndarray((self.slots,), dtype=self.dtype, buffer=shm.buf,
                                   offset=HEADER_BYTES + SLOT_HEADER_BYTES, strides=(stride,))
        buf = shm.buf
        assert buf is not None  # an open segment is always mapped
        self._wake_addr = np.frombuffer(buf, dtype=np.uint8).ctypes.data + _WAKE_OFFSET
        self._seq = int(self._hdr["write_seq"])  # writer: last item written
        self.overruns = 0  # reader: items this handle missed
        self._claimed = 0

    # ---- lifetime -------------------------------------------------------------------
    @classmethod
    def create(cls, name: str, dtype: np.dtype, slots: int) -> Ring:
        if slots < 2:
            raise RingError(f"ring {name}: need at least 2 slots, got {slots}")
        dtype = np.dtype(dtype)
        stride = SLOT_HEADER_BYTES + -(-dtype.itemsize // 64) * 64
        size = HEADER_BYTES + stride * slots
        try:
            shm = open_segment(name, create=True, size=size)
        except FileExistsError:
            raise RingError(f"ring {name} already exists (another daemon, or a stale segment)") from None
        hdr = np.ndarray((), dtype=_HDR, buffer=shm.buf, offset=0)
        hdr["version"], hdr["slots"], hdr["stride"] = VERSION, slots, stride
        hdr["layout"], hdr["creator_pid"] = layout_hash(dtype), os.getpid()
        hdr["wake"], hdr["write_seq"] = 0, 0
        hdr["magic"] = MAGIC  # last: readers treat a segment without magic as not ready
        return cls(shm, dtype, owner=True)

    @classmethod
    def attach(cls, name: str, dtype: np.dtype, timeout_s: float = 0.0) -> Ring:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                shm = open_segment(name, create=False)
                break
            except FileNotFoundError:
                if time.monotonic() >= deadline:
                    raise RingError(f"ring {name} does not exist (is the daemon running?)") from None
                time.sleep(0.01)
        if shm.size < HEADER_BYTES:
            shm.close()
            raise RingError(f"ring {name}: segment too small")
        hdr = np.ndarray((), dtype=_HDR, buffer=shm.buf, offset=0)
        dtype = np.dtype(dtype)
        problem = None
        if hdr["magic"].item() != MAGIC.rstrip(b"\0"):
            problem = "not a virtooair ring"
        elif int(hdr["version"]) != VERSION:
            problem = f"ring version {int(hdr['version'])} != {VERSION}"
        elif int(hdr["layout"]) != layout_hash(dtype):
            problem = "record layout differs (daemon and stage from different versions?)"
        elif HEADER_BYTES + int(hdr["stride"]) * int(hdr["slots"]) > shm.size:
            problem = "segment smaller than its header says"
        if problem:
            del hdr
            shm.close()
            raise RingError(f"ring {name}: {problem}")
        del hdr
        return cls(shm, dtype, owner=False)

    def close(self) -> None:
        for attr in ("_hdr", "_locks", "_records"):
            self.__dict__.pop(attr, None)
        try:
            self._shm.close()
        except BufferError:  # a caller still holds a zero-copy view; the mapping dies with it
            pass

    def unlink(self) -> None:
        unlink_segment(self.name)

    # ---- writer ---------------------------------------------------------------------
    @property
    def write_seq(self) -> int:
        """Newest completely written item (0: none yet)."""
        return int(self._hdr["write_seq"])

    def claim(self) -> np.ndarray:
        """Zero-copy write: mark the next slot as being written and return a view on its
        record; fill it in place, then call ``commit``."""
        s = self._seq + 1
        i = s % self.slots
        self._locks[i] = 2 * s - 1
        self._claimed = s
        return self._records[i: i + 1].reshape(())

    def commit(self) -> int:
        s = self._claimed
        if s != self._seq + 1:
            raise RingError("commit without claim")
        self._locks[s % self.slots] = 2 * s
        self._seq = s
        self._hdr["write_seq"] = s
        self._hdr["wake"] = s & 0xFFFFFFFF
        futex.wake(self._wake_addr)
        return s

    def write(self, record: Any) -> int:
        """Copy one record (structured scalar, tuple or dict of fields) into the ring."""
        view = self.claim()
        if isinstance(record, dict):
            for k, v in record.items():
                view[k] = v
        else:
            view[...] = record
        return self.commit()

    # ---- reader ---------------------------------------------------------------------
    def _try(self, s: int, copy: bool) -> Record | None:
        """Record of item s, None if not written yet; raises Overrun if lapped/torn."""
        i = s % self.slots
        want = 2 * s
        l1 = int(self._locks[i])
        if l1 != want:
            if l1 > want:  # a later item is in (or going into) this slot
                raise Overrun(s)
            return None  # not written yet (or being written right now)
        rec = self._records[i].copy() if copy else self._records[i: i + 1].reshape(())
        if int(self._locks[i]) != want:
            raise Overrun(s)
        return rec

    def read(self, s: int, copy: bool = True) -> Record | None:
        if s < 1:
            return None
        return self._try(s, copy)

    def latest(self, copy: bool = True) -> ReadResult | None:
        """Newest item, or None when nothing was written yet."""
        for _ in range(16):
            s = self.write_seq
            if s == 0:
                return None
            try:
                rec = self._try(s, copy)
            except Overrun:
                continue  # the writer moved on while we copied; take the newer one
            if rec is not None:
                return ReadResult(s, rec, 0)
        return None

    def still_valid(self, s: int) -> bool:
        """After using a zero-copy view of item s: was it overwritten meanwhile?"""
        return int(self._locks[s % self.slots]) == 2 * s

    def next(self, after: int, timeout_s: float | None = None, copy: bool = True) -> ReadResult | None:
        """The item after ``after`` (or the oldest still held if we were lapped),
        waiting up to ``timeout_s`` without spinning.  None on timeout."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        target = after + 1
        missed = 0
        while True:
            wake_val = int(self._hdr["wake"])
            w = self.write_seq
            if w >= target:
                oldest = max(1, w - self.slots + 2)  # keep one slot of margin for the writer
                if target < oldest:
                    missed += oldest - target
                    target = oldest
                try:
                    rec = self._try(target, copy)
                except Overrun:
                    missed += 1
                    target += 1
                    continue
                if rec is not None:
                    self.overruns += missed
                    return ReadResult(target, rec, missed)
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                self.overruns += missed
                return None
            futex.wait(self._wake_addr, wake_val, remaining if remaining is not None else 1.0)

    def wait_newer(self, after: int, timeout_s: float | None) -> bool:
        """Block until an item newer than ``after`` exists (True) or timeout (False)."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            wake_val = int(self._hdr["wake"])
            if self.write_seq > after:
                return True
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                return False
            futex.wait(self._wake_addr, wake_val, remaining if remaining is not None else 1.0)
