"""Session file format v1 (spec: proto/session_v1.md): constants and the chunk codec.

A file is a 16-byte file header followed by append-only chunks:

    file header  magic(8) "\\x89VTSESS\\n" | major u16 | minor u16 | crc32(first 12 bytes) u32
    chunk        sync "VTCK" | type u16 | flags u16 | length u32 | t_ns i64 | header crc32 u32
                 | payload (length bytes) | crc32(chunk header + payload) u32

All integers little-endian.  Payloads are msgpack maps (never pickle or anything that
executes); flag bit 0 says the payload is zlib-compressed.  The header CRC lets a reader
trust a chunk's length before it reads the payload, and the sync word lets it find the
next chunk after damage.
"""
from __future__ import annotations

import enum
import struct
import zlib
from typing import Any, Final

import msgpack

MAGIC: Final[bytes] = b"\x89VTSESS\n"
FORMAT_MAJOR: Final[int] = 1
FORMAT_MINOR: Final[int] = 0
FILE_HEADER = struct.Struct("<8sHHI")
SYNC: Final[bytes] = b"VTCK"
CHUNK_HEADER = struct.Struct("<4sHHIqI")  # sync, type, flags, length, t_ns, header crc
CHUNK_TRAILER = struct.Struct("<I")
CHUNK_OVERHEAD: Final[int] = CHUNK_HEADER.size + CHUNK_TRAILER.size
MAX_PAYLOAD: Final[int] = 32 << 20
"""Largest payload (stored bytes) a writer emits and a reader accepts: a 4K PNG fits."""
MAX_INFLATED: Final[int] = 64 << 20
"""Largest payload after zlib decompression (a reader never inflates beyond it)."""
FLAG_ZLIB: Final[int] = 1 << 0
KNOWN_FLAGS: Final[int] = FLAG_ZLIB


class ChunkType(enum.IntEnum):
    HEADER = 1        # metadata: format version, created-by, devices; always the first chunk
    CONFIG = 2        # the daemon config as a map
    CALIBRATION = 3   # body calibration (arm span, head height, camera)
    TRACKER = 4       # one TRACKER_SAMPLE
    CAMERA = 5        # one encoded camera frame
    END = 6           # clean end of recording: counts and reason


class SessionError(ValueError):
    """The file cannot be read as a session (message says why and where)."""


class NewerFormatError(SessionError):
    """The file was written by a newer virtooair with an incompatible format."""


def file_header() -> bytes:
    head = FILE_HEADER.pack(MAGIC, FORMAT_MAJOR, FORMAT_MINOR, 0)[:12]
    return head + struct.pack("<I", zlib.crc32(head))


def parse_file_header(data: bytes) -> tuple[int, int]:
    """(major, minor) of a file header; raises SessionError / NewerFormatError."""
    if len(data) < FILE_HEADER.size:
        raise SessionError(f"file is {len(data)} bytes, shorter than the {FILE_HEADER.size}-byte session header")
    magic, major, minor, crc = FILE_HEADER.unpack_from(data)
    if magic != MAGIC:
        raise SessionError("not a virtooair session file (bad magic)")
    if zlib.crc32(data[:12]) != crc:
        raise SessionError("session file header is damaged (CRC mismatch)")
    if major > FORMAT_MAJOR:
        raise NewerFormatError(f"session format {major}.{minor} was written by a newer virtooair; "
                               f"this build reads format {FORMAT_MAJOR}.x — upgrade virtooair to replay it")
    if major != FORMAT_MAJOR:
        raise SessionError(f"unknown session format version {major}.{minor} (this build reads {FORMAT_MAJOR}.x)")
    return major, minor


def encode_chunk(ctype: int, t_ns: int, payload: dict[str, Any] | bytes, compress: bool = False) -> bytes:
    """One complete chunk.  ``payload`` is a map (packed with msgpack) or raw bytes."""
    body = msgpack.packb(payload, use_bin_type=True) if isinstance(payload, dict) else bytes(payload)
    flags = 0
    if compress:
        z = zlib.compress(body, 6)
        if len(z) < len(body):
            body, flags = z, FLAG_ZLIB
    if len(body) > MAX_PAYLOAD:
        raise SessionError(f"chunk payload of {len(body)} bytes exceeds the {MAX_PAYLOAD}-byte limit")
    head = struct.pack("<4sHHIq", SYNC, int(ctype), flags, len(body), int(t_ns))
    head += struct.pack("<I", zlib.crc32(head))
    return head + body + CHUNK_TRAILER.pack(zlib.crc32(body, zlib.crc32(head)))


def parse_chunk_header(data: bytes) -> tuple[int, int, int, int] | None:
    """(type, flags, length, t_ns) of a 24-byte chunk header, or None if it is damaged."""
    sync, ctype, flags, length, t_ns, crc = CHUNK_HEADER.unpack_from(data)
    if sync != SYNC or zlib.crc32(data[:CHUNK_HEADER.size - 4]) != crc:
        return None
    return ctype, flags, length, t_ns


def decode_payload(flags: int, body: bytes) -> dict[str, Any]:
    """Inflate (bounded) and unpack a map payload; raises SessionError."""
    if flags & ~KNOWN_FLAGS:
        raise SessionError(f"unknown chunk flags 0x{flags:x}")
    if flags & FLAG_ZLIB:
        d = zlib.decompressobj()
        try:
            body = d.decompress(body, MAX_INFLATED)
        except zlib.error as e:
            raise SessionError(f"bad compressed payload: {e}") from None
        if d.unconsumed_tail or not d.eof:
            raise SessionError(f"compressed payload inflates past {MAX_INFLATED} bytes or is incomplete")
    try:
        obj = msgpack.unpackb(body, raw=False, strict_map_key=True)
    except (msgpack.ExtraData, msgpack.FormatError, msgpack.StackError, ValueError, TypeError) as e:
        raise SessionError(f"payload is not valid msgpack: {e}") from None
    if not isinstance(obj, dict):
        raise SessionError(f"payload is a {type(obj).__name__}, expected a map")
    return obj
