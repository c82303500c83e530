"""A plausible standing pose for the legs, and the blend into it when the camera
loses the person (instead of freezing or flailing)."""
from __future__ import annotations

from dataclasses import dataclass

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


@dataclass
class BlendState:
    weights: np.ndarray              # per joint: 1 = stance, 0 = camera legs
    t: float | None                  # time of the last call (s)
    last_good: np.ndarray            # (8, 4) the last usable camera rotation per joint

    def copy(self) -> BlendState:
        # weights are replaced each call; last_good is updated in place
        return BlendState(self.weights, self.t, self.last_good.copy())


class LossBlend:
    """Tracks, per leg joint, how long the camera estimate has been missing and blends
    that joint toward the stance over ``blend_s`` (and back when it returns).  Joints
    are independent: an ankle out of frame must not drag a well-seen knee to the
    stance."""

    def __init__(self, blend_s: float = 0.5) -> None:
        self.blend_s = blend_s
        self._stance = stance_legs()
        self.state = BlendState(np.ones(len(smpl.LOWER_BODY)), None, self._stance.copy())

    @property
    def weights(self) -> np.ndarray:
        """Per joint: 1 = stance, 0 = camera legs."""
        return self.state.weights

    def __call__(self, legs: np.ndarray | None, t: float,
                 ok: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Legs to show at time t (seconds) and the per-joint stance weights; ``legs``
        None = all lost, else ``ok`` (bool per joint, default all) marks the usable ones."""
        s = self.state
        dt = 0.0 if s.t is None else max(0.0, t - s.t)
        s.t = t
        step = dt / self.blend_s if self.blend_s > 0 else 1.0
        good = np.zeros(len(s.weights), bool) if legs is None else (
            np.ones(len(s.weights), bool) if ok is None else np.asarray(ok, bool))
        if legs is not None:
            s.last_good[good] = np.asarray(legs, dtype=np.float64)[good]
        s.weights = np.clip(np.where(good, s.weights - step, s.weights + step), 0.0, 1.0)
        w = s.weights
        if not w.any():                    # the steady states need no interpolation
            return s.last_good.copy(), w.copy()
        if w.min() >= 1.0:
            return self._stance.copy(), w.copy()
        return quat.slerp(s.last_good, self._stance, w), w.copy()
