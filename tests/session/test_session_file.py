"""Session file format v1: round trip, and every kind of bad input -> clear error or
warning-and-skip, never a crash or a hang (proto/session_v1.md)."""
import errno
import os
import struct
import zlib

import numpy as np
import pytest

from virtooair.session import NewerFormatError, RecordingError, SessionError, SessionWriter, load
from virtooair.session import format as fmt
from virtooair.session.reader import SessionReader
from virtooair.shm import layouts
from virtooair.sources.driver_synthetic import SyntheticSource

pytestmark = pytest.mark.timeout(30)
N = 60


def _samples(n=N):
    src = SyntheticSource(seed=3)
    out = np.zeros(n, layouts.TRACKER_SAMPLE)
    for i in range(n):
        src.read(out[i: i + 1].reshape(()), 0)
        out[i]["t_sample"] = 1_000_000_000 + i * 11_111_111
    out["dev_role"][:, 3] = 1  # a hip tracker in slot 3
    out["dev_valid"][:, 3] = 1
    out["dev_pos"][:, 3] = [0.1, 1.0, 0.2]
    out["buttons"][:, 1] = layouts.BUTTON_TRIGGER
    return out


@pytest.fixture
def session(tmp_path):
    path = tmp_path / "s.vts"
    recs = _samples()
    with SessionWriter(path, {"source": "synthetic"}, fsync="never") as w:
        w.write_config({"source": {"kind": "synthetic"}})
        w.write_calibration(recs[0]["t_sample"], {"arm_span": 1.7})
        for r in recs:
            w.write_sample(r)
    return path, recs


def test_round_trip_is_exact(session):
    path, recs = session
    s = load(path)
    assert s.warnings == [] and not s.truncated
    assert len(s.samples) == N and s.end["tracker_samples"] == N and s.end["reason"] == "stopped"
    for name in layouts.TRACKER_SAMPLE.names:
        assert np.array_equal(s.samples[name], recs[name]), name
    assert s.metadata["source"] == "synthetic" and s.metadata["format_version"] == "1.0"
    assert s.metadata["created_by"].startswith("virtooair ")
    assert s.config == {"source": {"kind": "synthetic"}}
    assert s.calibrations[0][1] == {"arm_span": 1.7}
    assert s.duration_s == pytest.approx((N - 1) * 11_111_111e-9)


def test_camera_frames_jpeg_and_lossless_png(tmp_path):
    rng = np.random.default_rng(0)
    img = np.zeros((48, 64, 3), np.uint8)
    img[10:30, 20:50] = (40, 180, 250)
    img += rng.integers(0, 5, img.shape, dtype=np.uint8)
    path = tmp_path / "cam.vts"
    with SessionWriter(path) as w:
        w.write_frame(img, 123, 7)
        w.write_frame(img, 456, 8, codec="png")
    s = load(path)
    assert [t for t, _ in s.camera] == [123, 456]
    jpg, t, idx, _ = s.frame(0)
    assert (t, idx) == (123, 7) and jpg.shape == img.shape
    assert np.abs(jpg.astype(int) - img).mean() < 4  # lossy but close
    png, t, idx, _ = s.frame(1)
    assert (t, idx) == (456, 8) and np.array_equal(png, img)  # lossless


def test_truncated_file_replays_complete_chunks_with_warning(session):
    path, _ = session
    data = path.read_bytes()
    offsets = [c.offset for c in SessionReader(path).chunks()]
    # cut in the middle of the 31st tracker chunk (chunks: header, config, calibration, samples...)
    cut = offsets[3 + 30] + 40
    path.write_bytes(data[:cut])
    s = load(path)
    assert len(s.samples) == 30 and s.truncated and s.end is None
    assert any("file ends inside" in w and str(offsets[33]) in w for w in s.warnings)
    # cut inside a chunk header, and right after the file header
    path.write_bytes(data[:offsets[5] + 10])
    assert len(load(path).samples) == 2
    path.write_bytes(data[:fmt.FILE_HEADER.size])
    s = load(path)
    assert len(s.samples) == 0 and any("no end marker" in w for w in s.warnings)


def test_flipped_payload_byte_fails_crc_and_is_skipped(session):
    path, recs = session
    offsets = [c.offset for c in SessionReader(path).chunks()]
    data = bytearray(path.read_bytes())
    data[offsets[10] + fmt.CHUNK_HEADER.size + 5] ^= 0x40  # inside the payload of sample 7
    path.write_bytes(bytes(data))
    s = load(path)
    assert len(s.samples) == N - 1
    assert any("fails its CRC" in w and str(offsets[10]) in w for w in s.warnings)
    assert 1_000_000_000 + 7 * 11_111_111 not in s.samples["t_sample"]
    with pytest.raises(SessionError, match="fails its CRC"):
        load(path, strict=True)


def test_flipped_header_byte_resyncs_to_next_chunk(session):
    path, _ = session
    offsets = [c.offset for c in SessionReader(path).chunks()]
    data = bytearray(path.read_bytes())
    data[offsets[10] + 9] ^= 0x01  # the length field: header CRC catches it
    path.write_bytes(bytes(data))
    s = load(path)
    assert len(s.samples) == N - 1
    assert any("damaged chunk header" in w for w in s.warnings)


def test_random_damage_never_crashes_or_hangs(session):
    path, _ = session
    clean = path.read_bytes()
    rng = np.random.default_rng(1)
    for trial in range(40):
        data = bytearray(clean)
        for i in rng.integers(fmt.FILE_HEADER.size, len(data), size=int(rng.integers(1, 30))):
            data[i] = int(rng.integers(0, 256))
        if trial % 4 == 0:
            data = data[: int(rng.integers(fmt.FILE_HEADER.size, len(data)))]
        path.write_bytes(bytes(data))
        s = load(path)
        assert len(s.samples) <= N
        assert np.isfinite(s.samples["dev_pos"]).all()
        assert len(s.warnings) <= 21  # bounded, summarised


def test_chunk_length_larger_than_file(session, tmp_path):
    path, _ = session
    offsets = [c.offset for c in SessionReader(path).chunks()]
    data = bytearray(path.read_bytes()[: offsets[8]])
    # a well-formed header (valid header CRC) that claims 10 MB more than the file holds
    head = struct.pack("<4sHHIq", fmt.SYNC, fmt.ChunkType.TRACKER, 0, 10_000_000, 0)
    data += head + struct.pack("<I", zlib.crc32(head)) + b"x" * 100
    path.write_bytes(bytes(data))
    s = load(path)
    assert len(s.samples) == 5 and s.truncated
    assert any("needs" in w and "more bytes than the file has" in w for w in s.warnings)
    # over the format's maximum chunk size: refused before any allocation, skipped
    big = tmp_path / "big.vts"
    head = struct.pack("<4sHHIq", fmt.SYNC, fmt.ChunkType.CAMERA, 0, fmt.MAX_PAYLOAD + 1, 0)
    big.write_bytes(fmt.file_header() + head + struct.pack("<I", zlib.crc32(head)))
    s = load(big)
    assert len(s.samples) == 0 and any("over the" in w and "limit" in w for w in s.warnings)


def _with_version(path, major, minor):
    data = bytearray(path.read_bytes())
    head = struct.pack("<8sHH", fmt.MAGIC, major, minor)
    data[:16] = head + struct.pack("<I", zlib.crc32(head))
    path.write_bytes(bytes(data))


def test_unknown_and_newer_format_versions(session):
    path, _ = session
    _with_version(path, 2, 0)
    with pytest.raises(NewerFormatError, match="newer virtooair.*upgrade"):
        load(path)
    _with_version(path, 0, 9)
    with pytest.raises(SessionError, match="unknown session format version 0.9"):
        load(path)
    data = bytearray(path.read_bytes())
    data[12] ^= 0xFF  # header CRC
    path.write_bytes(bytes(data))
    with pytest.raises(SessionError, match="header is damaged"):
        load(path)
    path.write_bytes(b"PK\x03\x04 not a session at all")
    with pytest.raises(SessionError, match="not a virtooair session"):
        load(path)
    path.write_bytes(b"")
    with pytest.raises(SessionError, match="shorter than"):
        load(path)


def test_session_from_newer_minor_version_skips_unknown_chunks(session):
    path, _ = session
    _with_version(path, 1, 3)
    with open(path, "r+b") as f:  # insert an unknown chunk type before the end marker
        f.seek(0, 2)
        f.write(fmt.encode_chunk(42, 0, {"future": True}))
        f.write(fmt.encode_chunk(42, 0, b"\x00raw"))
    s = load(path)
    assert len(s.samples) == N and s.version == (1, 3)
    assert any("2 chunk(s) of unknown type 42" in w for w in s.warnings)


def test_bad_payloads_are_skipped_not_fatal(tmp_path):
    path = tmp_path / "bad.vts"
    rec = _samples(2)
    with SessionWriter(path) as w:
        w.write_sample(rec[0])
        w.write_chunk(fmt.ChunkType.TRACKER, 0, b"\xc1 not msgpack")
        w.write_chunk(fmt.ChunkType.TRACKER, 0, {"t_sample": 1})  # missing fields
        m = __import__("virtooair.session.records", fromlist=["x"]).sample_to_map(rec[1])
        m["dev_pos"] = m["dev_pos"][:-8]
        w.write_chunk(fmt.ChunkType.TRACKER, 0, m)  # wrong array size
        w.write_chunk(fmt.ChunkType.CAMERA, 0, {"codec": "exe", "data": b"MZ", "width": 2, "height": 2, "channels": 3, "t_capture": 0, "frame_index": 0})
        w.write_sample(rec[1])
    s = load(path)
    assert len(s.samples) == 2
    text = "\n".join(s.warnings)
    assert "not valid msgpack" in text and "missing field" in text and "wrong size" in text
    assert len(s.camera) == 1 and "unknown codec" in pytest.raises(SessionError, s.frame, 0).value.args[0]


def test_zlib_bomb_is_bounded(tmp_path):
    path = tmp_path / "bomb.vts"
    body = zlib.compress(b"\x00" * (fmt.MAX_INFLATED + 1000), 9)
    head = struct.pack("<4sHHIq", fmt.SYNC, fmt.ChunkType.CONFIG, fmt.FLAG_ZLIB, len(body), 0)
    head += struct.pack("<I", zlib.crc32(head))
    path.write_bytes(fmt.file_header() + head + body + struct.pack("<I", zlib.crc32(body, zlib.crc32(head))))
    s = load(path)
    assert any("inflates past" in w for w in s.warnings)


def test_timestamps_going_back_are_skipped(tmp_path):
    path = tmp_path / "t.vts"
    rec = _samples(3)
    rec[2]["t_sample"] = rec[0]["t_sample"] - 5
    with SessionWriter(path) as w:
        for r in rec:
            w.write_sample(r)
    s = load(path)
    assert len(s.samples) == 2 and any("goes back" in w for w in s.warnings)


def test_writer_refuses_overwrite_and_reports_disk_full(tmp_path, monkeypatch):
    path = tmp_path / "x.vts"
    SessionWriter(path).close()
    with pytest.raises(RecordingError, match="exists"):
        SessionWriter(path)
    SessionWriter(path, overwrite=True).close()
    # /dev/full: every write fails with ENOSPC
    if os.path.exists("/dev/full"):
        with pytest.raises(RecordingError, match="disk full"):
            SessionWriter("/dev/full", overwrite=True)
    w = SessionWriter(tmp_path / "y.vts")
    real = os.write

    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(os, "write", full)
    with pytest.raises(RecordingError, match="disk full.*recording stopped"):
        w.write_sample(_samples(1)[0])
    assert w.closed
    monkeypatch.setattr(os, "write", real)
    w.close()  # no second error
    s = load(tmp_path / "y.vts")  # what was written before is readable
    assert s.metadata["format_version"] == "1.0" and any("no end marker" in m for m in s.warnings)


def test_nothing_executable_in_the_format():
    # payloads are msgpack: an ext type (the only msgpack hook) stays inert data
    import msgpack
    body = msgpack.packb({"x": msgpack.ExtType(99, b"__import__('os')")})
    out = fmt.decode_payload(0, body)
    assert isinstance(out["x"], msgpack.ExtType)
    with pytest.raises(SessionError, match="expected a map"):
        fmt.decode_payload(0, msgpack.packb([1, 2]))
    with pytest.raises(SessionError, match="unknown chunk flags"):
        fmt.decode_payload(0x80, body)


def test_camera_frame_claiming_a_huge_image_is_refused_before_decoding(tmp_path):
    from virtooair.session.records import encode_frame, image_size
    img = np.zeros((30, 40, 3), np.uint8)
    for codec in ("jpeg", "png"):
        assert image_size(encode_frame(img, codec), codec) == (40, 30)
    png = bytearray(encode_frame(img, "png"))
    png[16:24] = (60000).to_bytes(4, "big") + (60000).to_bytes(4, "big")  # IHDR says 60000 x 60000
    path = tmp_path / "huge.vts"
    with SessionWriter(path) as w:
        w.write_chunk(fmt.ChunkType.CAMERA, 0, {"codec": "png", "width": 40, "height": 30, "channels": 3,
                                                "t_capture": 0, "frame_index": 0, "data": bytes(png)})
    s = load(path)
    with pytest.raises(SessionError, match="does not declare the stated size"):
        s.frame(0)
