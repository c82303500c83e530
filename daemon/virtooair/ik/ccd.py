"""Cyclic coordinate descent on an SMPL chain (arm: collar, shoulder, elbow → wrist).

Used by the live upper-body stage to put the hand exactly on the controller starting
from the network's pose, and as a Table 1 baseline (from a relaxed pose / the previous
frame).  Per sweep, from the end inward, each joint turns the end effector toward the
target: ball joints by the shortest arc (the collar damped, so the arm moves first),
the elbow only about its hinge axis with flexion kept in [0°, 160°] — it can neither
hyperextend nor flip to the other side — taking the hinge turn that sets the
shoulder–target reach exactly when one exists (see ``_hinge_step``).  Stops at ``tol``
or ``max_iter`` sweeps.

Collar reach step: when the shoulder–target distance is outside what the elbow can
give (arm nearly straight toward a target a few mm too far, or folded past 160°), the
collar first turns by the smallest angle that brings it inside (closed form, law of
cosines on the collar bone); the hinge and shoulder steps are then exact, so a
reachable target is met in one sweep.  Without it the damped collar crawled toward
such targets and 18 % of the network-started arms on the CMU test frames ran all 40
sweeps, ending up to 4 cm off (``ccd_reference`` keeps that first version).

The elbow's reach is that of its current rotation (the network's may swing a little off
the hinge, which shortens the straight arm); when only the pure hinge reaches, the
off-hinge part is dropped (the wrist's own rotation comes from the controller anyway).
A target beyond the chain's reach (collar bone + the elbow's longest reach) is not
chased: the collar leans toward it (≤ 30°), the arm is set straight (elbow flexion
removed, shoulder aimed) and the result is flagged ``reachable=False``.

Run time: scalar Python on float tuples (``scalar``), ~20–40 µs per arm and sweep;
``ccd_reference`` is the numpy original (the benchmark's baseline).  ``native/csrc/ccd.c``
is this module in C (``native.upper.CompiledCCD.solve``, and the live solver's compiled
path), held to it by ``tests/native/test_upper_native.py``: a change here needs the same
change there.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..core import scalar as s
from . import chain as ch

DEFAULT_TOL = 5e-4          # m: half the 1 mm the live stage promises
DEFAULT_MAX_ITER = 40
COLLAR_WEIGHT = 0.2         # fraction of the collar's full CCD step (collars move little)
COLLAR_MAX_TURN = math.radians(30.0)   # out of reach: the collar leans toward the target at most this
_REACH_MARGIN = 1e-7        # m: the collar step aims this far inside the elbow's range
_EXACT = 1e-9               # m: end this close to the target → the sweep's remaining steps are no-ops
_TWO_PI = 2.0 * math.pi


@dataclass
class Result:
    local: np.ndarray        # (k, 4) solved local rotations of chain.joints
    residual: float          # |end − target| (m)
    iterations: int
    reachable: bool
    converged: bool


Solve = Callable[..., Result]
"""``solve``'s signature (``native.upper.CompiledCCD.solve`` is another)."""


def _update(sc: ch.ScalarChain, br: s.Quat, local: list[s.Quat], pos: list[s.Vec], rot: list[s.Quat], i: int) -> None:
    """Redo ``pos``/``rot`` in place after ``local[i]`` changed (joints before i stay)."""
    g = br if i == 0 else rot[i - 1]
    p = pos[i]
    for j in range(i, len(local)):
        g = s.mul(g, local[j])
        rot[j] = g
        p = s.add(p, s.rotate(g, sc.offsets[j]))
        pos[j + 1] = p


def _wrap(a: float) -> float:
    return (a + math.pi) % _TWO_PI - math.pi


def _hinge_geometry(q: s.Quat, axis: s.Vec, u: s.Vec, w_local: s.Vec) -> tuple[float, float, float, float]:
    """For reach |u + R(axis_par, θ)·w|: (const, amplitude r, phase θ0, flexion f).

    |u + R w|² = const + 2 r cos(θ + θ0) (``chain.hinge_angles_for_distance``), with w
    and the axis taken into the parent's frame by the elbow's current rotation q.
    """
    w = s.rotate(q, w_local)
    a = s.rotate(q, axis)
    au, aw = s.dot(u, a), s.dot(w, a)
    pu = s.sub(u, s.scale(a, au))
    pw = s.sub(w, s.scale(a, aw))
    r = s.norm(pu) * s.norm(pw)
    const = s.dot(u, u) + s.dot(w, w) + 2.0 * au * aw
    th0 = math.atan2(s.dot(s.cross(pu, pw), a), s.dot(pu, pw))
    return const, r, th0, s.twist_angle(q, axis)


def _reach_range(const: float, r: float, th0: float, f: float) -> tuple[float, float]:
    """Shortest and longest parent→end distance over flexion in [0, max]."""
    lo_t, hi_t = -f, ch.ELBOW_MAX_FLEX - f          # allowed hinge turns
    cands = [lo_t, hi_t]
    for ext in (-th0, math.pi - th0):               # cos(θ + θ0) = ±1
        for k in (-1, 0, 1):
            t = ext + k * _TWO_PI
            if lo_t <= t <= hi_t:
                cands.append(t)
    d2 = [const + 2.0 * r * math.cos(t + th0) for t in cands]
    return math.sqrt(max(min(d2), 0.0)), math.sqrt(max(max(d2), 0.0))


def _hinge_step(q: s.Quat, axis: s.Vec, geom: tuple[float, float, float, float], dist: float, g: s.Quat,
                p: s.Vec, e: s.Vec, t: s.Vec) -> s.Quat:
    """Turn about the hinge, flexion kept in [0, max].

    When the parent–target distance ``dist`` is attainable, take the smallest hinge turn
    that gives the chain exactly that reach (then the parent's ball step finishes the
    job); otherwise the classic CCD step that turns the end effector toward the target.
    """
    const, r, th0, f = geom                          # _hinge_geometry of q
    theta = None
    if r >= 1e-12:
        c = (dist * dist - const) / (2.0 * r)
        if -1.0 - 1e-12 <= c <= 1.0 + 1e-12:
            ac = math.acos(max(-1.0, min(1.0, c)))
            ok = [x for x in (_wrap(ac - th0), _wrap(-ac - th0)) if 0.0 <= f + x <= ch.ELBOW_MAX_FLEX]
            if ok:
                theta = min(ok, key=abs)
    if theta is None:
        n = s.rotate(g, axis)                        # hinge axis in world
        a, b = s.sub(e, p), s.sub(t, p)
        a = s.sub(a, s.scale(n, s.dot(a, n)))
        b = s.sub(b, s.scale(n, s.dot(b, n)))
        if s.norm(a) < 1e-9 or s.norm(b) < 1e-9:
            return q
        theta = math.atan2(s.dot(s.cross(a, b), n), s.dot(a, b))
    theta = min(max(f + theta, 0.0), ch.ELBOW_MAX_FLEX) - f
    return s.mul(q, s.from_axis_angle(axis, theta))


def _world_turn(q: s.Quat, parent: s.Quat, r: s.Quat) -> s.Quat:
    """Local rotation after turning the joint's global rotation by world rotation r:
    G' = R·G  →  L' = P⁻¹·R·P·L."""
    return s.normalize(s.mul(s.mul(s.mul(s.conj(parent), r), parent), q))


def _ball_step(q: s.Quat, parent: s.Quat, p: s.Vec, e: s.Vec, t: s.Vec, weight: float) -> s.Quat:
    r = s.from_two_vectors(s.sub(e, p), s.sub(t, p))
    if weight < 1.0:
        r = s.slerp_from_identity(r, weight)
    return _world_turn(q, parent, r)


def _collar_reach_step(q: s.Quat, parent: s.Quat, pc: s.Vec, ps: s.Vec, t: s.Vec, goal: float) -> s.Quat:
    """Smallest collar turn (about its joint pc) putting the shoulder ps at ``goal``
    from the target t; as close as the collar bone allows when ``goal`` is impossible."""
    a, b = s.sub(ps, pc), s.sub(t, pc)
    lc, d = s.norm(a), s.norm(b)
    if lc < 1e-9 or d < 1e-9:
        return q
    c = (lc * lc + d * d - goal * goal) / (2.0 * lc * d)
    want = math.acos(max(-1.0, min(1.0, c)))          # wanted angle between a and b
    n = s.cross(a, b)
    nn = s.norm(n)
    have = math.atan2(nn, s.dot(a, b))
    if nn < 1e-12:                                     # collinear: any perpendicular axis
        n = s.cross(a, (1.0, 0.0, 0.0))
        if s.norm(n) < 1e-6 * lc:
            n = s.cross(a, (0.0, 1.0, 0.0))
    return _world_turn(q, parent, s.from_axis_angle(s.unit(n), have - want))


def _straighten(sc: ch.ScalarChain, bp: s.Vec, br: s.Quat, local: list[s.Quat], t: s.Vec) -> list[s.Quat]:
    """Out of reach: turn the collar toward the target (at most ``COLLAR_MAX_TURN``),
    remove hinge flexion, then aim the chain's second joint (or the first for one-joint
    chains) straight at the target."""
    local = list(local)
    if len(local) > 2:
        pos, _ = ch.forward_scalar(sc, bp, br, local)
        r = s.from_two_vectors(s.sub(pos[1], pos[0]), s.sub(t, pos[0]))
        ang = 2.0 * math.acos(min(1.0, abs(r[3])))
        if ang > COLLAR_MAX_TURN:
            r = s.slerp_from_identity(r, COLLAR_MAX_TURN / ang)
        local[0] = _world_turn(local[0], br, r)
    for i, ax in sc.hinge.items():
        local[i] = s.mul(local[i], s.from_axis_angle(ax, -s.twist_angle(local[i], ax)))
    i = 1 if len(local) > 1 else 0
    pos, rot = ch.forward_scalar(sc, bp, br, local)
    parent = br if i == 0 else rot[i - 1]
    local[i] = _ball_step(local[i], parent, pos[i], pos[-1], t, 1.0)
    return local


def straighten(c: ch.Chain, base_pos: np.ndarray, base_rot: np.ndarray, local: np.ndarray,
               target: np.ndarray) -> np.ndarray:
    """Out-of-reach pose of chain ``c`` toward ``target`` (see ``_straighten``), numpy in/out."""
    sc = ch.scalar_chain(c)
    out = _straighten(sc, s.vec(np.asarray(base_pos, dtype=np.float64).tolist()),
                      s.quat(np.asarray(base_rot, dtype=np.float64).tolist()),
                      [s.canonical(s.normalize(tuple(q))) for q in np.asarray(local, dtype=np.float64).tolist()],
                      s.vec(np.asarray(target, dtype=np.float64).tolist()))
    return np.array(out)


def _max_reach(sc: ch.ScalarChain, local: list[s.Quat]) -> tuple[float, dict[int, tuple]]:
    """Farthest the end can get from the first joint — rigid bones, plus each hinge's
    longest reach over its allowed flexion (hinges keep their swing during CCD) — and
    the hinges' geometry (reused by the first sweep)."""
    reach = 0.0
    skip: set[int] = set()
    geoms = {}
    for i, ax in sc.hinge.items():
        if i == 0:
            continue
        g = _hinge_geometry(local[i], ax, sc.offsets[i - 1], sc.offsets[i])
        geoms[i] = (g, _reach_range(*g))
        reach += geoms[i][1][1]
        skip.update((i - 1, i))
    return reach + sum(s.norm(o) for k, o in enumerate(sc.offsets) if k not in skip), geoms


def solve(c: ch.Chain, base_pos: np.ndarray, base_rot: np.ndarray, local0: np.ndarray,
          target: np.ndarray, tol: float = DEFAULT_TOL, max_iter: int = DEFAULT_MAX_ITER) -> Result:
    """Move ``local0`` (k, 4) so that the chain's end effector reaches ``target``.

    base_pos/base_rot: world pose of the joint the chain hangs from (spine3).
    """
    t = s.vec(np.asarray(target, dtype=np.float64).tolist())
    if not all(math.isfinite(v) for v in t):
        raise ValueError("CCD target is not finite")
    sc = ch.scalar_chain(c)
    bp = s.vec(np.asarray(base_pos, dtype=np.float64).tolist())
    br = s.quat(np.asarray(base_rot, dtype=np.float64).tolist())
    # w ≥ 0 so the twist (flexion) angle is measured in (−π, π] as the limits assume.
    local = [s.canonical(s.normalize(tuple(q))) for q in np.asarray(local0, dtype=np.float64).tolist()]
    k = len(local)
    pos, rot = ch.forward_scalar(sc, bp, br, local)
    # Reach from the first joint that moves the end effector's distance (the collar's
    # own position is fixed by the base).
    reach, geoms = _max_reach(sc, local)
    if s.dist(t, pos[0]) > reach - 1e-6 and sc.hinge:
        # The network's elbow may carry some swing off the hinge, which shortens the
        # straight arm; if the target needs that length, keep only the hinge flexion.
        hinged = [s.from_axis_angle(sc.hinge[i], s.twist_angle(q, sc.hinge[i])) if i in sc.hinge else q
                  for i, q in enumerate(local)]
        reach_h, geoms_h = _max_reach(sc, hinged)
        if s.dist(t, pos[0]) <= reach_h - 1e-6:
            local, reach, geoms = hinged, reach_h, geoms_h
            pos, rot = ch.forward_scalar(sc, bp, br, local)
    if s.dist(t, pos[0]) > reach - 1e-6:
        local = _straighten(sc, bp, br, local, t)
        pos, _ = ch.forward_scalar(sc, bp, br, local)
        return Result(np.array(local), s.dist(pos[-1], t), 0, False, False)
    it = 0
    res = s.dist(pos[-1], t)
    while res > tol and it < max_iter:
        it += 1
        for i in range(k - 1, -1, -1):
            if i < k - 1 and s.dist(pos[-1], t) < _EXACT:
                break                    # the rest of the sweep would turn by ~0
            ax = sc.hinge.get(i)
            if ax is not None:
                cached = geoms.pop(i, None)
                geom = cached[0] if cached else _hinge_geometry(local[i], ax, sc.offsets[i - 1], sc.offsets[i])
                if i > 1:
                    # Reach step on the grandparent (collar) when the elbow cannot give it.
                    lo, hi = cached[1] if cached else _reach_range(*geom)
                    d = s.dist(t, pos[i - 1])
                    if d > hi or d < lo:
                        goal = hi - _REACH_MARGIN if d > hi else lo + _REACH_MARGIN
                        gp = br if i == 2 else rot[i - 3]
                        local[i - 2] = _collar_reach_step(local[i - 2], gp, pos[i - 2], pos[i - 1], t, goal)
                        _update(sc, br, local, pos, rot, i - 2)
                dist = s.dist(t, pos[i - 1]) if i > 0 else 0.0
                local[i] = _hinge_step(local[i], ax, geom, dist, rot[i], pos[i], pos[-1], t)
            else:
                parent = br if i == 0 else rot[i - 1]
                w = COLLAR_WEIGHT if (i == 0 and k > 2) else 1.0
                local[i] = _ball_step(local[i], parent, pos[i], pos[-1], t, w)
            _update(sc, br, local, pos, rot, i)
        res = s.dist(pos[-1], t)
    return Result(np.array(local), res, it, True, res <= tol)
