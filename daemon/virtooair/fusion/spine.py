"""Pelvis orientation and the spine chain between pelvis and spine3.

The upper-body stage knows spine3's global rotation (and the headset the root
position); the pelvis is taken upright with spine3's heading unless a hip tracker
gives it, and the bend between them is shared equally by spine1, spine2 and spine3,
which is how a real spine distributes it."""
from __future__ import annotations

import numpy as np

from ..core import quat

UP = np.array([0.0, 1.0, 0.0])


def heading_of(q: np.ndarray) -> np.ndarray:
    """The rotation about +y (twist) contained in q."""
    _, twist = quat.swing_twist(q, UP)
    return quat.canonical(twist)


def split_spine(pelvis_global: np.ndarray, spine3_global: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local rotations of spine1, spine2, spine3 so the chain pelvis -> spine3 ends at
    ``spine3_global``, each taking a third of the relative rotation."""
    rel = quat.mul(quat.conj(pelvis_global), spine3_global)
    third = quat.slerp(quat.identity(rel.shape[:-1]), rel, np.full(rel.shape[:-1], 1.0 / 3.0))
    s1 = third
    s2 = third
    s3 = quat.mul(quat.conj(quat.mul(s1, s2)), rel)
    return s1, s2, s3
