"""Batched forward kinematics on the SMPL tree."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from . import quat
from .smpl import DEFAULT_OFFSETS, NUM_JOINTS, PARENTS


def forward_kinematics(
    root_pos: ArrayLike, local_rot: ArrayLike, offsets: ArrayLike = DEFAULT_OFFSETS,
    joints: tuple[int, ...] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Root position (..., 3) + local quaternions (..., 24, 4) -> global positions
    (..., 24, 3) and global rotations (..., 24, 4).

    ``offsets`` (24, 3) or (..., 24, 3) are each joint's rest offset from its parent,
    expressed in the parent's frame; the root's local rotation is its global one.
    ``joints``: compute only these joints (and their ancestors); other entries of the
    result are undefined.  Cheaper when a caller needs a few chains of one pose.
    """
    root_pos = np.asarray(root_pos, dtype=np.float64)
    local_rot = quat.normalize(local_rot)
    offsets = np.asarray(offsets, dtype=np.float64)
    if local_rot.shape[-2] != NUM_JOINTS:
        raise ValueError(f"expected {NUM_JOINTS} joints, got shape {local_rot.shape}")
    batch = np.broadcast_shapes(root_pos.shape[:-1], local_rot.shape[:-2], offsets.shape[:-2])
    gpos = np.empty(batch + (NUM_JOINTS, 3))
    grot = np.empty(batch + (NUM_JOINTS, 4))
    gpos[..., 0, :] = root_pos
    grot[..., 0, :] = local_rot[..., 0, :]
    # One vectorised step per tree depth (9 for SMPL) instead of one per joint: the
    # per-call overhead of numpy dominates on single poses.
    offsets = np.broadcast_to(offsets, batch + (NUM_JOINTS, 3))
    for idx, par in (_LEVELS if joints is None else _plan(tuple(sorted(joints)))):
        pr = grot[..., par, :]
        grot[..., idx, :] = quat.mul(pr, local_rot[..., idx, :])
        gpos[..., idx, :] = gpos[..., par, :] + quat.rotate(pr, offsets[..., idx, :])
    return gpos, grot


def _levels() -> list[tuple[np.ndarray, np.ndarray]]:
    depth = [0] * NUM_JOINTS
    for j in range(1, NUM_JOINTS):
        depth[j] = depth[PARENTS[j]] + 1
    out = []
    for d in range(1, max(depth) + 1):
        idx = np.array([j for j in range(NUM_JOINTS) if depth[j] == d])
        out.append((idx, np.array([PARENTS[j] for j in idx])))
    return out


_LEVELS = _levels()
_PLANS: dict[tuple[int, ...], list[tuple[np.ndarray, np.ndarray]]] = {}


def _plan(joints: tuple[int, ...]) -> list[tuple[np.ndarray, np.ndarray]]:
    """The depth levels restricted to ``joints`` and their ancestors (cached)."""
    plan = _PLANS.get(joints)
    if plan is None:
        need: set[int] = set()
        for j in joints:
            while j > 0 and j not in need:
                need.add(j)
                j = PARENTS[j]
        plan = []
        for idx, par in _LEVELS:
            keep = np.array([k in need for k in idx])
            if keep.any():
                plan.append((idx[keep], par[keep]))
        _PLANS[joints] = plan
    return plan
_PARENT_IDX = np.array(PARENTS[1:])


def rest_positions(offsets: ArrayLike = DEFAULT_OFFSETS) -> np.ndarray:
    """Joint positions of the T-pose (identity rotations) with the pelvis at the origin."""
    gpos, _ = forward_kinematics(np.zeros(3), quat.identity((NUM_JOINTS,)), offsets)
    return gpos


def local_from_global(global_rot: ArrayLike) -> np.ndarray:
    """Inverse of the rotation part of FK: global (..., 24, 4) -> local (..., 24, 4)."""
    g = quat.normalize(global_rot)
    loc = np.empty_like(g)
    loc[..., 0, :] = g[..., 0, :]
    loc[..., 1:, :] = quat.mul(quat.conj(g[..., _PARENT_IDX, :]), g[..., 1:, :])
    return loc
