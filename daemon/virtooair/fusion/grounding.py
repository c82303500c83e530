"""Keep the feet on the floor: contact detection with hysteresis, foot locking (no
sliding while planted), and two-bone leg IK (hip-knee-ankle) so a planted foot stays
on its lock point and no foot goes through the floor.

Works on a full SMPL pose: forward kinematics gives global joints, the legs' global
rotations are changed in place (thigh and shin swing in the knee's current bend
plane, so the knee never flips), and local rotations are recomputed.  The floor is
the plane y = ``floor_y`` of the standing universe.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..core import fk, quat, smpl
from ..core import scalar as S
from ..native import fusion as fusion_native

J = smpl.J
_REST = fk.rest_positions()
ANKLE_REST_HEIGHT = float(_REST[J["left_ankle"], 1] + smpl.PELVIS_HEIGHT)
TOE_REST_HEIGHT = float(_REST[J["left_foot"], 1] + smpl.PELVIS_HEIGHT)
SIDES = ("left", "right")


@dataclass
class ContactParams:
    enter_height: float = 0.03   # ankle within this of its standing height ...
    enter_speed: float = 0.35    # ... and slower than this (m/s, horizontal) -> planted
    exit_height: float = 0.07    # the tracked ankle rises this much -> lifted
    exit_drift: float = 0.15     # or moves this far from the lock (a step) -> re-plant
    pivot_deg: float = 30.0      # a planted foot's free heading this far from its locked one -> re-lock (a pivot)


@dataclass
class _Foot:
    planted: bool = False
    lock: S.Vec = (0.0, 0.0, 0.0)
    heading: S.Quat | None = None    # the planted sole's locked heading (None: take it this frame)
    last_xz: tuple[float, float] | None = None
    last_t: float | None = None


def _two_bone(hip: S.Vec, knee: S.Vec, ankle: S.Vec, target: S.Vec, forward: S.Vec,
              pole: S.Vec | None = None) -> tuple[S.Vec, S.Vec, bool]:
    """``pole``: bend the knee toward this direction instead of keeping its current side."""
    a = S.dist(knee, hip)
    b = S.dist(ankle, knee)
    d_vec = S.sub(target, hip)
    d = S.norm(d_vec)
    u = S.scale(d_vec, 1.0 / d) if d > 1e-9 else (0.0, -1.0, 0.0)
    reached = abs(a - b) + 1e-6 <= d <= a + b - 1e-6
    d = min(max(d, abs(a - b) + 1e-6), a + b - 1e-6)
    thigh = S.sub(knee, hip) if pole is None else pole
    side = S.sub(thigh, S.scale(u, S.dot(thigh, u)))
    if S.norm(side) < 1e-4:  # straight leg: bend toward the front
        side = S.sub(forward, S.scale(u, S.dot(forward, u)))
    v = S.scale(side, 1.0 / max(S.norm(side), 1e-12))
    cos_a = min(max((a * a + d * d - b * b) / (2 * a * d), -1.0), 1.0)
    sin_a = math.sqrt(1.0 - cos_a * cos_a)
    knee_new = S.add(hip, S.scale(S.add(S.scale(u, cos_a), S.scale(v, sin_a)), a))
    return knee_new, S.add(hip, S.scale(u, d)), reached


def two_bone(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray,
             forward: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """New knee and ankle positions with the ankle on ``target`` if reachable, the knee
    staying on its side of the hip-target line (``forward`` when the leg is straight).
    Returns (knee', ankle', reached)."""
    k, a, ok = _two_bone(S.vec(hip), S.vec(knee), S.vec(ankle), S.vec(target), S.vec(forward))
    return np.array(k), np.array(a), ok


class _Leg(NamedTuple):
    """One leg's global rotations and positions of hip, knee and ankle."""
    g_hip: S.Quat
    p_hip: S.Vec
    g_knee: S.Quat
    p_knee: S.Vec
    g_ankle: S.Quat
    p_ankle: S.Vec


def _leg(q: list[S.Quat], root: S.Vec, off: list[S.Vec], hip: int, knee: int, ankle: int) -> _Leg:
    """Forward kinematics of one leg from the local rotations ``q`` (``q[0]`` the pelvis),
    the root position and the bone offsets."""
    pelvis = q[0]
    g_hip = S.mul(pelvis, q[hip])
    p_hip = S.add(root, S.rotate(pelvis, off[hip]))
    g_knee = S.mul(g_hip, q[knee])
    p_knee = S.add(p_hip, S.rotate(g_hip, off[knee]))
    g_ankle = S.mul(g_knee, q[ankle])
    p_ankle = S.add(p_knee, S.rotate(g_knee, off[ankle]))
    return _Leg(g_hip, p_hip, g_knee, p_knee, g_ankle, p_ankle)


def _bent_locals(pelvis: S.Quat, leg: _Leg, knee_new: S.Vec, ankle_new: S.Vec,
                 g_ankle: S.Quat) -> tuple[S.Quat, S.Quat, S.Quat]:
    """Local rotations of hip, knee and ankle once the two-bone IK has moved the knee to
    ``knee_new`` and the ankle to ``ankle_new``: thigh and shin swing by the shortest
    rotation onto their new directions (so the knee stays in its bend plane), and the ankle
    takes the global rotation ``g_ankle``."""
    d_hip = S.from_two_vectors(S.sub(leg.p_knee, leg.p_hip), S.sub(knee_new, leg.p_hip))
    g_hip2 = S.mul(d_hip, leg.g_hip)
    shin_old = S.rotate(d_hip, S.sub(leg.p_ankle, leg.p_knee))
    d_knee = S.from_two_vectors(shin_old, S.sub(ankle_new, knee_new))
    g_knee2 = S.mul(S.mul(d_knee, d_hip), leg.g_knee)
    return S.mul(S.conj(pelvis), g_hip2), S.mul(S.conj(g_hip2), g_knee2), S.mul(S.conj(g_knee2), g_ankle)


@dataclass
class GroundingState:
    feet: dict[str, _Foot] = dataclasses.field(default_factory=lambda: {s: _Foot() for s in SIDES})

    def copy(self) -> GroundingState:
        return GroundingState({k: dataclasses.replace(f) for k, f in self.feet.items()})


class Grounding:
    def __init__(self, floor_y: float = 0.0, params: ContactParams | None = None,
                 offsets: np.ndarray = smpl.DEFAULT_OFFSETS, native=None) -> None:
        """``native``: the compiled library (``virtooair.native.load``) to run on, None: this
        module's Python (the reference)."""
        self.floor_y = floor_y
        self.p = params or ContactParams()
        self.offsets = offsets
        self._off = [S.vec(o) for o in np.asarray(offsets, dtype=np.float64)]
        self.ankle_h = floor_y + ANKLE_REST_HEIGHT
        self.native: fusion_native.Ground | None = None
        self.state: GroundingState | fusion_native.NativeGroundingState = GroundingState()
        if native is not None:
            self.native = fusion_native.Ground(native, fusion_native.ground_params(offsets, self.ankle_h, self.p))
            self.state = fusion_native.NativeGroundingState()

    def reset(self) -> None:
        if isinstance(self.state, fusion_native.NativeGroundingState):
            self.state.buf[:] = 0.0
        else:
            self.state.feet = GroundingState().feet

    def __call__(self, root: np.ndarray, local: np.ndarray, t: float) -> tuple[np.ndarray, dict[str, bool]]:
        """Grounded local rotations (24, 4) and which feet are planted.

        Per leg on Python floats (one pose, a few dozen quaternion products: numpy's
        per-call overhead would cost ~0.5 ms a frame on the publish path)."""
        if self.native is not None:
            assert isinstance(self.state, fusion_native.NativeGroundingState)
            bits = self.native(root, local, t, self.state)
            return self.native.local.copy(), {s: bool(bits >> i & 1) for i, s in enumerate(SIDES)}
        assert isinstance(self.state, GroundingState)
        out = quat.normalize(np.array(local, dtype=np.float64, copy=True))
        q = [tuple(r) for r in out.tolist()]
        off = self._off
        r0 = S.vec(root)
        pelvis = q[0]
        forward = S.rotate(pelvis, (0.0, 0.0, 1.0))
        planted = {}
        feet = self.state.feet
        for s in SIDES:
            hip, knee, ankle = (J[f"{s}_{n}"] for n in ("hip", "knee", "ankle"))
            leg = _leg(q, r0, off, hip, knee, ankle)
            target = self._target(feet[s], leg.p_ankle, t)
            planted[s] = feet[s].planted
            if target is None:
                continue
            k_new, a_new, _ = _two_bone(leg.p_hip, leg.p_knee, leg.p_ankle, target, forward)
            g_ankle = self._sole(feet[s], S.twist_y(leg.g_ankle)) if planted[s] else leg.g_ankle
            # the toe joint keeps its local rotation; the legs' locals are re-derived
            out[hip], out[knee], out[ankle] = _bent_locals(pelvis, leg, k_new, a_new, g_ankle)
        return quat.canonical(out), planted

    def _sole(self, f: _Foot, free: S.Quat) -> S.Quat:
        """A planted foot's global ankle rotation: flat, with the heading it had when it
        was planted, so the toe does not swing round the locked ankle with every small
        change of the leg estimate; a turn beyond ``pivot_deg`` is a pivot and re-locks."""
        h = f.heading
        cos_half = abs(h[0] * free[0] + h[1] * free[1] + h[2] * free[2] + h[3] * free[3]) if h is not None else 0.0
        if h is None or 2.0 * math.acos(min(1.0, cos_half)) > math.radians(self.p.pivot_deg):
            f.heading = h = free
        return h

    def _target(self, f: _Foot, ankle: S.Vec, t: float) -> S.Vec | None:
        """Where the ankle must be, or None when it is free (in the air, above the floor)."""
        speed = 0.0
        if f.last_xz is not None and f.last_t is not None and t > f.last_t:
            speed = math.hypot(ankle[0] - f.last_xz[0], ankle[2] - f.last_xz[1]) / (t - f.last_t)
        f.last_xz, f.last_t = (ankle[0], ankle[2]), t
        height = ankle[1] - self.ankle_h
        if f.planted:
            drift = math.hypot(ankle[0] - f.lock[0], ankle[2] - f.lock[2])
            if height > self.p.exit_height:
                f.planted, f.heading = False, None
            elif drift > self.p.exit_drift:
                f.lock, f.heading = (ankle[0], self.ankle_h, ankle[2]), None  # a step: plant anew
        elif height < self.p.enter_height and speed < self.p.enter_speed:
            f.planted, f.heading = True, None
            f.lock = (ankle[0], self.ankle_h, ankle[2])
        if f.planted:
            return f.lock
        if ankle[1] < self.ankle_h:  # free foot below the floor: lift it onto it
            return (ankle[0], self.ankle_h, ankle[2])
        return None
