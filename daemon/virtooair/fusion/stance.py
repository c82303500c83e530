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
    """Tracks how long the camera legs have been missing and blends toward the stance
    over ``blend_s`` (and back when they return)."""

    def __init__(self, blend_s: float = 0.5) -> None:
        self.blend_s = blend_s
        self.weight = 1.0  # 1 = stance, 0 = camera legs
        self._t: float | None = None
        self._last_good: np.ndarray | None = None
        self._stance = stance_legs()

    def __call__(self, legs: np.ndarray | None, t: float) -> tuple[np.ndarray, float]:
        """Legs to show at time t (seconds) and the stance weight; ``legs`` None = lost."""
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        step = dt / self.blend_s if self.blend_s > 0 else 1.0
        if legs is not None:
            self._last_good = np.asarray(legs, dtype=np.float64)
            self.weight = max(0.0, self.weight - step)
            base = self._last_good
        else:
            self.weight = min(1.0, self.weight + step)
            base = self._last_good if self._last_good is not None else self._stance
        w = self.weight
        return quat.slerp(base, self._stance, np.full(base.shape[:-1], w)), w
