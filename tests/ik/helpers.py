"""Synthetic SMPL frames for IK tests (no CMU needed): random but human-ish poses."""
from __future__ import annotations

import numpy as np

from virtooair.core import quat, smpl
from virtooair.ik import chain as ch
from virtooair.training.dataset import IKData


def random_poses(n: int, seed: int = 0, motions: int = 4, subject: int = 40) -> IKData:
    rng = np.random.default_rng(seed)
    local = quat.identity((n, smpl.NUM_JOINTS))
    for name, s in (("spine1", 0.1), ("spine2", 0.1), ("spine3", 0.1), ("neck", 0.2), ("head", 0.2),
                    ("left_collar", 0.1), ("right_collar", 0.1), ("left_shoulder", 0.7),
                    ("right_shoulder", 0.7)):
        local[:, smpl.J[name]] = quat.from_rotvec(rng.normal(0, s, size=(n, 3)))
    for side in ("left", "right"):
        local[:, smpl.J[f"{side}_elbow"]] = quat.from_axis_angle(ch.HINGE_AXIS[side], rng.uniform(0.1, 2.0, n))
        local[:, smpl.J[f"{side}_wrist"]] = quat.from_rotvec(rng.normal(0, 0.3, size=(n, 3)))
    local[:, 0] = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), rng.uniform(-np.pi, np.pi, n))
    root = np.column_stack((rng.normal(0, 1, n), np.full(n, 0.95), rng.normal(0, 1, n)))
    return IKData(np.full(n, subject, np.int16), (np.arange(n) * motions // n).astype(np.int32), root,
                  quat.canonical(local), [f"{subject}_{k:02d}" for k in range(motions)])
