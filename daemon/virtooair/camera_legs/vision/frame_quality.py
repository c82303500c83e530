"""Is this camera frame usable?  Black (lens cap, dark room), overexposed (lamp,
sunlight), frozen (a driver repeating its last buffer) or malformed frames get a clear
state instead of being fed to the pose model.

Statistics are taken on a small grey thumbnail (80 x 60) so the check costs well
under a millisecond at 640 x 480.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass

import cv2
import numpy as np

_THUMB = (80, 60)


class FrameState(enum.Enum):
    OK = "ok"
    BLACK = "black"
    OVEREXPOSED = "overexposed"
    FROZEN = "frozen"
    INVALID = "invalid"       # wrong shape / dtype / empty


@dataclass(frozen=True)
class QualityConfig:
    black_mean: float = 10.0          # grey mean below this ...
    black_p99: float = 30.0           # ... and 99th percentile below this: black
    over_level: int = 250
    over_fraction: float = 0.6        # this share of pixels at >= over_level: overexposed
    frozen_mad: float = 0.05          # mean |diff| (8-bit) below this counts as identical ...
    frozen_frames: int = 5            # ... for this many consecutive frames: frozen


@dataclass(frozen=True)
class Quality:
    state: FrameState
    mean: float = 0.0
    p99: float = 0.0
    over_fraction: float = 0.0
    mad: float = float("nan")         # mean abs difference to the previous frame's thumbnail

    @property
    def usable(self) -> bool:
        return self.state is FrameState.OK


class FrameQuality:
    def __init__(self, config: QualityConfig = QualityConfig()) -> None:
        self.config = config
        self._prev: np.ndarray | None = None
        self._same = 0

    def reset(self) -> None:
        self._prev, self._same = None, 0

    def check(self, frame: np.ndarray | None) -> Quality:
        c = self.config
        if (frame is None or not isinstance(frame, np.ndarray) or frame.dtype != np.uint8
                or frame.ndim not in (2, 3) or frame.size == 0 or frame.shape[0] < 8 or frame.shape[1] < 8
                or (frame.ndim == 3 and frame.shape[2] not in (1, 3, 4))):
            return Quality(FrameState.INVALID)
        grey = frame if frame.ndim == 2 else cv2.cvtColor(
            frame, cv2.COLOR_BGRA2GRAY if frame.shape[2] == 4 else cv2.COLOR_BGR2GRAY) \
            if frame.shape[2] != 1 else frame[..., 0]
        thumb = cv2.resize(grey, _THUMB, interpolation=cv2.INTER_AREA).astype(np.float32)
        mean = float(thumb.mean())
        p99 = float(np.percentile(thumb, 99))
        over = float(np.mean(thumb >= c.over_level))
        mad = float("nan")
        if self._prev is not None:
            mad = float(np.mean(np.abs(thumb - self._prev)))
            self._same = self._same + 1 if mad < c.frozen_mad else 0
        self._prev = thumb
        if mean < c.black_mean and p99 < c.black_p99:
            state = FrameState.BLACK
        elif over >= c.over_fraction:
            state = FrameState.OVEREXPOSED
        elif self._same >= c.frozen_frames:
            state = FrameState.FROZEN
        else:
            state = FrameState.OK
        return Quality(state, mean, p99, over, mad)
