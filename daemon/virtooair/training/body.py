"""Other people's proportions: SMPL bodies with each limb scaled, and what calibration
would measure on them.

A body is its (24, 3) rest offsets.  ``random_bodies`` scales every limb group by its
own factor drawn uniformly from [1 − spread, 1 + spread] (left and right alike: people
are near-symmetric, and the mirror augmentation assumes it).  ``arm_span`` is what
``calibration.measure`` reads on that body in a T-pose (controller to controller, the
rig's grip offsets included), ``head_height`` the headset's height above the soles.
Used by the scaled-skeleton evaluation (the same motions replayed by differently built
people) and by the training augmentation.
"""
from __future__ import annotations

from typing import Final

import numpy as np

from ..core import fk, quat, rig, smpl

# limb group → the joints whose offset from their parent it scales (left names; right alike)
LIMB_GROUPS: Final[dict[str, tuple[str, ...]]] = {
    "spine": ("spine1", "spine2", "spine3"),
    "neck": ("neck", "head"),
    "collar": ("left_collar", "left_shoulder"),
    "upper_arm": ("left_elbow",),
    "forearm": ("left_wrist",),
    "hand": ("left_hand",),
    "hips": ("left_hip",),
    "thigh": ("left_knee",),
    "shin": ("left_ankle",),
    "foot": ("left_foot",),
}
_GROUP_JOINTS: Final = [
    [smpl.J[n] for n in names] + [smpl.J[n.replace("left_", "right_")] for n in names if n.startswith("left_")]
    for names in LIMB_GROUPS.values()]


def scaled(factors: np.ndarray, offsets: np.ndarray = smpl.DEFAULT_OFFSETS) -> np.ndarray:
    """Offsets (..., 24, 3) with limb group k scaled by ``factors[..., k]`` (``LIMB_GROUPS`` order)."""
    factors = np.asarray(factors, dtype=np.float64)
    scale = np.ones(factors.shape[:-1] + (smpl.NUM_JOINTS,))
    for k, idx in enumerate(_GROUP_JOINTS):
        scale[..., idx] = factors[..., k:k + 1]
    return np.asarray(offsets, dtype=np.float64) * scale[..., None]


def random_bodies(n: int, rng: np.random.Generator, spread: float = 0.15) -> np.ndarray:
    """``n`` bodies (n, 24, 3), every limb group scaled by U(1 − spread, 1 + spread)."""
    return scaled(rng.uniform(1.0 - spread, 1.0 + spread, size=(n, len(LIMB_GROUPS))))


def per_motion(motion_ids: list[str], motion: np.ndarray, spread: float, seed: int = 0) -> np.ndarray:
    """One ``random_bodies`` body per motion, seeded by the motion's id (so a motion's body does
    not depend on which others are present), per frame (N, 24, 3); ``motion`` indexes
    ``motion_ids`` per frame."""
    bodies = np.stack([random_bodies(1, np.random.default_rng([seed, *map(ord, mid)]), spread)[0]
                       for mid in motion_ids])
    return bodies[np.asarray(motion)]


def arm_span(offsets: np.ndarray) -> np.ndarray:
    """Controller-to-controller distance in the T-pose of each body (...,)."""
    p = fk.rest_positions(offsets)
    ident = quat.identity(p.shape[:-2])
    ends = [rig.attach(p[..., smpl.J[f"{s}_wrist"], :], ident, rig.WRIST_TO_CONTROLLER_POS[s],
                       rig.WRIST_TO_CONTROLLER_ROT[s])[0] for s in ("left", "right")]
    return np.linalg.norm(ends[0] - ends[1], axis=-1)


def head_height(offsets: np.ndarray) -> np.ndarray:
    """Headset height above the lowest foot joint in the T-pose of each body (...,)."""
    p = fk.rest_positions(offsets)
    h = p[..., smpl.J["head"], :]
    hmd, _ = rig.attach(h, quat.identity(h.shape[:-1]), rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT)
    return hmd[..., 1] - p[..., [smpl.J["left_foot"], smpl.J["right_foot"]], 1].min(axis=-1)

