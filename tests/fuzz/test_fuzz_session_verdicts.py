"""Session files (proto/session_v1.md) with verdicts: mutants of the golden minimal.vts whose
fate the format defines -- refused with SessionError, or loaded with this many samples and
this warning -- at every byte position where the verdict is known (the file header, every
truncation, every byte of every tracker chunk).  Random mutants: tests/fuzz/test_fuzz_session.py."""
from __future__ import annotations

import struct
from pathlib import Path

import pytest

from virtooair.session import format as fmt
from virtooair.session.reader import load

GOLDEN = Path(__file__).resolve().parents[2] / "proto" / "session_v1" / "minimal.vts"
TRACKER, END = 4, 6


def _chunks(raw: bytes) -> list[tuple[int, int, int]]:
    """(offset, type, total bytes) of every chunk (24-byte header, payload, 4-byte CRC)."""
    out, off = [], fmt.FILE_HEADER.size
    while off < len(raw):
        sync, typ, _flags, length, _t, _hcrc = struct.unpack_from("<4sHHIqI", raw, off)
        assert sync == b"VTCK"
        out.append((off, typ, 24 + length + 4))
        off += 24 + length + 4
    assert off == len(raw)
    return out


RAW = GOLDEN.read_bytes()
CHUNKS = _chunks(RAW)
N_SAMPLES = sum(1 for _, t, _ in CHUNKS if t == TRACKER)


def _load(tmp_path: Path, data: bytes):
    p = tmp_path / "m.vts"
    p.write_bytes(data)
    return load(p)


def _samples_before(offset: int) -> int:
    return sum(1 for off, t, n in CHUNKS if t == TRACKER and off + n <= offset)


def test_the_golden_file_is_what_the_verdicts_assume(tmp_path):
    s = _load(tmp_path, RAW)
    assert N_SAMPLES == 3 and len(s.samples) == 3 and s.warnings == [] and CHUNKS[-1][1] == END


def test_every_truncation(tmp_path):
    bounds = {off for off, _, _ in CHUNKS}
    for n in range(len(RAW)):
        if n < fmt.FILE_HEADER.size:
            with pytest.raises(fmt.SessionError, match="shorter than the 16-byte session header"):
                _load(tmp_path, RAW[:n])
            continue
        s = _load(tmp_path, RAW[:n])
        assert len(s.samples) == _samples_before(n), n
        text = " ".join(s.warnings)
        if n in bounds:                                   # ends between chunks: complete, unfinished
            assert s.warnings == ["no end marker: the recording did not finish cleanly"], (n, s.warnings)
            assert not s.truncated
        else:                                             # ends inside a chunk: that chunk is dropped
            assert "file ends inside" in text and s.truncated, (n, s.warnings)


@pytest.mark.parametrize("byte", range(16))
def test_every_bit_of_the_file_header_is_refused(tmp_path, byte):
    for bit in range(8):
        m = bytearray(RAW)
        m[byte] ^= 1 << bit
        why = "bad magic" if byte < 8 else "CRC mismatch"
        with pytest.raises(fmt.SessionError, match=why):
            _load(tmp_path, bytes(m))


@pytest.mark.parametrize("k", [i for i, (_, t, _) in enumerate(CHUNKS) if t == TRACKER])
def test_any_damaged_byte_of_a_tracker_chunk_costs_that_sample_only(tmp_path, k):
    off, _, n = CHUNKS[k]
    for i in range(n):
        m = bytearray(RAW)
        m[off + i] ^= 0x5A
        s = _load(tmp_path, bytes(m))
        assert len(s.samples) == N_SAMPLES - 1, (i, s.warnings)
        assert s.end is not None, (i, s.warnings)                       # the END chunk is still read
        # the 24-byte header is CRC-checked on its own (the reader resyncs on "VTCK"); payload and
        # trailer bytes fail the chunk's CRC
        want = f"damaged chunk header at offset {off}" if i < 24 else f"chunk at offset {off} (tracker"
        assert len(s.warnings) == 1 and s.warnings[0].startswith(want), (i, s.warnings)
