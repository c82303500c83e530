"""Simulated Vive trackers worn on a known body (the synthetic source, `eval legs`).

Each tracker is rigidly mounted on its joint (``fusion.trackers.ROLE_JOINT``) with a
mounting (``fusion.trackers.DEFAULT_OFFSETS`` unless given) and reports that pose with
what a Lighthouse tracker shows: white position jitter, a small rotation jitter, and
occasional dropouts (the pose invalid for ``dropout_s``, e.g. an occluded tracker).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..core import quat, rig
from ..fusion.trackers import DEFAULT_OFFSETS, ROLE_JOINT, Offset
from ..shm import layouts

ROLES = tuple(ROLE_JOINT)


@dataclass(frozen=True)
class TrackerNoise:
    pos_sd_m: float = 0.0012          # per axis: ~2 mm 3-D jitter
    rot_sd_deg: float = 0.3           # per axis: ~0.5 degrees
    dropouts_per_s: float = 0.1       # per tracker
    dropout_s: float = 0.1


def check_roles(roles: Sequence[str], where: str) -> None:
    bad = [r for r in roles if r not in ROLES]
    if bad or len(set(roles)) != len(roles):
        raise ValueError(f"{where}: {list(roles)!r}: roles must be distinct, each one of {', '.join(ROLES)}")


def simulate(gpos: np.ndarray, grot: np.ndarray, roles: Sequence[str], rng: np.random.Generator, fps: float,
             mount: Mapping[str, Offset] | None = None,
             noise: TrackerNoise | None = TrackerNoise()) -> tuple[np.ndarray, np.ndarray]:
    """Tracker poses of bodies (world joints ``gpos`` (T, 24, 3), ``grot`` (T, 24, 4)):
    (poses (T, R, 7) x y z qx qy qz qw, valid (T, R) bool) for ``roles`` in order."""
    mount = {**DEFAULT_OFFSETS, **(mount or {})}
    n = gpos.shape[0]
    out = np.empty((n, len(roles), 7))
    valid = np.ones((n, len(roles)), bool)
    for k, r in enumerate(roles):
        j, o = ROLE_JOINT[r], mount[r]
        p, q = rig.attach(gpos[:, j], grot[:, j], np.array(o.pos), np.array(o.rot))
        if noise is not None:
            p = p + rng.normal(0.0, noise.pos_sd_m, p.shape)
            q = quat.mul(q, quat.from_rotvec(np.deg2rad(rng.normal(0.0, noise.rot_sd_deg, p.shape))))
            starts = np.flatnonzero(rng.random(n) < noise.dropouts_per_s / fps)
            for s in starts:
                valid[s:s + max(1, int(round(noise.dropout_s * fps))), k] = False
        out[:, k, :3], out[:, k, 3:] = p, quat.normalize(q)
    return out, valid


def fill_samples(rec: np.ndarray, poses: np.ndarray, valid: np.ndarray, roles: Sequence[str]) -> None:
    """Write simulated trackers into tracker samples ``rec`` (T,), slots 3.. in ``roles`` order."""
    for k, r in enumerate(roles):
        slot = layouts.HMD + 3 + k
        rec["dev_role"][:, slot] = layouts.TRACKER_ROLES.index(r)
        rec["dev_valid"][:, slot] = valid[:, k]
        rec["dev_pos"][:, slot] = poses[:, k, :3]
        rec["dev_rot"][:, slot] = poses[:, k, 3:]
