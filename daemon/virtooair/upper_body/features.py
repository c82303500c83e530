"""The network's inputs and outputs — one definition for training, evaluation and live.

Inputs (paper §3.2): the headset's global quaternion and the two head→controller
vectors divided by the user's arm span, 10 numbers ``[q_hmd(4), v_left(3), v_right(3)]``.

Networks that take the hands (``inputs = "hands"`` in the ONNX metadata; issue 28) get 12 more:
each controller's rotation as the first two columns of its rotation matrix (6D, continuous;
left then right), in the same input frame — 22 numbers.  The hands' orientation says where
the chest faces: on the validation people one network member's spine3 error fell 14.4° → 12.3°
with them (``models/ik_upper.md``).

Outputs: 8 quaternions ``TARGET_JOINTS``: spine3's global rotation, then the local
rotations of neck, collars, shoulders and elbows (SMPL joint frames).

Two input frames, recorded in each ONNX model's metadata (key ``input_frame``):

- ``"world"`` (paper-exact): everything in the tracking frame; the network has to learn
  that turning about the vertical turns the body (training uses random yaw).
- ``"heading"``: the headset's yaw is removed from the inputs first and spine3's
  predicted rotation is turned back by it afterwards (``spine3_to_world``); the network
  never has to learn yaw equivariance.  The rotation input is the head's (headset offset
  ``core.rig.HEAD_TO_HMD_ROT`` removed) relative to the heading: close to the identity,
  far from the q/−q hemisphere boundary.

Temporal-window models (``window`` > 1 in the ONNX metadata) take the per-frame inputs
of the current frame and of ``window − 1`` earlier frames, ``window_dt_s`` apart, side by
side: ``[x(t), x(t − dt), x(t − 2dt), …]`` (``stack_window`` in training, ``InputHistory``
live), each frame built by ``build_inputs`` in its own input frame.

"Arm span" here is the controller-to-controller distance with the user in a T-pose,
which is what calibration measures (issue 4, paper §3.2.2); ``default_arm_span()`` is
its value for the default SMPL body the model was trained on.
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Final, Literal

import numpy as np
from numpy.typing import ArrayLike

from ..core import fk, quat, rig, smpl
from ..core import scalar as sc

InputFrame = Literal["world", "heading"]
INPUT_FRAMES: Final[tuple[str, ...]] = ("world", "heading")
N_INPUTS: Final[int] = 10
"""The paper's inputs (``build_inputs`` without the hands)."""
N_HAND_INPUTS: Final[int] = 12
"""The controllers' rotations, 6D each, after the paper's inputs (``inputs = "hands"``)."""
INPUT_SETS: Final[tuple[str, ...]] = ("paper", "hands")
TARGET_JOINTS: Final[tuple[str, ...]] = (
    "spine3", "neck", "left_collar", "right_collar", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow")
TARGET_INDICES: Final[tuple[int, ...]] = tuple(smpl.J[n] for n in TARGET_JOINTS)
N_OUTPUTS: Final[int] = 4 * len(TARGET_JOINTS)
_UP: Final = np.array([0.0, 1.0, 0.0])
_HMD_OFF_INV: Final = quat.conj(rig.HEAD_TO_HMD_ROT)


@lru_cache(maxsize=1)
def _default_span() -> float:
    p = fk.rest_positions()
    ident = quat.identity()
    left, _ = rig.attach(p[smpl.J["left_wrist"]], ident, rig.WRIST_TO_CONTROLLER_POS["left"],
                         rig.WRIST_TO_CONTROLLER_ROT["left"])
    right, _ = rig.attach(p[smpl.J["right_wrist"]], ident, rig.WRIST_TO_CONTROLLER_POS["right"],
                          rig.WRIST_TO_CONTROLLER_ROT["right"])
    return float(np.linalg.norm(left - right))


def default_arm_span() -> float:
    """Controller-to-controller distance in the T-pose of the default SMPL body (m)."""
    return _default_span()


def heading(hmd_rot: ArrayLike) -> np.ndarray:
    """Yaw-only quaternion (about +y) of where the headset looks (OpenVR looks along −z).

    Continuous through looking straight up or down (see below); never NaN.
    """
    q = quat.normalize(hmd_rot)
    fwd = quat.rotate(q, np.array([0.0, 0.0, -1.0]))
    up = quat.rotate(q, _UP)
    # Pitched toward ±90° the forward vector loses its horizontal part; the head's up
    # vector then points forward (looking down) or backward (looking up).  fwd − fwd_y·up
    # keeps a horizontal component along the true heading for every pitch.
    d = fwd - fwd[..., 1:2] * up
    yaw = np.arctan2(d[..., 0], d[..., 2])
    return quat.from_axis_angle(_UP, yaw)


def heading_scalar(hmd_rot: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    """``heading`` for one rotation on Python floats (the per-sample paths: a numpy call
    per sample costs more than the arithmetic)."""
    q = sc.normalize(hmd_rot)
    fwd = sc.rotate(q, (0.0, 0.0, -1.0))
    up = sc.rotate(q, (0.0, 1.0, 0.0))
    d = sc.sub(fwd, sc.scale(up, fwd[1]))
    yaw = math.atan2(d[0], d[2])
    return (0.0, math.sin(0.5 * yaw), 0.0, math.cos(0.5 * yaw))


MAX_REACH: Final[float] = 0.62
"""Longest head → controller vector the network is shown, in arm spans.  The CMU training
frames reach at most 0.603 spans (a straight arm); a controller farther away (out of reach:
thrown, lost, 2 m to the side) is shown at this distance in its own direction, so the
network never extrapolates — an input it has never seen once turned the whole chest and
put the other arm out of reach too.  CCD still aims the arm at the true controller and
flags it out of reach."""


def clamp_reach(v: np.ndarray) -> np.ndarray:
    """(..., 3) head → controller vectors (arm spans) no longer than ``MAX_REACH``; the
    norm written out as the compiled path computes it, so both round alike."""
    n = np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1] + v[..., 2] * v[..., 2])
    far = n > MAX_REACH
    if not np.any(far):
        return v
    return np.where(far[..., None], v * (MAX_REACH / np.where(far, n, 1.0))[..., None], v)


def build_inputs(hmd_pos: ArrayLike, hmd_rot: ArrayLike, left_pos: ArrayLike, right_pos: ArrayLike,
                 arm_span: float | ArrayLike, frame: InputFrame = "world",
                 ctrl_rot: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Network inputs (..., 10) float32 and the heading used (..., 4); with ``ctrl_rot``
    (..., 2, 4: left, right) the hands' 12 after them, (..., 22).

    hmd_pos/left_pos/right_pos (..., 3) in metres (tracking frame, y up), hmd_rot (..., 4)
    (x, y, z, w).  ``frame="world"`` returns the identity as heading.
    """
    if frame not in INPUT_FRAMES:
        raise ValueError(f"unknown input frame {frame!r}; expected one of {INPUT_FRAMES}")
    hmd_pos = np.asarray(hmd_pos, dtype=np.float64)
    q = quat.normalize(hmd_rot)
    span = np.asarray(arm_span, dtype=np.float64)
    if np.any(~np.isfinite(span)) or np.any(span <= 0):
        raise ValueError(f"arm span must be positive and finite, got {arm_span!s}")
    vl = (np.asarray(left_pos, dtype=np.float64) - hmd_pos) / span[..., None] if span.ndim else \
        (np.asarray(left_pos, dtype=np.float64) - hmd_pos) / float(span)
    vr = (np.asarray(right_pos, dtype=np.float64) - hmd_pos) / span[..., None] if span.ndim else \
        (np.asarray(right_pos, dtype=np.float64) - hmd_pos) / float(span)
    vl, vr = clamp_reach(vl), clamp_reach(vr)
    if frame == "heading":
        h = heading(q)
        hi = quat.conj(h)
        # The head's rotation relative to the heading (headset offset taken off): near the
        # identity, so w ≥ 0 canonicalisation never flips it.  The headset's own rotation
        # here sits at w ≈ 0 (a 180° turn about y) and flipped sign on ~half the frames.
        q = quat.mul(quat.mul(hi, q), _HMD_OFF_INV)
        vl, vr = quat.rotate(hi, vl), quat.rotate(hi, vr)
    else:
        h = quat.identity(q.shape[:-1])
    parts = [quat.canonical(q), vl, vr]
    if ctrl_rot is not None:
        c = quat.normalize(ctrl_rot)
        if frame == "heading":
            c = quat.mul(quat.conj(h)[..., None, :], c)
        m = quat.to_matrix(c)                                      # (..., 2, 3, 3)
        parts.append(np.concatenate([m[..., 0, :, 0], m[..., 0, :, 1], m[..., 1, :, 0], m[..., 1, :, 1]], axis=-1))
    x = np.concatenate(parts, axis=-1).astype(np.float32)
    return x, h


def spine3_to_world(spine3_rot: ArrayLike, heading_q: ArrayLike) -> np.ndarray:
    """Turn the network's spine3 rotation back into the tracking frame."""
    return quat.normalize(quat.mul(heading_q, spine3_rot))


def split_outputs(y: ArrayLike) -> np.ndarray:
    """(…, 32) network output → (…, 8, 4) unit quaternions in ``TARGET_JOINTS`` order."""
    y = np.asarray(y, dtype=np.float64)
    return quat.normalize(y.reshape(y.shape[:-1] + (len(TARGET_JOINTS), 4)))


def targets_from_pose(local_rot: ArrayLike, global_rot: ArrayLike, heading_q: ArrayLike | None = None) -> np.ndarray:
    """Training targets (..., 8, 4), hemisphere-canonical (w ≥ 0), from an SMPL pose.

    ``heading_q`` given → spine3's global rotation is expressed in the heading frame.
    """
    local_rot = np.asarray(local_rot, dtype=np.float64)
    s3: np.ndarray = np.asarray(global_rot, dtype=np.float64)[..., smpl.J["spine3"], :]
    if heading_q is not None:
        s3 = quat.mul(quat.conj(heading_q), s3)
    rest = local_rot[..., list(TARGET_INDICES[1:]), :]
    return quat.canonical(quat.normalize(np.concatenate((s3[..., None, :], rest), axis=-2)))


def stack_window(x: ArrayLike, motion: ArrayLike, window: int, step: int) -> np.ndarray:
    """Per-frame inputs (N, 10) in time order → window inputs (N, 10·window).

    Row i gets ``[x[i], x[i − step], …]``; before a motion's first frame (``motion``
    labels each row) the first frame is repeated, as ``InputHistory`` does at start.
    """
    x = np.asarray(x)
    if window < 1 or step < 1:
        raise ValueError(f"window and step must be >= 1, got {window}, {step}")
    motion = np.asarray(motion)
    n = x.shape[0]
    idx = np.arange(n)
    change = np.r_[True, motion[1:] != motion[:-1]]
    first = np.maximum.accumulate(np.where(change, idx, 0))        # first row of each row's motion
    cols = [x[np.maximum(idx - k * step, first)] for k in range(window)]
    return np.concatenate(cols, axis=-1)


class InputHistory:
    """Live feeding of a window model: ``push`` each sample's per-frame inputs with its
    time and get the window inputs, past frames taken from the stored sample nearest to
    ``t − k·dt`` (the first sample is repeated until the history is long enough)."""

    def __init__(self, window: int, dt_s: float, keep_s: float | None = None) -> None:
        if window < 1 or (window > 1 and not dt_s > 0):
            raise ValueError(f"bad window {window} / dt {dt_s}")
        self.window, self.dt_ns = window, int(round(dt_s * 1e9))
        self.keep_ns = int(round((keep_s if keep_s is not None else (window - 1) * dt_s + 0.1) * 1e9))
        self._t: list[int] = []
        self._x: list[np.ndarray] = []

    def reset(self) -> None:
        self._t.clear()
        self._x.clear()

    def push(self, t_ns: int, x: ArrayLike) -> np.ndarray:
        x = np.asarray(x, dtype=np.float32).reshape(-1)
        if self._t and t_ns < self._t[-1]:
            self.reset()                                   # time went backwards: start over
        self._t.append(int(t_ns))
        self._x.append(x)
        while len(self._t) > 2 and self._t[1] < t_ns - self.keep_ns:
            del self._t[0], self._x[0]
        if self.window == 1:
            return x
        out = [x]
        j = len(self._t) - 1
        for k in range(1, self.window):
            want = t_ns - k * self.dt_ns
            while j > 0 and abs(self._t[j - 1] - want) <= abs(self._t[j] - want):
                j -= 1
            out.append(self._x[j])
        return np.concatenate(out)
