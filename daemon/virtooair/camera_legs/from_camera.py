"""One camera frame -> leg rotations: frame quality, background mask, person ROI,
BlazePose landmarks, lower-body solver.  The legs stage runs this per frame; the
evaluation on real photographs runs the same code.

States (``LegsEstimate.state``) say why legs are missing — a black, overexposed or
frozen frame, nobody in view, a person being re-acquired — so the published frame and
the metrics can show it; nothing here raises for bad images.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..shm.layouts import LegsState
from . import solver
from .extrinsics import CameraExtrinsics
from .vision import background as bg
from .vision.blazepose import BlazePose
from .vision.frame_quality import FrameQuality, FrameState
from .vision.roi_tracker import RoiTracker, TrackState


@dataclass
class LegsEstimate:
    state: LegsState
    local: np.ndarray | None          # (8, 4) SMPL local rotations of smpl.LOWER_BODY, or None
    confidence: np.ndarray            # (8,)
    people: int = -1                  # detections this frame (-1: detector not run)
    box: tuple[float, float, float, float] | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)
    hip_world: np.ndarray | None = None   # hip centre in the universe (camera_legs.extrinsics), once calibrated
    hip_confidence: float = 0.0
    trust: float = 1.0                    # how well this view's upper body fits the published one (extrinsics)

    @property
    def ok(self) -> bool:
        return self.state is LegsState.OK


def _float_box(box: bg.Box, scale: float = 1.0) -> tuple[float, float, float, float]:
    """A blob box in the camera image's pixels (``scale``: the mask image's downsampling)."""
    x0, y0, x1, y1 = box
    return float(x0) * scale, float(y0) * scale, float(x1) * scale, float(y1) * scale


def solve_landmarks(ext: CameraExtrinsics, world: np.ndarray, vis: np.ndarray,
                    body: tuple[np.ndarray, np.ndarray] | None,
                    per_leg_hips: bool = False) -> tuple[solver.LegSolution, tuple[np.ndarray, float] | None]:
    """BlazePose world landmarks (33, 3) and visibility (33,) -> (leg solution, (hip centre
    in the universe, confidence) or None).  ``body`` as ``CameraLegs.__call__``'s: the
    published body at capture time teaches ``ext`` the camera's orientation, after which
    the legs are solved relative to the published pelvis.  The legs stage (through
    ``CameraLegs``) and `eval body` (on synthetic landmarks) both run this."""
    pelvis_camera = None
    hip = None
    if body is not None:
        gpos, pelvis_world = body
        ext.update(world, gpos, vis)
        if ext.converged:
            pelvis_camera = ext.pelvis_in_camera(pelvis_world)
            hip = ext.mid_hip_world(world, gpos, vis)
    return solver.solve(world, vis, pelvis_camera=pelvis_camera, per_leg_hips=per_leg_hips), hip


class CameraLegs:
    def __init__(self, model_dir: Path | None = None, threads: int = 1, background: str = "adaptive",
                 background_file: Path | None = None, min_visibility: float = 0.5, model: str = "full",
                 per_leg_hips: bool = False, provider: str = "cpu") -> None:
        """``per_leg_hips``: one of several cameras — a leg needs only its own hip seen
        (``camera_legs.solver``), another camera may see the other leg.  ``provider``: legs.provider."""
        self.model = BlazePose(model_dir, intra_op_threads=threads, model=model, provider=provider)
        self.tracker = RoiTracker(self.model)
        self.quality = FrameQuality()
        self.min_visibility = min_visibility
        self.empty: bg.EmptySceneModel | None = None
        self.adaptive: bg.AdaptiveBackground | None = None
        if background_file is not None and Path(background_file).is_file():
            self.empty = bg.EmptySceneModel.load(Path(background_file))
        if background in ("adaptive", "auto"):
            self.adaptive = bg.AdaptiveBackground("mog2")
        self._tracked = False
        self._n = 0
        self.extrinsics = CameraExtrinsics()
        self.per_leg_hips = per_leg_hips
        self.background_while_tracked = True
        """False: the adaptive background model pauses while the person is tracked (the
        ROI tracker keeps the crop); the legs stage's frame budget turns it off."""

    BG_SCALE = 4            # the adaptive model runs on a 1/4-size image: a box is all we need
    BG_EVERY_TRACKED = 5    # while the person is tracked, update it every 5th frame only

    def learn_empty_scene(self, frames: list[np.ndarray]) -> None:
        """Use these frames (nobody in view) as the paper's recorded background."""
        self.empty = bg.EmptySceneModel.record(frames)

    def _prior_box(self, frame: np.ndarray) -> tuple[float, float, float, float] | None:
        """Box of the largest foreground blob (the person, usually), or None.  Only needed
        when the landmark ROI is lost, but the adaptive model must keep learning."""
        self._n += 1
        if self.empty is not None and self.empty.median.shape == frame.shape:
            if self._tracked:
                return None
            m = self.empty.mask(frame)
            return None if m.box is None else _float_box(m.box)
        if self.adaptive is None or (self._tracked and (not self.background_while_tracked
                                                         or self._n % self.BG_EVERY_TRACKED)):
            return None
        h, w = frame.shape[:2]
        small = cv2.resize(frame, (w // self.BG_SCALE, h // self.BG_SCALE), interpolation=cv2.INTER_AREA)
        m = self.adaptive.mask(small, person_tracked=self._tracked)
        if m.box is None or self._tracked:
            return None
        return _float_box(m.box, self.BG_SCALE)

    def __call__(self, frame: np.ndarray, body: tuple[np.ndarray, np.ndarray] | None = None) -> LegsEstimate:
        """Legs of one frame.  ``body`` = (global joint positions (24, 3), pelvis global
        rotation (4,)) of the fused avatar at the frame's capture time, when known: its
        upper body teaches the camera's orientation (camera_legs.extrinsics), after which the
        legs are solved relative to the published pelvis (not the 14 cm between the
        landmark hips) and the hip centre is located in the universe."""
        t0 = time.perf_counter()
        q = self.quality.check(frame)
        none = np.zeros(len(solver.LEG_JOINTS))
        if not q.usable:
            self.tracker.reset()
            self._tracked = False
            return LegsEstimate(LegsState[q.state.name] if q.state is not FrameState.OK else LegsState.INVALID,
                                None, none)
        box = self._prior_box(frame)
        t1 = time.perf_counter()
        tr = self.tracker.step(frame, box)
        t2 = time.perf_counter()
        timings = {"background": (t1 - t0) * 1e3, "pose": (t2 - t1) * 1e3}
        timings.update(tr.pose.timings_ms if tr.pose is not None else {})
        if tr.pose is None:
            self._tracked = False
            state = LegsState.LOST if tr.state is TrackState.LOST else LegsState.NO_PERSON
            return LegsEstimate(state, None, none, tr.people, box, timings)
        self._tracked = True
        sol, hip = solve_landmarks(self.extrinsics, tr.pose.world, tr.pose.visibility, body, self.per_leg_hips)
        timings["solver"] = (time.perf_counter() - t2) * 1e3
        return LegsEstimate(LegsState.OK, sol.local, sol.confidence, tr.people, tr.pose.roi.bounds(), timings,
                            hip_world=None if hip is None else hip[0], hip_confidence=0.0 if hip is None else hip[1],
                            trust=self.extrinsics.trust)
