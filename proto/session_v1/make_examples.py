"""Regenerate the golden session files in this folder (deterministic: fixed times).

    .venv/bin/python proto/session_v1/make_examples.py

Each file is described in index.json (what a reader must do with it); the test
tests/session/test_golden_sessions.py checks the reader against them and checks that
this script still produces the same bytes.
"""
from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import numpy as np

from virtooair.session import format as fmt
from virtooair.session.records import sample_to_map
from virtooair.shm import layouts

HERE = Path(__file__).resolve().parent


def _sample(i: int) -> np.ndarray:
    r = np.zeros((), layouts.TRACKER_SAMPLE)
    r["t_sample"] = 5_000_000_000 + i * 11_111_111
    r["source_seq"] = i + 1
    r["flags"] = 0b100111  # HMD + both controllers tracked, CALIBRATED
    r["dev_valid"][:3] = 1
    r["dev_pos"][0] = (0.0, 1.70, 0.0)
    r["dev_pos"][1] = (0.25 + 0.01 * i, 1.10, -0.20)
    r["dev_pos"][2] = (-0.25, 1.10, -0.20)
    r["dev_rot"][:3] = (0.0, 0.0, 0.0, 1.0)
    r["buttons"][1] = layouts.BUTTON_TRIGGER if i == 1 else 0
    r["arm_span"], r["head_height"] = 1.72, 1.70
    return r


def minimal() -> bytes:
    out = fmt.file_header()
    out += fmt.encode_chunk(fmt.ChunkType.HEADER, 4_900_000_000, {
        "format_version": "1.0", "created_by": "virtooair 0.1.0", "created_wall_ns": 1_700_000_000_000_000_000,
        "host_os": "Linux", "max_devices": 11, "tracker_roles": list(layouts.TRACKER_ROLES),
        "source": "openvr", "rate_hz": 90.0, "user": "local",
        "devices": {"slots": ["hmd", "left_controller", "right_controller"]}})
    out += fmt.encode_chunk(fmt.ChunkType.CONFIG, 4_900_000_001, {"source": {"kind": "openvr", "rate_hz": 90.0}})
    out += fmt.encode_chunk(fmt.ChunkType.CALIBRATION, 5_000_000_000, {"arm_span": 1.72, "head_height": 1.70})
    for i in range(3):
        out += fmt.encode_chunk(fmt.ChunkType.TRACKER, int(_sample(i)["t_sample"]), sample_to_map(_sample(i)))
    out += fmt.encode_chunk(fmt.ChunkType.END, 5_100_000_000, {"reason": "stopped", "tracker_samples": 3,
                                                               "camera_frames": 0, "duration_ns": 22_222_222})
    return out


def _offsets(data: bytes) -> list[int]:
    offs, off = [], fmt.FILE_HEADER.size
    while off < len(data):
        offs.append(off)
        off += fmt.CHUNK_OVERHEAD + struct.unpack_from("<I", data, off + 8)[0]
    return offs


def _version(data: bytes, major: int, minor: int) -> bytes:
    head = struct.pack("<8sHH", fmt.MAGIC, major, minor)
    return head + struct.pack("<I", zlib.crc32(head)) + data[16:]


def examples() -> dict[str, tuple[bytes, dict]]:
    ok = minimal()
    offs = _offsets(ok)
    flipped = bytearray(ok)
    flipped[offs[4] + fmt.CHUNK_HEADER.size + 3] ^= 0x10  # payload of the second sample
    end = offs[-1]
    unknown = _version(ok[:end] + fmt.encode_chunk(200, 5_050_000_000, {"added_in": "1.1"}) + ok[end:], 1, 1)
    huge = struct.pack("<4sHHIq", fmt.SYNC, fmt.ChunkType.TRACKER, 0, 0x7FFF_FFF0, 5_040_000_000)
    huge += struct.pack("<I", zlib.crc32(huge))
    past = struct.pack("<4sHHIq", fmt.SYNC, fmt.ChunkType.CAMERA, 0, 1_000_000, 5_040_000_000)
    past += struct.pack("<I", zlib.crc32(past))
    return {
        "minimal": (ok, {"samples": 3, "warnings": [], "error": None}),
        "truncated": (ok[: offs[5] + 30], {"samples": 2, "warnings": ["file ends inside"], "error": None}),
        "flipped_payload": (bytes(flipped), {"samples": 2, "warnings": ["fails its CRC"], "error": None}),
        "unknown_chunk_v1_1": (unknown, {"samples": 3, "warnings": ["unknown type 200"], "error": None}),
        "chunk_larger_than_file": (ok[:offs[5]] + huge + b"\0" * 64,
                                   {"samples": 2, "warnings": ["over the"], "error": None}),
        "chunk_past_eof": (ok[:offs[5]] + past + b"\xff" * 100,
                           {"samples": 2, "warnings": ["more bytes than the file has"], "error": None}),
        "newer_major_v2": (_version(ok, 2, 0), {"samples": 0, "warnings": [], "error": "NewerFormatError"}),
        "unknown_version_v0": (_version(ok, 0, 1), {"samples": 0, "warnings": [], "error": "SessionError"}),
        "bad_magic": (b"\x89PNG\r\n\x1a\n" + ok[8:], {"samples": 0, "warnings": [], "error": "SessionError"}),
    }


def main() -> None:
    index = []
    for name, (data, expect) in examples().items():
        (HERE / f"{name}.vts").write_bytes(data)
        index.append({"name": name, "bytes": len(data), **expect})
    (HERE / "index.json").write_text(json.dumps(index, indent=1) + "\n")


if __name__ == "__main__":
    main()
