"""Compose the published SMPL pose from what the pipeline has for one tracker sample.

Today: the ground truth carried by synthetic/mocap samples (flagged GROUND_TRUTH per
joint) — the learned upper body and camera legs are merged here as their stages land.
A sample without ground truth and without model output gives a flagged fallback
T-pose standing under the headset rather than nothing.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import quat, smpl
from ..protocol.v1 import Flag, JointSource
from ..shm import layouts


@dataclass
class ComposedPose:
    t_sample: int
    root: np.ndarray
    quats: np.ndarray  # (24, 4) float32
    src: np.ndarray  # (24,) uint8
    conf: np.ndarray  # (24,) float in [0, 1]
    flags: int
    trackers: dict[str, np.ndarray] = field(default_factory=dict)


def _trackers(sample: np.ndarray) -> dict[str, np.ndarray]:
    out = {}
    for slot in range(3, layouts.MAX_DEVICES):
        role = int(sample["dev_role"][slot])
        if sample["dev_valid"][slot] and 0 < role < len(layouts.TRACKER_ROLES):
            out[layouts.TRACKER_ROLES[role]] = np.concatenate((sample["dev_pos"][slot], sample["dev_rot"][slot]))
    return out


def compose(sample: np.ndarray) -> ComposedPose:
    flags = int(sample["flags"])
    if sample["has_gt"]:
        return ComposedPose(
            t_sample=int(sample["t_sample"]), root=np.array(sample["gt_root"], dtype=np.float64),
            quats=quat.canonical(sample["gt_quats"]).astype(np.float32),
            src=np.full(24, JointSource.GROUND_TRUTH, np.uint8), conf=np.ones(24),
            flags=flags | Flag.GROUND_TRUTH, trackers=_trackers(sample))
    # No body estimate: stand a rest pose under the headset, clearly flagged.
    q = quat.identity((24,)).astype(np.float32)
    root = np.array([0.0, smpl.PELVIS_HEIGHT, 0.0])
    if sample["dev_valid"][layouts.HMD]:
        hp = sample["dev_pos"][layouts.HMD]
        root = np.array([hp[0], smpl.PELVIS_HEIGHT, hp[2]])
    return ComposedPose(t_sample=int(sample["t_sample"]), root=root, quats=q,
                        src=np.full(24, JointSource.FALLBACK, np.uint8), conf=np.zeros(24),
                        flags=flags | Flag.DEGRADED, trackers=_trackers(sample))
