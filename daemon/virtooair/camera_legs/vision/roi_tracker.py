"""Which part of the frame the landmark model looks at, frame to frame.

Order of attempts per frame (stops at the first that finds a person):

1. the ROI from the previous frame's auxiliary landmarks (mediapipe's tracking
   mode) — cheap, and immune to moving objects or light changes because the
   background is not involved;
2. the person detector, choosing among several people the one that overlaps the
   previous ROI or the background blob most (so a second person walking by does not
   steal the avatar);
3. an upright ROI around the background mask's blob (the paper's tight box) when the
   detector misses, e.g. an unusual pose.

States: TRACKING (1 succeeded), DETECTED (2 or 3), LOST (no person this frame but
one was seen within ``lost_after`` frames), NO_PERSON.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .blazepose import PoseResult
from .detector_decode import Detection
from .roi import RotatedRect, iou, rect_from_box


class PoseModel(Protocol):
    def detect(self, frame_bgr: np.ndarray) -> list[Detection]: ...
    def landmarks(self, frame_bgr: np.ndarray, roi: RotatedRect) -> PoseResult: ...
    @staticmethod
    def roi_from_detection(det: Detection) -> RotatedRect: ...
    @staticmethod
    def roi_from_landmarks(result: PoseResult) -> RotatedRect: ...


class TrackState(enum.Enum):
    TRACKING = "tracking"
    DETECTED = "detected"
    LOST = "lost"
    NO_PERSON = "no_person"


@dataclass
class TrackResult:
    state: TrackState
    pose: PoseResult | None       # None unless a person was found this frame
    source: str                   # "tracked" | "detector" | "background" | "none"
    people: int                   # detections seen this frame (-1: detector not run)
    detector_ran: bool


class RoiTracker:
    def __init__(self, model: PoseModel, lost_after: int = 15, min_roi_px: float = 24.0,
                 max_roi_scale: float = 3.0) -> None:
        self.model = model
        self.lost_after = lost_after
        self.min_roi_px = min_roi_px
        self.max_roi_scale = max_roi_scale
        self.roi: RotatedRect | None = None
        self._last_box: tuple[float, float, float, float] | None = None
        self._misses = lost_after + 1

    def reset(self) -> None:
        self.roi, self._last_box, self._misses = None, None, self.lost_after + 1

    def _sane(self, roi: RotatedRect, shape: tuple[int, ...]) -> bool:
        h, w = shape[:2]
        if not roi.valid or roi.w < self.min_roi_px or roi.w > self.max_roi_scale * max(h, w):
            return False
        return -0.5 * w <= roi.cx <= 1.5 * w and -0.5 * h <= roi.cy <= 1.5 * h

    def _try(self, frame: np.ndarray, roi: RotatedRect) -> PoseResult | None:
        if not self._sane(roi, frame.shape):
            return None
        res = self.model.landmarks(frame, roi)
        return res if res.present else None

    def _pick(self, dets: list[Detection], prior_box) -> Detection:
        ref = self._last_box if self._last_box is not None else prior_box
        if ref is None or len(dets) == 1:
            return dets[0]
        scores = [iou(self.model.roi_from_detection(d).bounds(), ref) + 1e-3 * d.score for d in dets]
        return dets[int(np.argmax(scores))]

    def step(self, frame: np.ndarray, prior_box: tuple[float, float, float, float] | None = None) -> TrackResult:
        """One frame.  ``prior_box`` is the background mask's blob box, when available."""
        if self.roi is not None:
            res = self._try(frame, self.roi)
            if res is not None:
                return self._found(res, TrackState.TRACKING, "tracked", -1, False)
        dets = self.model.detect(frame)
        if dets:
            res = self._try(frame, self.model.roi_from_detection(self._pick(dets, prior_box)))
            if res is not None:
                return self._found(res, TrackState.DETECTED, "detector", len(dets), True)
        if prior_box is not None:
            res = self._try(frame, rect_from_box(*prior_box))
            if res is not None:
                return self._found(res, TrackState.DETECTED, "background", len(dets), True)
        self.roi = None
        self._misses += 1
        state = TrackState.LOST if self._misses <= self.lost_after else TrackState.NO_PERSON
        if state is TrackState.NO_PERSON:
            self._last_box = None
        return TrackResult(state, None, "none", len(dets), True)

    def _found(self, res: PoseResult, state: TrackState, source: str, people: int, ran: bool) -> TrackResult:
        nxt = self.model.roi_from_landmarks(res)
        self.roi = nxt if nxt.valid else None
        self._last_box = res.roi.bounds()
        self._misses = 0
        return TrackResult(state, res, source, people, ran)
