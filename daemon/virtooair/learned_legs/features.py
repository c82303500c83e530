"""Inputs and outputs of the learned lower-body model.

Inputs (one row per tracker sample, all float32):

* devices: ``WINDOW`` frames of the headset and both controllers, the newest first,
  ``STEP_S`` apart (a causal window of ~0.6 s).  Every frame is expressed in the
  *current* heading frame: origin below the current headset on the floor, axes turned
  by the current headset yaw (``upper_body.features.heading``), so the model sees how
  the body moved relative to where it stands and looks now — walking cadence, a
  crouch, a turn — and never the absolute yaw.  Per frame: headset position (3), its
  rotation as the first two matrix columns (6, continuous unlike a quaternion), both
  controller positions (6).
* torso: the current spine3 rotation (the upper body's output) in the heading frame,
  6D — the headset alone does not say where the chest faces.
* camera: the newest camera legs estimate — present flag, age (s, capped), per-joint
  confidence (8) and the rotations of ``smpl.LOWER_BODY`` as 6D (48): the two hips as
  *global* thigh rotations in the current heading frame (the legs stage solves them
  relative to the pelvis published at capture time, which is put back here, so an error
  of that pelvis does not reach the thighs), knees, ankles and feet as SMPL local
  rotations.  All zero when there is none (masked), so the same model gives the
  camera-lost legs.
* base: the same camera rotations as quaternions (8 × 4) where the camera saw the joint
  (present, confidence ≥ ``BASE_MIN_CONFIDENCE``), else the identity.  A *residual*
  model's graph multiplies its outputs onto them (``base ⊗ output``), so it learns how
  the legs moved since the camera saw them rather than re-creating the camera's rotation
  from its 6D inputs; a direct model just sees them as inputs.

Outputs: the pelvis orientation and the two thigh rotations in the current heading
frame, the six other leg local rotations (quaternions, ``smpl.LOWER_BODY`` order) and
the root height relative to the headset (m), then a contact probability per foot (left,
right; a sigmoid in the graph): ``N_OUTPUTS`` = 9·4 + 1 + 2.  ``decode`` turns them into the
pelvis in the world, the eight SMPL local rotations and the contacts.  The training labels
are ``evaluation.legs_metrics.planted`` on the motion (the definition foot skating is scored
on: the toe near its lowest height and nearly still).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core import quat, smpl
from ..upper_body.features import heading

WINDOW = 8
STEP_S = 1.0 / 11.25             # 8 samples at 90 Hz: the window spans 7 · 89 ms ≈ 0.62 s
DEVICE_FEATURES = 15
N_LEG = len(smpl.LOWER_BODY)
TORSO_FEATURES = 6
CAMERA_FEATURES = 2 + N_LEG + 6 * N_LEG
CAMERA_OFFSET = WINDOW * DEVICE_FEATURES + TORSO_FEATURES
"""Column of the camera's present flag."""
BASE_OFFSET = CAMERA_OFFSET + CAMERA_FEATURES
BASE_FEATURES = 4 * N_LEG
BASE_MIN_CONFIDENCE = 0.3
N_INPUTS = BASE_OFFSET + BASE_FEATURES
N_QUATS = 1 + N_LEG
N_CONTACTS = 2
HEIGHT_COLUMN = 4 * N_QUATS
CONTACT_COLUMN = HEIGHT_COLUMN + 1
N_OUTPUTS = CONTACT_COLUMN + N_CONTACTS
LAYOUT = (f"devices{WINDOW}x{DEVICE_FEATURES}@{STEP_S:.5f}s+torso{TORSO_FEATURES}+camera{CAMERA_FEATURES}"
          f"+base{BASE_FEATURES}->quat{N_QUATS}+height+contact{N_CONTACTS};hips=heading")

"""Written into the ONNX metadata: a model trained on other features is refused."""
HEAD_MIN_M = 0.2
"""The model never sees the headset lower than this over the floor (``window_floor``): a headset pushed
through the floor (a wrong floor calibration) is far outside anything it was trained on, and its
output flipped between poses there (a pop of the legs); people lying on the floor are at 0.1–0.2 m."""
MAX_AGE_S = 0.5
"""Camera estimates older than this are masked (the model was trained with ages below it)."""


def _six_d(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternion → (..., 6): first two columns of its rotation matrix."""
    m = quat.to_matrix(q)
    return np.concatenate((m[..., :, 0], m[..., :, 1]), axis=-1)


def window_floor(floor_y: float, head_y: Any) -> Any:
    """The floor height the device window is measured from: the floor, lowered to keep the
    headset ``HEAD_MIN_M`` above it (per sample for an array of headset heights; a Python
    float for one, as the live window wants)."""
    if isinstance(head_y, np.ndarray):
        return np.minimum(floor_y, head_y - HEAD_MIN_M)
    return min(floor_y, head_y - HEAD_MIN_M)


def device_window(hmd_pos: np.ndarray, hmd_rot: np.ndarray, ctrl_pos: np.ndarray, floor_y: float,
                  frames: np.ndarray, now: np.ndarray) -> np.ndarray:
    """Device features (N, WINDOW·15) for the samples ``now`` (N,), whose window frames
    are the rows ``frames`` (N, WINDOW) of the per-sample arrays hmd_pos (T, 3), hmd_rot
    (T, 4), ctrl_pos (T, 2, 3)."""
    h = heading(hmd_rot[now])                                     # (N, 4)
    hc = quat.conj(h)[:, None, :]
    origin = hmd_pos[now].copy()
    origin[:, 1] = window_floor(floor_y, hmd_pos[now][:, 1])
    o = origin[:, None, :]
    p = quat.rotate(hc, hmd_pos[frames] - o)                      # (N, W, 3)
    r = _six_d(quat.mul(np.broadcast_to(hc, frames.shape + (4,)), hmd_rot[frames]))
    c = quat.rotate(hc[:, None], ctrl_pos[frames] - o[:, None])   # (N, W, 2, 3)
    x = np.concatenate((p, r, c.reshape(c.shape[:2] + (6,))), axis=-1)
    return x.reshape(x.shape[0], -1).astype(np.float32)


def torso_features(spine3_rot: np.ndarray, hmd_rot: np.ndarray) -> np.ndarray:
    """(N, 6) spine3 world rotations (N, 4) in the heading frame of the headsets (N, 4)."""
    return _six_d(quat.mul(quat.conj(heading(hmd_rot)), spine3_rot)).reshape(-1, 6).astype(np.float32)


def camera_features(local: np.ndarray | None, conf: np.ndarray | None, age_s: np.ndarray | float | None,
                    pelvis: np.ndarray | None = None, hmd_rot: np.ndarray | None = None) -> np.ndarray:
    """Camera and base features (N, CAMERA_FEATURES + BASE_FEATURES) from leg local rotations (N, 8, 4) solved
    relative to the world pelvis rotations ``pelvis`` (N, 4), confidences (N, 8) and
    ages (N,), in the heading frame of the current headset rotations (N, 4); rows with a
    NaN age (or ``local`` None) are masked to zero."""
    if local is None or pelvis is None or hmd_rot is None:
        x = np.zeros((1, CAMERA_FEATURES + BASE_FEATURES), np.float32)
        x[0, CAMERA_FEATURES + 3::4] = 1.0
        return x
    local = np.asarray(local, np.float64).reshape(-1, N_LEG, 4).copy()
    hc = quat.conj(heading(np.asarray(hmd_rot, np.float64).reshape(-1, 4)))
    local[:, :2] = quat.mul(quat.mul(hc, np.asarray(pelvis, np.float64).reshape(-1, 4))[:, None], local[:, :2])
    conf = np.asarray(conf, np.float64).reshape(-1, N_LEG)
    age = np.broadcast_to(np.asarray(age_s, np.float64), (local.shape[0],))
    present = np.isfinite(age) & (age <= MAX_AGE_S)
    local = quat.normalize(local)
    x = np.concatenate((present[:, None].astype(np.float64), np.where(present, age, 0.0)[:, None],
                        np.clip(conf, 0.0, 1.0), _six_d(local).reshape(-1, 6 * N_LEG)), axis=-1)
    x[~present] = 0.0
    seen = present[:, None] & (conf >= BASE_MIN_CONFIDENCE)
    base = np.where(seen[..., None], quat.canonical(local), np.array([0.0, 0.0, 0.0, 1.0]))
    return np.concatenate((x, base.reshape(-1, BASE_FEATURES)), axis=-1).astype(np.float32)


def bases(x: np.ndarray) -> np.ndarray:
    """(N, 9, 4) base rotations of input rows (N, N_INPUTS): the identity for the pelvis,
    then the camera's leg rotations (or the identity)."""
    b = np.asarray(x[:, BASE_OFFSET:BASE_OFFSET + BASE_FEATURES], np.float64).reshape(-1, N_LEG, 4)
    return np.concatenate((np.broadcast_to([0.0, 0.0, 0.0, 1.0], (len(b), 1, 4)), b), axis=1)


def quat_left_matrix() -> np.ndarray:
    """C (4, 16) with (a @ C).reshape(4, 4) @ b = a ⊗ b for quaternions (x, y, z, w)."""
    c = np.zeros((4, 4, 4))
    e = np.eye(4)
    for k in range(4):
        for j in range(4):
            c[k, :, j] = quat.mul(e[k], e[j])
    return c.reshape(4, 16)


def targets(grot_pelvis: np.ndarray, local_legs: np.ndarray, root_y: np.ndarray, hmd_pos: np.ndarray,
            hmd_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(quaternion targets (N, 9, 4), height targets (N,)) for the model's outputs."""
    h = heading(hmd_rot)
    pelvis = quat.canonical(quat.mul(quat.conj(h), grot_pelvis))
    legs = local_legs.copy()
    legs[:, :2] = quat.mul(pelvis[:, None], local_legs[:, :2])
    q = np.concatenate((pelvis[:, None], quat.canonical(legs)), axis=1)
    return q, root_y - hmd_pos[:, 1]


@dataclass
class Decoded:
    pelvis: np.ndarray     # (4,) pelvis orientation in the world
    legs: np.ndarray       # (8, 4) SMPL local rotations of smpl.LOWER_BODY
    root_height: float     # root height relative to the headset (m)
    contact: tuple[float, float] = (0.0, 0.0)   # (left, right) contact probabilities


def decode(y: np.ndarray, hmd_rot: np.ndarray) -> Decoded:
    """One output row (N_OUTPUTS,) → world pelvis, leg rotations, root height, contacts."""
    q = quat.normalize(np.asarray(y[:4 * N_QUATS], np.float64).reshape(N_QUATS, 4))
    legs = q[1:].copy()
    legs[:2] = quat.mul(quat.conj(q[0]), legs[:2])
    return Decoded(quat.canonical(quat.mul(heading(hmd_rot), q[0])), quat.canonical(legs), float(y[HEIGHT_COLUMN]),
                   (float(y[CONTACT_COLUMN]), float(y[CONTACT_COLUMN + 1])))


def window_frames(n: int, fps: float, window: int = WINDOW, step_s: float = STEP_S) -> np.ndarray:
    """(n, window) row indices of each sample's window in a motion of n samples at fps."""
    step = step_s * fps
    k = np.rint(np.arange(window) * step).astype(np.int64)
    return np.clip(np.arange(n)[:, None] - k[None, :], 0, None)
