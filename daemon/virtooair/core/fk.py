"""Batched forward kinematics on the SMPL tree."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from . import quat
from .smpl import DEFAULT_OFFSETS, NUM_JOINTS, PARENTS


def forward_kinematics(
    root_pos: ArrayLike, local_rot: ArrayLike, offsets: ArrayLike = DEFAULT_OFFSETS
) -> tuple[np.ndarray, np.ndarray]:
    """Root position (..., 3) + local quaternions (..., 24, 4) -> global positions
    (..., 24, 3) and global rotations (..., 24, 4).

    ``offsets`` (24, 3) or (..., 24, 3) are each joint's rest offset from its parent,
    expressed in the parent's frame; the root's local rotation is its global one.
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
    for j in range(1, NUM_JOINTS):
        p = PARENTS[j]
        grot[..., j, :] = quat.mul(grot[..., p, :], local_rot[..., j, :])
        gpos[..., j, :] = gpos[..., p, :] + quat.rotate(grot[..., p, :], offsets[..., j, :])
    return gpos, grot


def rest_positions(offsets: ArrayLike = DEFAULT_OFFSETS) -> np.ndarray:
    """Joint positions of the T-pose (identity rotations) with the pelvis at the origin."""
    gpos, _ = forward_kinematics(np.zeros(3), quat.identity((NUM_JOINTS,)), offsets)
    return gpos


def local_from_global(global_rot: ArrayLike) -> np.ndarray:
    """Inverse of the rotation part of FK: global (..., 24, 4) -> local (..., 24, 4)."""
    g = quat.normalize(global_rot)
    loc = np.empty_like(g)
    loc[..., 0, :] = g[..., 0, :]
    for j in range(1, NUM_JOINTS):
        loc[..., j, :] = quat.mul(quat.conj(g[..., PARENTS[j], :]), g[..., j, :])
    return loc
