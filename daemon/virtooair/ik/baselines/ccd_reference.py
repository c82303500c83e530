"""Reference CCD in numpy: the solver as first written (before ``ccd``'s scalar rewrite).

Kept as the baseline of ``virtooair bench`` (``bench/ik.py``) and as the oracle of the
tests (``tests/ik/test_ccd_fast.py``): where no collar reach step is needed, ``ccd.solve``
gives the same result to rounding.  The differences are in ``ccd``'s docstring.  Not
used on any live or evaluation path.

Per sweep, from the end inward, each joint turns the end effector toward the target:
ball joints by the shortest arc (the collar damped), the elbow about its hinge with
flexion in [0°, 160°], taking the turn that sets the shoulder–target reach exactly when
one exists.  Out of reach (beyond the sum of the bone lengths): arm straight, flagged.
"""
from __future__ import annotations

import numpy as np

from ...core import quat
from .. import chain as ch
from ..ccd import COLLAR_WEIGHT, DEFAULT_MAX_ITER, DEFAULT_TOL, Result
from .sweeps import end_error, out_of_reach, sweep_until


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def _hinge_step(local: np.ndarray, axis: np.ndarray, offset_in: np.ndarray, offset_out: np.ndarray,
                dist: float, g: np.ndarray, p: np.ndarray, e: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Turn about the hinge, flexion kept in [0, max].

    When the parent–target distance ``dist`` is attainable, take the smallest hinge turn
    that gives the chain exactly that reach (then the parent's ball step finishes the
    job: CCD converges in a sweep or two instead of crawling); otherwise the classic
    CCD step that turns the end effector toward the target.
    """
    f = ch.flexion(local, axis)
    w = quat.rotate(local, offset_out)                 # end offset in the parent's frame
    a_par = quat.rotate(local, axis)                   # hinge axis in the parent's frame
    sol = ch.hinge_angles_for_distance(offset_in, w, a_par, dist)
    theta = None
    if sol is not None:
        ok = [_wrap(s) for s in sol if 0.0 <= f + _wrap(s) <= ch.ELBOW_MAX_FLEX]
        if ok:
            theta = min(ok, key=abs)
    if theta is None:
        n = quat.rotate(g, axis)                     # hinge axis in world
        a = e - p
        b = t - p
        a = a - (a @ n) * n
        b = b - (b @ n) * n
        if np.linalg.norm(a) < 1e-9 or np.linalg.norm(b) < 1e-9:
            return local
        theta = float(np.arctan2(np.cross(a, b) @ n, a @ b))
    theta = float(np.clip(f + theta, 0.0, ch.ELBOW_MAX_FLEX) - f)
    return quat.mul(local, quat.from_axis_angle(axis, theta))


def _ball_step(local: np.ndarray, parent: np.ndarray, p: np.ndarray, e: np.ndarray, t: np.ndarray,
               weight: float) -> np.ndarray:
    r = quat.from_two_vectors(e - p, t - p)
    if weight < 1.0:
        r = quat.slerp(quat.identity(), r, weight)
    # G' = R·G  →  L' = P⁻¹·R·P·L
    return quat.normalize(quat.mul(quat.mul(quat.mul(quat.conj(parent), r), parent), local))


def straighten(c: ch.Chain, base_pos: np.ndarray, base_rot: np.ndarray, local: np.ndarray,
               target: np.ndarray) -> np.ndarray:
    """Out of reach: remove hinge flexion, then aim the chain's second joint (or the
    first for one-joint chains) straight at the target."""
    local = local.copy()
    for i, ax in c.hinge.items():
        local[i] = quat.mul(local[i], quat.from_axis_angle(ax, -ch.flexion(local[i], ax)))
    i = 1 if len(c.joints) > 1 else 0
    pos, rot = ch.forward(c, base_pos, base_rot, local)
    local[i] = _ball_step(local[i], ch.parent_rot(base_rot, rot, i), pos[i], pos[-1], target, 1.0)
    return local


def solve(c: ch.Chain, base_pos: np.ndarray, base_rot: np.ndarray, local0: np.ndarray,
          target: np.ndarray, tol: float = DEFAULT_TOL, max_iter: int = DEFAULT_MAX_ITER) -> Result:
    """Move ``local0`` (k, 4) so that the chain's end effector reaches ``target``.

    base_pos/base_rot: world pose of the joint the chain hangs from (spine3).
    """
    target = np.asarray(target, dtype=np.float64)
    local = quat.normalize(np.asarray(local0, dtype=np.float64)).copy()
    if not np.all(np.isfinite(target)):
        raise ValueError("CCD target is not finite")
    pos, rot = ch.forward(c, base_pos, base_rot, local)
    # Reach from the first joint that moves the end effector's distance (the collar's
    # own position is fixed by the base).
    reach = float(c.lengths.sum())
    if np.linalg.norm(target - pos[0]) > reach - 1e-6:
        return out_of_reach(c, base_pos, base_rot, straighten(c, base_pos, base_rot, local, target), target)

    def sweep() -> float:  # from the end inward, each joint turns the end effector toward the target
        for i in range(len(c.joints) - 1, -1, -1):
            pos, rot = ch.forward(c, base_pos, base_rot, local)
            parent = ch.parent_rot(base_rot, rot, i)
            if i in c.hinge:
                dist = float(np.linalg.norm(target - pos[i - 1])) if i > 0 else 0.0
                local[i] = _hinge_step(local[i], c.hinge[i], c.offsets[i - 1], c.offsets[i], dist,
                                       rot[i], pos[i], pos[-1], target)
            else:
                w = COLLAR_WEIGHT if (i == 0 and len(c.joints) > 2) else 1.0
                local[i] = _ball_step(local[i], parent, pos[i], pos[-1], target, w)
        return end_error(c, base_pos, base_rot, local, target)

    res, it = sweep_until(sweep, float(np.linalg.norm(pos[-1] - target)), tol, max_iter)
    return Result(local, res, it, True, res <= tol)
