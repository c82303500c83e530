"""Camera orientation in the tracking universe, learned online.

The webcam does not move during a session, so ``camera -> world`` is a constant
rotation: each frame where the landmark torso frame (camera axes, ``torso_frame``) and
the same frame built from the fused body's joints (world) are both known gives one
noisy sample ``R = torso_world · torso_camera⁻¹``.  Using the same construct on both
sides keeps spine bending and twist out of the estimate; the frame leans on the long
baselines (hips -> shoulders 0.5 m, shoulder width 0.35 m) rather than the 14 cm
between the hips.  Their weighted quaternion mean (Markley's eigenvector method) with
exponential forgetting (so a bumped camera re-converges) averages the per-frame
landmark noise away; the solver then takes the pelvis from the headset side.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..core import quat
from . import landmarks as lm


def torso_frame(points: np.ndarray) -> np.ndarray:
    """(..., 33, 3) landmark-ordered points -> (..., 4) orientation of the torso frame:
    y = mid-hip -> mid-shoulder, x = left-right of hips and shoulders together, ⊥ y."""
    p = np.asarray(points, float)
    mid_hip = 0.5 * (p[..., lm.LEFT_HIP, :] + p[..., lm.RIGHT_HIP, :])
    mid_sh = 0.5 * (p[..., lm.LEFT_SHOULDER, :] + p[..., lm.RIGHT_SHOULDER, :])
    y = mid_sh - mid_hip
    y = y / np.maximum(np.linalg.norm(y, axis=-1, keepdims=True), 1e-9)
    x = (p[..., lm.LEFT_HIP, :] - p[..., lm.RIGHT_HIP, :]) + (p[..., lm.LEFT_SHOULDER, :] - p[..., lm.RIGHT_SHOULDER, :])
    x = x - np.sum(x * y, axis=-1, keepdims=True) * y
    x = x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-9)
    return quat.from_matrix(np.stack((x, y, np.cross(x, y)), axis=-1))


def torso_frame_from_smpl(joint_positions: np.ndarray) -> np.ndarray:
    """The same frame from SMPL global joint positions (..., 24, 3) — the fusion side."""
    from ..core import smpl
    j = np.asarray(joint_positions, float)
    pts = np.zeros(j.shape[:-2] + (lm.NUM_LANDMARKS, 3))
    for li, name in ((lm.LEFT_HIP, "left_hip"), (lm.RIGHT_HIP, "right_hip"),
                     (lm.LEFT_SHOULDER, "left_shoulder"), (lm.RIGHT_SHOULDER, "right_shoulder")):
        pts[..., li, :] = j[..., smpl.J[name], :]
    return torso_frame(pts)


class CameraExtrinsics:
    """Usage per frame (fusion side)::

        ext.update(torso_frame(landmarks.world), torso_frame_from_smpl(fused_joint_positions),
                   solution.torso_confidence ** 2)
        if ext.converged:
            legs = solver.solve(world, vis, pelvis_camera=ext.pelvis_in_camera(pelvis_world_rot))
    """

    def __init__(self, half_life_frames: float = 900.0, min_weight: float = 30.0) -> None:
        self.decay = 0.5 ** (1.0 / max(1.0, half_life_frames))
        self.min_weight = min_weight
        self._m = np.zeros((4, 4))
        self._w = 0.0

    def update(self, pelvis_camera: ArrayLike, pelvis_world: ArrayLike, confidence: float = 1.0) -> None:
        qc, qw = np.asarray(pelvis_camera, float), np.asarray(pelvis_world, float)
        if not (np.all(np.isfinite(qc)) and np.all(np.isfinite(qw)) and np.isfinite(confidence)):
            return
        q = quat.normalize(quat.mul(qw, quat.conj(quat.normalize(qc))))
        w = float(np.clip(confidence, 0.0, 1.0))
        self._m = self.decay * self._m + w * np.outer(q, q)
        self._w = self.decay * self._w + w

    @property
    def converged(self) -> bool:
        return self._w >= self.min_weight

    @property
    def camera_to_world(self) -> np.ndarray | None:
        """Unit quaternion (x, y, z, w) taking camera axes to world, or None before any sample."""
        if self._w <= 0.0:
            return None
        vals, vecs = np.linalg.eigh(self._m)
        return quat.canonical(quat.normalize(vecs[:, -1]))

    def pelvis_in_camera(self, pelvis_world: ArrayLike) -> np.ndarray | None:
        r = self.camera_to_world
        return None if r is None else quat.mul(quat.conj(r), np.asarray(pelvis_world, float))


def batch_causal(pelvis_camera: np.ndarray, pelvis_world: np.ndarray, confidence: np.ndarray) -> np.ndarray:
    """Causal estimates (T, 4) of camera->world after each frame (no forgetting), for
    offline evaluation of a sequence: frame t uses frames 0..t."""
    q = quat.normalize(quat.mul(pelvis_world, quat.conj(quat.normalize(pelvis_camera))))
    w = np.where(np.isfinite(confidence), np.clip(confidence, 0.0, 1.0), 0.0)
    m = np.cumsum(w[:, None, None] * q[:, :, None] * q[:, None, :], axis=0)
    _, vecs = np.linalg.eigh(m + 1e-12 * np.eye(4))
    return quat.canonical(quat.normalize(vecs[..., -1]))
