"""Payload maps of tracker-sample and camera-frame chunks (proto/session_v1.md).

A tracker sample is stored field by field (names of shm.layouts.TRACKER_SAMPLE):
scalars as msgpack numbers, arrays as little-endian bytes.  Device arrays keep only
the slots up to the last valid one, so a 3-device Vive sample stays small.  Decoding
is by name, so a file outlives changes of the in-memory layout.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ..shm import layouts
from .format import SessionError

_DEV_FIELDS = ("dev_valid", "dev_role", "dev_pos", "dev_rot")
_GT_FIELDS = ("gt_root", "gt_quats")
_SCALARS = ("t_sample", "source_seq", "flags", "arm_span", "head_height", "has_gt")
CODECS = ("jpeg", "png")


def _field(name: str) -> tuple[np.dtype, tuple[int, ...]]:
    fields = layouts.TRACKER_SAMPLE.fields
    assert fields is not None  # a structured dtype always has fields; numpy's stubs say Optional
    sub = fields[name][0]
    return (sub.base, sub.shape) if sub.shape else (sub, ())


def sample_to_map(rec: np.ndarray) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in _SCALARS:
        v = rec[name].item()
        out[name] = v
    valid = np.flatnonzero(rec["dev_valid"])
    n = int(valid[-1]) + 1 if valid.size else 0
    out["n_dev"] = n
    for name in _DEV_FIELDS:
        out[name] = np.ascontiguousarray(rec[name][:n]).tobytes()
    out["buttons"] = np.ascontiguousarray(rec["buttons"]).tobytes()
    if rec["has_gt"]:
        for name in _GT_FIELDS:
            out[name] = np.ascontiguousarray(rec[name]).tobytes()
    return out


def map_to_sample(m: dict[str, Any], rec: np.ndarray) -> None:
    """Fill ``rec`` (zeroed TRACKER_SAMPLE) from a payload map; raises SessionError."""
    try:
        for name in _SCALARS:
            v = m[name]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise SessionError(f"tracker sample: {name} is not a number")
            rec[name] = v
        n = m["n_dev"]
        if not isinstance(n, int) or not 0 <= n <= layouts.MAX_DEVICES:
            raise SessionError(f"tracker sample: n_dev {n!r} outside 0..{layouts.MAX_DEVICES}")
        for name in _DEV_FIELDS:
            _put(rec, name, m[name], n)
        _put(rec, "buttons", m["buttons"], None)
        if rec["has_gt"]:
            for name in _GT_FIELDS:
                _put(rec, name, m[name], None)
    except KeyError as e:
        raise SessionError(f"tracker sample: missing field {e.args[0]}") from None
    except (OverflowError, ValueError) as e:
        raise SessionError(f"tracker sample: {e}") from None
    if not (np.isfinite(rec["dev_pos"]).all() and np.isfinite(rec["dev_rot"]).all()
            and np.isfinite(rec["gt_root"]).all() and np.isfinite(rec["gt_quats"]).all()):
        raise SessionError("tracker sample: non-finite pose values")


def _put(rec: np.ndarray, name: str, raw: Any, n: int | None) -> None:
    base, shape = _field(name)
    if n is not None:
        shape = (n,) + shape[1:]
    if not isinstance(raw, bytes) or len(raw) != base.itemsize * int(np.prod(shape)):
        raise SessionError(f"tracker sample: {name} has the wrong size")
    arr = np.frombuffer(raw, dtype=base.newbyteorder("<")).reshape(shape)
    if n is None:
        rec[name] = arr
    else:
        rec[name][:n] = arr


def encode_frame(bgr: np.ndarray, codec: str = "jpeg", jpeg_quality: int = 90) -> bytes:
    import cv2
    if codec not in CODECS:
        raise ValueError(f"camera codec {codec!r} is not one of {', '.join(CODECS)}")
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if codec == "jpeg" else [cv2.IMWRITE_PNG_COMPRESSION, 3]
    ok, buf = cv2.imencode(".jpg" if codec == "jpeg" else ".png", bgr, params)
    if not ok:
        raise ValueError("cv2.imencode failed")
    return buf.tobytes()


def frame_to_map(bgr: np.ndarray, t_capture: int, frame_index: int, flags: int = 0,
                 codec: str = "jpeg", jpeg_quality: int = 90) -> dict[str, Any]:
    h, w = bgr.shape[:2]
    c = 1 if bgr.ndim == 2 else bgr.shape[2]
    return {"t_capture": int(t_capture), "frame_index": int(frame_index), "flags": int(flags),
            "codec": codec, "width": int(w), "height": int(h), "channels": int(c),
            "data": encode_frame(bgr, codec, jpeg_quality)}


MAX_PIXELS = 8192 * 8192


def image_size(data: bytes, codec: str) -> tuple[int, int] | None:
    """(width, height) an encoded PNG/JPEG declares, read from its header without decoding,
    so a frame cannot make the decoder allocate more than it says; None if not found."""
    if codec == "png":
        if data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR" and len(data) >= 24:
            return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
        return None
    i = 2 if data[:2] == b"\xff\xd8" else len(data)
    while i + 9 <= len(data):  # JPEG: walk the marker segments up to a start-of-frame
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:
            i += 1
            continue
        seg = int.from_bytes(data[i + 2:i + 4], "big")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            return int.from_bytes(data[i + 7:i + 9], "big"), int.from_bytes(data[i + 5:i + 7], "big")
        if seg < 2:
            return None
        i += 2 + seg
    return None


def map_to_frame(m: dict[str, Any]) -> tuple[np.ndarray, int, int, int]:
    """(BGR image, t_capture, frame_index, flags); raises SessionError for bad frames."""
    import cv2
    try:
        codec, w, h, c, data = m["codec"], m["width"], m["height"], m["channels"], m["data"]
        t, idx, flags = int(m["t_capture"]), int(m["frame_index"]), int(m.get("flags", 0))
    except (KeyError, TypeError, ValueError) as e:
        raise SessionError(f"camera frame: missing or bad field {e}") from None
    if codec not in CODECS or not isinstance(data, bytes):
        raise SessionError(f"camera frame: unknown codec {codec!r}")
    if not (isinstance(w, int) and isinstance(h, int) and 0 < w * h <= MAX_PIXELS and c in (1, 3)):
        raise SessionError(f"camera frame: bad size {w}x{h}x{c}")
    if image_size(data, codec) != (w, h):
        raise SessionError(f"camera frame: the {codec} data does not declare the stated size {w}x{h}")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None or img.shape[:2] != (h, w) or (1 if img.ndim == 2 else img.shape[2]) != c:
        raise SessionError("camera frame: image data does not decode to the stated size")
    return img, t, idx, flags
