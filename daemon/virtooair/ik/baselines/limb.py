"""Analytic two-bone arm solver ("Limb" baseline) with a natural elbow-bend heuristic.

The collar keeps its given rotation; the elbow flexion that makes the shoulder–wrist
distance right is solved in closed form on the SMPL offsets (hinge axis from
``chain``); the elbow swings toward a pole below, behind and slightly outside the
shoulder in the torso frame — where a relaxed elbow points.  Out of reach: arm straight
toward the target, flagged.
"""
from __future__ import annotations

from typing import Final

import numpy as np

from ...core import quat
from .. import chain as ch
from ..ccd import Result
from ..geometry import align_two, unit

# Pole direction in the torso (spine3) frame: down, back, a little outward (+x = left).
POLE: Final[dict[str, np.ndarray]] = {"left": unit(np.array([0.3, -1.0, -0.5])),
                                      "right": unit(np.array([-0.3, -1.0, -0.5]))}


def _flexion_for_distance(o_e: np.ndarray, o_w: np.ndarray, axis: np.ndarray, dist: float) -> float | None:
    """Flexion φ with |o_e + R(axis, φ)·o_w| = dist, in [0, max]; None if impossible."""
    a_e, a_w = o_e @ axis, o_w @ axis
    pe, pw = o_e - a_e * axis, o_w - a_w * axis
    r = float(np.linalg.norm(pe) * np.linalg.norm(pw))
    # |o_e + R o_w|² = |o_e|² + |o_w|² + 2(a_e a_w + r cos(φ + φ0))
    c = (dist * dist - o_e @ o_e - o_w @ o_w - 2 * a_e * a_w) / (2 * max(r, 1e-12))
    if c > 1.0 + 1e-9 or c < -1.0 - 1e-9:
        return None
    phi0 = float(np.arctan2(np.cross(pe, pw) @ axis, pe @ pw))
    phi = float(np.arccos(np.clip(c, -1.0, 1.0))) - phi0
    # Two mirror solutions ±; take the one with positive flexion.
    if phi < 0 or phi > ch.ELBOW_MAX_FLEX:
        phi = -float(np.arccos(np.clip(c, -1.0, 1.0))) - phi0
    return float(np.clip(phi, 0.0, ch.ELBOW_MAX_FLEX))


def solve(c: ch.Chain, side: str, base_pos: np.ndarray, base_rot: np.ndarray, local0: np.ndarray,
          target: np.ndarray) -> Result:
    """Arm chain (collar, shoulder, elbow → wrist) of ``side``; ``local0[0]`` (collar) kept."""
    target = np.asarray(target, dtype=np.float64)
    if not np.all(np.isfinite(target)):
        raise ValueError("Limb target is not finite")
    local = quat.normalize(np.asarray(local0, dtype=np.float64)).copy()
    axis = c.hinge[2]
    o_e, o_w = c.offsets[1], c.offsets[2]
    pos, rot = ch.forward(c, base_pos, base_rot, local)
    p_s, g_c = pos[1], rot[0]
    d = float(np.linalg.norm(target - p_s))
    phi = _flexion_for_distance(o_e, o_w, axis, d)
    reachable = phi is not None
    if phi is None:
        phi = 0.0 if d > np.linalg.norm(o_e + o_w) else ch.ELBOW_MAX_FLEX
    local[2] = quat.from_axis_angle(axis, phi)
    # Shoulder frame: shoulder→wrist vector (with that flexion) onto the target
    # direction, hinge axis onto the normal of the (target, pole) plane.
    w0 = o_e + quat.rotate(local[2], o_w)
    u = unit(target - p_s)
    pole = quat.rotate(base_rot, POLE[side])
    v = pole - (pole @ u) * u
    if np.linalg.norm(v) < 1e-6:                     # target along the pole: any plane will do
        v = quat.rotate(base_rot, np.array([0.0, 0.0, -1.0]))
        v = v - (v @ u) * u
    n = unit(np.cross(unit(v), u))
    # In the shoulder frame the flexed hinge plane normal is axis, the chord w0.
    g_s = align_two(w0, axis, u, n)
    local[1] = quat.normalize(quat.mul(quat.conj(g_c), g_s))
    pos, _ = ch.forward(c, base_pos, base_rot, local)
    return Result(local, float(np.linalg.norm(pos[-1] - target)), 1, reachable, reachable)
