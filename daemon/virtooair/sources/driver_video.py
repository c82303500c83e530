"""A video file as a camera (replay, tests, benchmarks): same interface as the webcam.

Timestamps follow the file's frame rate from the moment of ``open`` (so replays look
like a live camera to the pipeline); with ``realtime`` the reads are paced to that
rate.  At the end the source loops or reports ENDED; a missing or unreadable file is
FAILED with a message, never an exception from ``read``.
"""
from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from .camera_base import CameraFrame, CameraSource, CameraState, FrameFlag, release_capture
from .driver_camera import as_bgr, fourcc_to_str

log = logging.getLogger(__name__)


class VideoFileSource(CameraSource):
    name = "video"

    def __init__(self, path: str | Path, loop: bool = False, realtime: bool = False,
                 fps: float | None = None, capture_factory: Callable[..., Any] = cv2.VideoCapture,
                 clock: Callable[[], int] = time.monotonic_ns,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        super().__init__()
        self.path = Path(path)
        self.loop = loop
        self.realtime = realtime
        self._fps_override = fps
        self._factory, self._clock, self._sleep = capture_factory, clock, sleep
        self._cap: Any = None
        self._seq = 0
        self._index = 0           # frame index within the current pass
        self._t0 = 0
        self._fps = 30.0
        self._pending = FrameFlag.NONE

    def open(self) -> bool:
        if not self.path.is_file():
            return self._fail(f"{self.path}: no such file")
        try:
            cap = self._factory(str(self.path))
            ok = bool(cap.isOpened())
        except (cv2.error, OSError, RuntimeError) as e:
            return self._fail(f"{self.path}: {e}")
        if not ok:
            return self._fail(f"{self.path}: not a readable video")
        self._cap = cap
        # An MJPG file: read the compressed frames and decode them with libjpeg-turbo
        # (driver_camera.decode_jpeg: ~40 % cheaper than the FFmpeg path's decode + convert).
        if fourcc_to_str(cap.get(cv2.CAP_PROP_FOURCC) or 0) == "MJPG":
            try:
                cap.set(cv2.CAP_PROP_FORMAT, -1)
            except (cv2.error, OSError, RuntimeError):
                pass
        fps = self._fps_override or float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self._fps = fps if np.isfinite(fps) and 1.0 <= fps <= 480.0 else 30.0
        st = self.status
        st.width = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH) or 0)
        st.height = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT) or 0)
        st.fps = self._fps
        st.state = CameraState.STREAMING
        st.message = f"{self.path.name} {st.width}x{st.height}@{self._fps:g}"
        self._t0 = self._clock()
        self._index = 0
        return True

    def _fail(self, why: str) -> bool:
        self.status.state = CameraState.FAILED
        self.status.message = why
        log.error("video source: %s", why)
        return False

    def close(self) -> None:
        release_capture(self._cap)
        self._cap = None
        if self.status.state is not CameraState.FAILED:
            self.status.state = CameraState.CLOSED

    def _grab(self) -> np.ndarray | None:
        try:
            ok, img = self._cap.read()
        except (cv2.error, OSError, RuntimeError):
            return None
        return as_bgr(img, None) if ok else None

    def read(self) -> CameraFrame | None:
        if self.status.state is not CameraState.STREAMING:
            return None
        img = self._grab()
        if img is None and self.loop and self._index > 0:
            try:
                self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            except (cv2.error, OSError, RuntimeError):
                pass
            self._pending |= FrameFlag.LOOPED
            img = self._grab()
        if img is None:
            self.status.state = CameraState.ENDED
            self.status.message = f"{self.path.name}: end after {self.status.frames} frames"
            return None
        if self._pending & FrameFlag.LOOPED:
            self._index = 0
        t_cap = self._t0 + int(round(self._seq * 1e9 / self._fps))
        if self.realtime:
            wait = (t_cap - self._clock()) / 1e9
            if wait > 0:
                self._sleep(wait)
        frame = CameraFrame(img, self._seq, t_cap, self._clock(), self._pending)
        self._pending = FrameFlag.NONE
        self._seq += 1
        self._index += 1
        self.status.frames += 1
        return frame
