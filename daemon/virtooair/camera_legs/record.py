"""The legs ring's record (``shm.layouts.LEGS``): the one writer (the legs stage) and the
one reader (the lower-body fusion) of what a camera frame said about the legs.

The reader never trusts the record: non-finite rotations drop the legs (the frame
counts as INVALID, so the fusion blends to the stance and flags it), a non-finite hip
centre is dropped on its own, confidences and the view's trust are clipped to [0, 1]
(NaN = 0).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..core import quat
from ..protocol.v1 import Flag
from ..shm.layouts import LEGS, LOWER_BODY_JOINTS, LegsState

if TYPE_CHECKING:
    from .from_camera import LegsEstimate

_CAMERA_OK, _PERSON = int(Flag.CAMERA_OK), int(Flag.PERSON_VISIBLE)
_STATES = frozenset(int(s) for s in LegsState)


@dataclass(frozen=True)
class LegsObservation:
    """One legs record as the fusion uses it."""
    t_capture: int                   # camera capture time (CLOCK_MONOTONIC ns)
    frame_seq: int                   # the frame's seq in the camera ring
    state: LegsState
    flags: int                       # protocol Flag bits (CAMERA_OK, PERSON_VISIBLE)
    local: np.ndarray | None         # (8, 4) local rotations of smpl.LOWER_BODY; None unless OK
    confidence: np.ndarray           # (8,) per joint, in [0, 1]
    hip_world: np.ndarray | None     # (3,) hip centre in the universe, when located
    hip_confidence: float
    trust: float = 1.0               # 0..1, how well the view's upper body fits the published one


def write_legs(view: np.ndarray, estimate: LegsEstimate, t_capture: int, frame_seq: int) -> int:
    """Fill ``view`` (a claimed 0-d LEGS record) from one estimate; returns its t_out."""
    if view.dtype != LEGS:
        raise TypeError(f"write_legs needs a LEGS record, got {view.dtype}")
    state = LegsState(estimate.state)
    view[...] = np.zeros((), LEGS)
    view["t_capture"] = t_capture
    view["frame_seq"] = frame_seq
    view["state"] = int(state)
    view["local"] = quat.identity((LOWER_BODY_JOINTS,))
    flags = 0 if state.bad_frame else _CAMERA_OK
    view["trust"] = estimate.trust
    if state is LegsState.OK and estimate.local is not None:
        flags |= _PERSON
        view["local"] = estimate.local
        view["confidence"] = estimate.confidence
        hip = estimate.hip_world
        if hip is not None and bool(np.all(np.isfinite(hip))):
            view["hip_world"] = hip
            view["hip_confidence"] = estimate.hip_confidence
            view["hip_valid"] = 1
    view["flags"] = flags
    t_out = time.monotonic_ns()
    view["t_out"] = t_out
    return t_out


def _confidence(c: np.ndarray) -> np.ndarray:
    return np.clip(np.nan_to_num(np.asarray(c, dtype=np.float32), nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)


def read_legs(record: np.ndarray | np.void) -> LegsObservation:
    """The observation in one LEGS record (a bad record reads as INVALID, without legs)."""
    raw_state = int(record["state"])
    state = LegsState(raw_state) if raw_state in _STATES else LegsState.INVALID
    flags = int(record["flags"])
    local = None
    conf = _confidence(record["confidence"])
    if state is LegsState.OK:
        local = np.array(record["local"])
        if not bool(np.all(np.isfinite(local))):
            local, state = None, LegsState.INVALID
    if local is None:
        flags &= ~_PERSON
        conf = np.zeros(LOWER_BODY_JOINTS, np.float32)
    hip = None
    hip_conf = 0.0
    if local is not None and record["hip_valid"]:
        h = np.array(record["hip_world"])
        if bool(np.all(np.isfinite(h))):
            hip = h
            hip_conf = float(_confidence(record["hip_confidence"]))
    return LegsObservation(t_capture=int(record["t_capture"]), frame_seq=int(record["frame_seq"]), state=state,
                           flags=flags, local=local, confidence=conf, hip_world=hip, hip_confidence=hip_conf,
                           trust=float(_confidence(record["trust"])))
