"""FABRIK (Aristidou & Lasenby 2011) on an SMPL chain, then back to local rotations.

Positions of the chain joints and end effector are moved by alternating backward
(end pinned at the target) and forward (root pinned at its base) passes until the end
is within ``tol`` or ``max_iter`` passes.  Rotations are recovered joint by joint with
the smallest rotation that points each bone at its new child position, so bone twist is
inherited from the start pose.  Unreachable targets: chain straight toward the target,
flagged.  Table 1 baseline (no joint limits — that is what plain FABRIK does).
"""
from __future__ import annotations

import numpy as np

from ...core import quat
from .. import chain as ch
from ..ccd import Result
from ..geometry import unit
from .sweeps import end_error, out_of_reach, sweep_until

DEFAULT_TOL = 5e-4
DEFAULT_MAX_ITER = 40


def _to_local(c: ch.Chain, base_rot: np.ndarray, local0: np.ndarray, pts: np.ndarray) -> np.ndarray:
    local = local0.copy()
    g_parent = base_rot
    for i in range(len(c.joints)):
        g = quat.mul(g_parent, local[i])
        cur = quat.rotate(g, c.offsets[i])
        g = quat.normalize(quat.mul(quat.from_two_vectors(cur, pts[i + 1] - pts[i]), g))
        local[i] = quat.mul(quat.conj(g_parent), g)
        g_parent = g
    return local


def solve(c: ch.Chain, base_pos: np.ndarray, base_rot: np.ndarray, local0: np.ndarray,
          target: np.ndarray, tol: float = DEFAULT_TOL, max_iter: int = DEFAULT_MAX_ITER) -> Result:
    target = np.asarray(target, dtype=np.float64)
    if not np.all(np.isfinite(target)):
        raise ValueError("FABRIK target is not finite")
    local0 = quat.normalize(np.asarray(local0, dtype=np.float64))
    pts, _ = ch.forward(c, base_pos, base_rot, local0)
    lengths = c.lengths
    root = pts[0].copy()
    if np.linalg.norm(target - root) >= lengths.sum():
        d = unit(target - root)
        pts = root + np.concatenate(([0.0], np.cumsum(lengths)))[:, None] * d
        return out_of_reach(c, base_pos, base_rot, _to_local(c, base_rot, local0, pts), target)

    def sweep() -> float:  # backward pass (end on the target), then forward (root on its base)
        pts[-1] = target
        for i in range(len(pts) - 2, -1, -1):
            pts[i] = pts[i + 1] + lengths[i] * unit(pts[i] - pts[i + 1])
        pts[0] = root
        for i in range(1, len(pts)):
            pts[i] = pts[i - 1] + lengths[i - 1] * unit(pts[i] - pts[i - 1])
        return float(np.linalg.norm(pts[-1] - target))

    _, it = sweep_until(sweep, float(np.linalg.norm(pts[-1] - target)), tol, max_iter)
    local = _to_local(c, base_rot, local0, pts)
    res = end_error(c, base_pos, base_rot, local, target)
    return Result(local, res, it, True, res <= tol)
