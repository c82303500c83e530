"""USB webcam through OpenCV's V4L2 backend.
MJPG streams are taken as the compressed frames (``CAP_PROP_CONVERT_RGB`` off) and decoded
here with libjpeg-turbo (``decode_jpeg``): 1.4 ms instead of the backend's 2.3 ms for a
640 x 480 frame, and a frame larger than the configured size (a camera that ignored the
requested size) is decoded at a DCT-domain reduction (1/2, 1/4, 1/8) instead of in full and
then shrunk.  A backend that ignores the setting still returns BGR frames, used as they are.

Settings are applied in the order V4L2 drivers need (fourcc before the size, or many
UVC cameras fall back to YUYV at a low frame rate), each ``set`` result recorded, and
the delivered size / fps / fourcc read back.  Unplugging shows up as failing grabs or
a vanished device node: the capture is released and reopened with exponential backoff
(``/dev/v4l/by-id`` paths survive a replug into another port).  ``read`` never raises.
"""
from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np

from .camera_base import CameraFrame, CameraSettings, CameraSource, CameraState, FrameFlag, release_capture

log = logging.getLogger(__name__)

# V4L2 semantics of CAP_PROP_AUTO_EXPOSURE in OpenCV's backend: 1 = manual, 3 = auto.
_AUTO_EXPOSURE_MANUAL, _AUTO_EXPOSURE_AUTO = 1.0, 3.0


_REDUCED = ((8, cv2.IMREAD_REDUCED_COLOR_8), (4, cv2.IMREAD_REDUCED_COLOR_4), (2, cv2.IMREAD_REDUCED_COLOR_2))
_SOF = frozenset((0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF))


def jpeg_size(buf: np.ndarray | bytes) -> tuple[int, int] | None:
    """(width, height) from a JPEG's start-of-frame header, or None when there is none."""
    b = bytes(buf[:65536]) if isinstance(buf, np.ndarray) else buf[:65536]
    i = 2 if b[:2] == b"\xff\xd8" else -1
    while 0 <= i < len(b) - 9:
        if b[i] != 0xFF:
            return None
        marker = b[i + 1]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7 or marker == 0xFF:
            i += 1 if marker == 0xFF else 2
            continue
        length = (b[i + 2] << 8) | b[i + 3]
        if marker in _SOF:
            h, w = (b[i + 5] << 8) | b[i + 6], (b[i + 7] << 8) | b[i + 8]
            return (w, h) if w and h else None
        i += 2 + length
    return None


def decode_jpeg(buf: np.ndarray, size: tuple[int, int] | None = None) -> np.ndarray | None:
    """A compressed MJPG frame as BGR, or None when it is not a decodable JPEG.  ``size``
    (width, height), the size the stage wants: the largest DCT-domain reduction that keeps
    the frame at least that large is used (the rest is a resize of an already small image)."""
    data = np.ascontiguousarray(buf, dtype=np.uint8).reshape(-1)
    if data.size < 4:
        return None
    flag = cv2.IMREAD_COLOR
    if size is not None:
        wh = jpeg_size(data)
        if wh is not None:
            flag = next((f for k, f in _REDUCED if wh[0] // k >= size[0] and wh[1] // k >= size[1]), flag)
    try:
        img = cv2.imdecode(data, flag)
    except cv2.error:
        return None
    return img if isinstance(img, np.ndarray) and img.ndim == 3 and img.shape[2] == 3 else None


def as_bgr(img: Any, size: tuple[int, int] | None) -> np.ndarray | None:
    """What a capture returned -> BGR: a compressed frame (one row / one dimension of
    bytes) is decoded, a BGR image passed through, anything else is None."""
    if not isinstance(img, np.ndarray) or img.size == 0 or img.dtype != np.uint8:
        return None
    if img.ndim == 1 or (img.ndim == 2 and img.shape[0] == 1):
        return decode_jpeg(img, size)
    return img if img.ndim == 3 and img.shape[2] == 3 else None


def fourcc_to_str(code: float) -> str:
    c = int(code)
    s = "".join(chr((c >> (8 * i)) & 0xFF) for i in range(4))
    return s if s.isprintable() and c else ""


class V4L2Camera(CameraSource):
    name = "v4l2"

    def __init__(self, settings: CameraSettings = CameraSettings(),
                 capture_factory: Callable[..., Any] = cv2.VideoCapture,
                 clock: Callable[[], int] = time.monotonic_ns) -> None:
        super().__init__()
        settings.validate()
        self.settings = settings
        self._factory = capture_factory
        self._clock = clock
        self._cap: Any = None
        self._seq = 0
        self._fails = 0
        self._backoff = settings.reconnect_initial_s
        self._next_try_ns = 0
        self._pending = FrameFlag.NONE
        self._ever_open = False
        self._raw = False
        """MJPG frames arrive compressed (CAP_PROP_CONVERT_RGB off) and are decoded here."""

    # ------------------------------------------------------------------ open / close
    def _device_arg(self) -> str | int:
        d = self.settings.device
        if isinstance(d, str) and d.isdigit():
            return int(d)
        return d

    def open(self) -> bool:
        dev = self._device_arg()
        if isinstance(dev, str) and not os.path.exists(dev):
            return self._schedule_retry(f"{dev} not present (unplugged?)")
        try:
            cap = self._factory(dev, cv2.CAP_V4L2)
            ok = bool(cap.isOpened())
        except (cv2.error, OSError, RuntimeError) as e:   # a driver throwing must not kill the stage
            return self._schedule_retry(f"opening {dev!r} failed: {e}")
        if not ok:
            try:
                cap.release()
            except (cv2.error, OSError, RuntimeError):
                pass
            return self._schedule_retry(f"cannot open {dev!r}")
        self._cap = cap
        self._apply_settings()
        if self._ever_open:
            self.status.reconnects += 1
            self._pending |= FrameFlag.RECONNECTED
        self._ever_open = True
        self._fails = 0
        self._backoff = self.settings.reconnect_initial_s
        self.status.state = CameraState.STREAMING
        self.status.message = (f"{dev!r} {self.status.width}x{self.status.height}@{self.status.fps:g} "
                               f"{self.status.fourcc or '?'}")
        log.info("camera %s", self.status.message)
        return True

    def _set(self, prop: int, value: float, label: str) -> bool:
        try:
            ok = bool(self._cap.set(prop, float(value)))
        except (cv2.error, OSError, RuntimeError):
            ok = False
        if not ok and label not in self.status.unsupported:
            self.status.unsupported.append(label)
            log.info("camera: %s not supported by the device", label)
        return ok

    def _get(self, prop: int) -> float:
        try:
            v = float(self._cap.get(prop))
        except (cv2.error, OSError, RuntimeError, TypeError, ValueError):
            return 0.0
        return v if np.isfinite(v) else 0.0

    def _apply_settings(self) -> None:
        s = self.settings
        if s.fourcc:
            self._set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter.fourcc(*s.fourcc), f"fourcc {s.fourcc}")
        self._set(cv2.CAP_PROP_FRAME_WIDTH, s.width, "width")
        self._set(cv2.CAP_PROP_FRAME_HEIGHT, s.height, "height")
        self._set(cv2.CAP_PROP_FPS, s.fps, "fps")
        self._set(cv2.CAP_PROP_BUFFERSIZE, s.buffer_size, "buffer_size")
        # MJPG: hand us the compressed frames (decode_jpeg is faster than the backend's and
        # decodes an oversized frame at a reduction); other formats convert as before.
        self._raw = s.fourcc.upper() == "MJPG" and self._set(cv2.CAP_PROP_CONVERT_RGB, 0, "raw MJPG frames")
        if s.exposure is None:
            self._set(cv2.CAP_PROP_AUTO_EXPOSURE, _AUTO_EXPOSURE_AUTO, "auto_exposure")
        elif self._set(cv2.CAP_PROP_AUTO_EXPOSURE, _AUTO_EXPOSURE_MANUAL, "manual_exposure"):
            self._set(cv2.CAP_PROP_EXPOSURE, s.exposure, "exposure")
        if s.focus is None:
            self._set(cv2.CAP_PROP_AUTOFOCUS, 1, "autofocus")
        elif self._set(cv2.CAP_PROP_AUTOFOCUS, 0, "manual_focus"):
            self._set(cv2.CAP_PROP_FOCUS, s.focus, "focus")
        st = self.status
        st.width = int(self._get(cv2.CAP_PROP_FRAME_WIDTH))
        st.height = int(self._get(cv2.CAP_PROP_FRAME_HEIGHT))
        st.fps = self._get(cv2.CAP_PROP_FPS)
        st.fourcc = fourcc_to_str(self._get(cv2.CAP_PROP_FOURCC))
        if st.width and st.height and (st.width, st.height) != (s.width, s.height):
            log.warning("camera delivers %dx%d instead of %dx%d", st.width, st.height, s.width, s.height)

    def _release(self) -> None:
        release_capture(self._cap)
        self._cap = None

    def _schedule_retry(self, why: str) -> bool:
        self._release()
        self.status.state = CameraState.RECONNECTING
        self.status.message = why
        self._next_try_ns = self._clock() + int(self._backoff * 1e9)
        self._backoff = min(self.settings.reconnect_max_s, self._backoff * 2.0)
        log.warning("camera: %s; retrying in %.2f s", why, self.retry_in_s)
        return False

    def close(self) -> None:
        self._release()
        self.status.state = CameraState.CLOSED

    @property
    def retry_in_s(self) -> float:
        if self.status.state is not CameraState.RECONNECTING:
            return 0.0
        return max(0.0, (self._next_try_ns - self._clock()) / 1e9)

    # ------------------------------------------------------------------ frames
    def read(self) -> CameraFrame | None:
        st = self.status
        if st.state in (CameraState.CLOSED, CameraState.FAILED):
            return None
        if st.state is CameraState.RECONNECTING:
            if self._clock() < self._next_try_ns or not self.open():
                return None
        try:
            ok = bool(self._cap.grab())
            t_cap = self._clock()
            img = None
            if ok:
                ok, img = self._cap.retrieve()
        except (cv2.error, OSError, RuntimeError) as e:
            ok, img, t_cap = False, None, self._clock()
            st.message = f"capture error: {e}"
        img = as_bgr(img, (self.settings.width, self.settings.height)) if ok else None
        if img is None:
            st.failures += 1
            self._fails += 1
            self._pending |= FrameFlag.DROPPED
            if self._fails >= self.settings.max_consecutive_failures:
                self._schedule_retry(f"{self._fails} failed grabs (camera unplugged?)")
            return None
        self._fails = 0
        flags = self._pending | FrameFlag.TIMESTAMP_HOST
        self._pending = FrameFlag.NONE
        frame = CameraFrame(img, self._seq, t_cap, self._clock(), flags)
        self._seq += 1
        st.frames += 1
        return frame
