"""Validating session reader (proto/session_v1.md).

Never trusts the file: the chunk header has its own CRC, so a length is used only when
that CRC holds, and only if it is within ``MAX_PAYLOAD`` and the file; allocation is
bounded by both.  What happens to damage:

* file ends inside a chunk (crash while recording): the complete chunks are read, a
  warning says where the file was cut;
* payload CRC mismatch (flipped bytes): that chunk is skipped with a warning
  (``strict=True``: SessionError);
* damaged chunk header: the reader scans forward for the next chunk whose header CRC
  holds, and warns how many bytes it skipped;
* unknown chunk type (a newer minor version): skipped with one warning per type;
* newer major format: NewerFormatError; garbage / unknown version: SessionError.

Every loop advances through the file, so no input can make it hang.
"""
from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from ..shm import layouts
from . import format as fmt
from .records import map_to_frame, map_to_sample

log = logging.getLogger("virtooair.session")
_SCAN_BLOCK = 1 << 16
_MAX_WARNINGS = 20


@dataclass
class Chunk:
    offset: int
    type: int
    flags: int
    t_ns: int
    body: bytes

    def payload(self) -> dict[str, Any]:
        return fmt.decode_payload(self.flags, self.body)

    @property
    def type_name(self) -> str:
        try:
            return fmt.ChunkType(self.type).name.lower()
        except ValueError:
            return f"unknown type {self.type}"


class SessionReader:
    def __init__(self, path: str | Path, strict: bool = False) -> None:
        self.path = Path(path)
        self.strict = strict
        self.warnings: list[str] = []
        self.truncated = False
        self._n_warn = 0
        try:
            self._f: BinaryIO = open(self.path, "rb")
        except FileNotFoundError:
            raise fmt.SessionError(f"session file {self.path} not found") from None
        except IsADirectoryError:
            raise fmt.SessionError(f"{self.path} is a directory, not a session file") from None
        except OSError as e:
            raise fmt.SessionError(f"cannot open {self.path}: {e.strerror or e}") from None
        self.size = os.fstat(self._f.fileno()).st_size
        try:
            self.major, self.minor = fmt.parse_file_header(self._f.read(fmt.FILE_HEADER.size))
        except fmt.SessionError as e:
            self._f.close()
            raise type(e)(f"{self.path}: {e}") from None

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> SessionReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def warn(self, msg: str) -> None:
        # Bounded: a badly damaged file must not flood the log or memory.
        self._n_warn += 1
        if self._n_warn <= _MAX_WARNINGS:
            self.warnings.append(msg)
            log.warning("%s: %s", self.path.name, msg)

    def finish_warnings(self) -> None:
        extra = self._n_warn - _MAX_WARNINGS
        if extra > 0:
            msg = f"... and {extra} more problems of the kinds above"
            self.warnings.append(msg)
            log.warning("%s: %s", self.path.name, msg)

    def _problem(self, msg: str) -> None:
        if self.strict:
            raise fmt.SessionError(f"{self.path}: {msg}")
        self.warn(msg)

    def read_at(self, offset: int) -> Chunk | None:
        """The complete, CRC-valid chunk at ``offset`` (None if there is none)."""
        self._f.seek(offset)
        head = self._f.read(fmt.CHUNK_HEADER.size)
        if len(head) < fmt.CHUNK_HEADER.size:
            return None
        parsed = fmt.parse_chunk_header(head)
        if parsed is None:
            return None
        ctype, flags, length, t_ns = parsed
        end = offset + fmt.CHUNK_OVERHEAD + length
        if length > fmt.MAX_PAYLOAD or end > self.size:
            return None
        body = self._f.read(length)
        (crc,) = fmt.CHUNK_TRAILER.unpack(self._f.read(fmt.CHUNK_TRAILER.size))
        if fmt.zlib.crc32(body, fmt.zlib.crc32(head)) != crc:
            return None
        return Chunk(offset, ctype, flags, t_ns, body)

    def chunks(self) -> Iterator[Chunk]:
        """Every CRC-valid chunk in file order; damage is warned about (see module doc)."""
        off = fmt.FILE_HEADER.size
        while off < self.size:
            self._f.seek(off)
            head = self._f.read(fmt.CHUNK_HEADER.size)
            if len(head) < fmt.CHUNK_HEADER.size:
                self._cut(off, "a chunk header")
                return
            parsed = fmt.parse_chunk_header(head)
            if parsed is None:
                nxt = self._scan(off + 1)
                self._problem(f"damaged chunk header at offset {off}; skipped {nxt - off} bytes "
                              f"to {'the next valid chunk' if nxt < self.size else 'the end of the file'}")
                off = nxt
                continue
            ctype, flags, length, t_ns = parsed
            end = off + fmt.CHUNK_OVERHEAD + length
            if length > fmt.MAX_PAYLOAD:
                nxt = self._scan(off + 1)
                self._problem(f"chunk at offset {off} declares {length} bytes, over the {fmt.MAX_PAYLOAD}-byte "
                              f"limit; skipped {nxt - off} bytes")
                off = nxt
                continue
            if end > self.size:
                self._cut(off, f"a {length}-byte chunk that needs {end - self.size} more bytes than the file has")
                return
            body = self._f.read(length)
            (crc,) = fmt.CHUNK_TRAILER.unpack(self._f.read(fmt.CHUNK_TRAILER.size))
            if fmt.zlib.crc32(body, fmt.zlib.crc32(head)) != crc:
                self._problem(f"chunk at offset {off} ({_name(ctype)}, {length} bytes) fails its CRC "
                              "(damaged data); skipped")
            else:
                yield Chunk(off, ctype, flags, t_ns, body)
            off = end

    def _cut(self, off: int, what: str) -> None:
        self.truncated = True
        self.warn(f"file ends inside {what} at offset {off} (recording interrupted?); "
                  "using the complete chunks before it")

    def _scan(self, start: int) -> int:
        """Offset of the next chunk at or after ``start`` whose header CRC holds (or EOF)."""
        pos = start
        while pos < self.size:
            self._f.seek(pos)
            block = self._f.read(_SCAN_BLOCK + fmt.CHUNK_HEADER.size)
            i = 0
            while True:
                i = block.find(fmt.SYNC, i)
                if i < 0 or i + fmt.CHUNK_HEADER.size > len(block):
                    break
                if fmt.parse_chunk_header(block[i:i + fmt.CHUNK_HEADER.size]) is not None:
                    return pos + i
                i += 1
            if len(block) <= fmt.CHUNK_HEADER.size:
                break
            pos += _SCAN_BLOCK
        return self.size


def _name(ctype: int) -> str:
    try:
        return fmt.ChunkType(ctype).name.lower()
    except ValueError:
        return f"type {ctype}"


@dataclass
class Session:
    """A session loaded for replay: tracker samples in memory, camera frames by offset."""
    path: Path
    version: tuple[int, int]
    metadata: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    calibrations: list[tuple[int, dict[str, Any]]] = field(default_factory=list)
    samples: np.ndarray = field(default_factory=lambda: np.zeros(0, layouts.TRACKER_SAMPLE))
    camera: list[tuple[int, int]] = field(default_factory=list)  # (t_capture ns, chunk offset)
    end: dict[str, Any] | None = None
    warnings: list[str] = field(default_factory=list)
    truncated: bool = False

    @property
    def duration_s(self) -> float:
        if len(self.samples) < 2:
            return 0.0
        return (int(self.samples["t_sample"][-1]) - int(self.samples["t_sample"][0])) * 1e-9

    def frame(self, i: int) -> tuple[np.ndarray, int, int, int]:
        """Decode camera frame i (BGR image, t_capture, frame_index, flags)."""
        with SessionReader(self.path) as r:
            c = r.read_at(self.camera[i][1])
            if c is None:
                raise fmt.SessionError(f"camera frame {i} at offset {self.camera[i][1]} is unreadable")
            return map_to_frame(c.payload())


def load(path: str | Path, strict: bool = False) -> Session:
    """Read and validate a whole session; raises SessionError for unusable files."""
    with SessionReader(path, strict) as r:
        s = Session(r.path, (r.major, r.minor))
        recs: list[np.ndarray] = []
        unknown: dict[int, int] = {}
        last_t: int | None = None
        first = True
        for c in r.chunks():
            if first and c.type != fmt.ChunkType.HEADER:
                r.warn("first chunk is not a header chunk (metadata missing)")
            first = False
            if c.type not in fmt.ChunkType._value2member_map_:
                unknown[c.type] = unknown.get(c.type, 0) + 1
                continue
            try:
                p = c.payload()
                if c.type == fmt.ChunkType.TRACKER:
                    rec = np.zeros((), layouts.TRACKER_SAMPLE)
                    map_to_sample(p, rec)
                    t = int(rec["t_sample"])
                    if last_t is not None and t < last_t:
                        raise fmt.SessionError(f"timestamp goes back by {(last_t - t) * 1e-6:.3f} ms")
                    last_t = t
                    recs.append(rec)
                elif c.type == fmt.ChunkType.HEADER:
                    s.metadata = p
                elif c.type == fmt.ChunkType.CONFIG:
                    s.config = p
                elif c.type == fmt.ChunkType.CALIBRATION:
                    s.calibrations.append((c.t_ns, p))
                elif c.type == fmt.ChunkType.CAMERA:
                    s.camera.append((c.t_ns, c.offset))
                elif c.type == fmt.ChunkType.END:
                    s.end = p
            except fmt.SessionError as e:
                r._problem(f"chunk at offset {c.offset} ({c.type_name}): {e}; skipped")
        for t, n in sorted(unknown.items()):
            r.warn(f"skipped {n} chunk(s) of unknown type {t} (written by a newer virtooair {r.major}.{r.minor}?)")
        if s.end is None and not r.truncated:
            r.warn("no end marker: the recording did not finish cleanly")
        r.finish_warnings()
        s.samples = np.stack(recs) if recs else np.zeros(0, layouts.TRACKER_SAMPLE)
        s.warnings, s.truncated = r.warnings, r.truncated
        return s
