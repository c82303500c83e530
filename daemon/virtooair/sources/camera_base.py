"""Typed interface of camera sources (driver_camera: a V4L2 webcam; driver_video: a
video file for replay and tests).

A camera source never raises for conditions a user can fix while the daemon runs
(unplugged camera, missing file, a driver hiccup): ``read`` returns None and
``state`` / ``status`` say why.  Reads do not block for longer than one frame
interval; while reconnecting, ``retry_in_s`` tells the caller how long to sleep.
"""
from __future__ import annotations

import abc
import enum
from dataclasses import dataclass, field

import numpy as np


class CameraState(enum.Enum):
    CLOSED = "closed"              # not opened yet / closed by the caller
    STREAMING = "streaming"
    RECONNECTING = "reconnecting"  # device gone or failing; retried with backoff
    ENDED = "ended"                # a finite source (video file) has no more frames
    FAILED = "failed"              # cannot work without a user action (bad file, bad config)


class FrameFlag(enum.IntFlag):
    NONE = 0
    RECONNECTED = 1      # first frame after a reconnect
    DROPPED = 2          # frames were lost before this one (sequence gap / stall)
    LOOPED = 4           # a looping video restarted
    TIMESTAMP_HOST = 8   # capture time measured on the host, not taken from the driver


@dataclass(frozen=True)
class CameraFrame:
    image: np.ndarray        # (H, W, 3) uint8 BGR, owned by the caller
    seq: int                 # 0, 1, 2 ... per source, across reconnects
    t_capture_ns: int        # time.monotonic_ns() clock: when the frame was exposed/grabbed
    t_read_ns: int           # when read() returned it
    flags: FrameFlag = FrameFlag.NONE


@dataclass(frozen=True)
class CameraSettings:
    device: str | int = 0            # /dev/videoN, /dev/v4l/by-id/..., or an index
    width: int = 640
    height: int = 480
    fps: float = 30.0
    fourcc: str = "MJPG"             # "" = driver default
    buffer_size: int = 1             # frames queued in the driver: 1 = lowest latency
    exposure: float | None = None    # None = auto; else V4L2 exposure_absolute units
    focus: float | None = None       # None = autofocus; else the driver's focus units
    reconnect_initial_s: float = 0.25
    reconnect_max_s: float = 5.0
    max_consecutive_failures: int = 5

    def validate(self) -> None:
        if self.width <= 0 or self.height <= 0 or not (0 < self.fps <= 480):
            raise ValueError(f"camera: bad size/fps {self.width}x{self.height}@{self.fps}")
        if self.fourcc and len(self.fourcc) != 4:
            raise ValueError(f"camera: fourcc must be 4 characters, got {self.fourcc!r}")
        if self.buffer_size < 1:
            raise ValueError("camera: buffer_size must be >= 1")


@dataclass
class CameraStatus:
    state: CameraState = CameraState.CLOSED
    message: str = ""
    frames: int = 0
    failures: int = 0
    reconnects: int = 0
    width: int = 0                   # what the device actually delivers
    height: int = 0
    fps: float = 0.0
    fourcc: str = ""
    unsupported: list[str] = field(default_factory=list)   # settings the device refused


def release_capture(cap) -> None:
    """Release a cv2.VideoCapture, ignoring the errors a vanished device raises."""
    if cap is None:
        return
    import cv2
    try:
        cap.release()
    except (cv2.error, OSError, RuntimeError):
        pass


class CameraSource(abc.ABC):
    name: str = "?"

    def __init__(self) -> None:
        self.status = CameraStatus()

    @property
    def state(self) -> CameraState:
        return self.status.state

    @abc.abstractmethod
    def open(self) -> bool:
        """Try to start; False (with ``status``) when not possible right now."""

    @abc.abstractmethod
    def read(self) -> CameraFrame | None:
        """The next frame, or None (see ``state``)."""

    @abc.abstractmethod
    def close(self) -> None: ...

    @property
    def retry_in_s(self) -> float:
        """Seconds until the next reconnect attempt (0 when streaming)."""
        return 0.0

    def __enter__(self) -> CameraSource:
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()
