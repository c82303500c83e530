"""A plausible standing pose for the legs, and the blend into it when the camera
loses the person (instead of freezing or flailing)."""
from __future__ import annotations

import numpy as np

from ..core import quat, smpl

KNEE_FLEX = np.deg2rad(4.0)  # a relaxed stance is not locked straight


def stance_legs() -> np.ndarray:
    """(8, 4) local rotations of smpl.LOWER_BODY for a relaxed stance, feet under the hips."""
    out = quat.identity((len(smpl.LOWER_BODY),))
    for i, j in enumerate(smpl.LOWER_BODY):
        name = smpl.JOINT_NAMES[j]
        if name.endswith("_knee"):
            out[i] = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), KNEE_FLEX)
        elif name.endswith("_hip"):
            out[i] = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), -KNEE_FLEX / 2)
    return out


class LossBlend:
    """Tracks, per leg joint, how long the camera estimate has been missing and blends
    that joint toward the stance over ``blend_s`` (and back when it returns).  Joints
    are independent: an ankle out of frame must not drag a well-seen knee to the
    stance."""

    def __init__(self, blend_s: float = 0.5) -> None:
        self.blend_s = blend_s
        n = len(smpl.LOWER_BODY)
        self.weights = np.ones(n)  # per joint: 1 = stance, 0 = camera legs
        self._t: float | None = None
        self._stance = stance_legs()
        self._last_good = self._stance.copy()

    def __call__(self, legs: np.ndarray | None, t: float, ok: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Legs to show at time t (seconds) and the per-joint stance weights; ``legs``
        None = all lost, else ``ok`` (bool per joint, default all) marks the usable ones."""
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        step = dt / self.blend_s if self.blend_s > 0 else 1.0
        good = np.zeros(len(self.weights), bool) if legs is None else (
            np.ones(len(self.weights), bool) if ok is None else np.asarray(ok, bool))
        if legs is not None:
            self._last_good[good] = np.asarray(legs, dtype=np.float64)[good]
        self.weights = np.clip(np.where(good, self.weights - step, self.weights + step), 0.0, 1.0)
        w = self.weights
        if not w.any():                    # the steady states need no interpolation
            return self._last_good.copy(), w.copy()
        if w.min() >= 1.0:
            return self._stance.copy(), w.copy()
        return quat.slerp(self._last_good, self._stance, w), w.copy()

    def snapshot(self) -> tuple:
        return self.weights, self._t, self._last_good.copy()

    def restore(self, s: tuple) -> None:
        self.weights, self._t, self._last_good = s
