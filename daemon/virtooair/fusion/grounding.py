"""Keep the feet on the floor: contact detection with hysteresis, foot locking (no
sliding while planted), and two-bone leg IK (hip-knee-ankle) so a planted foot stays
on its lock point and no foot goes through the floor.

Works on a full SMPL pose: forward kinematics gives global joints, the legs' global
rotations are changed in place (thigh and shin swing in the knee's current bend
plane, so the knee never flips), and local rotations are recomputed.  The floor is
the plane y = ``floor_y`` of the standing universe.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import fk, quat, smpl

J = smpl.J
_REST = fk.rest_positions()
ANKLE_REST_HEIGHT = float(_REST[J["left_ankle"], 1] + smpl.PELVIS_HEIGHT)
TOE_REST_HEIGHT = float(_REST[J["left_foot"], 1] + smpl.PELVIS_HEIGHT)
SIDES = ("left", "right")
_LEGS = tuple(J[f"{s}_{n}"] for s in SIDES for n in ("hip", "knee", "ankle", "foot"))
_LEG_IDX = np.array(_LEGS)
_LEG_PARENTS = np.array([smpl.PARENTS[j] for j in _LEGS])


@dataclass
class ContactParams:
    enter_height: float = 0.03   # ankle within this of its standing height ...
    enter_speed: float = 0.35    # ... and slower than this (m/s, horizontal) -> planted
    exit_height: float = 0.07    # the tracked ankle rises this much -> lifted
    exit_drift: float = 0.15     # or moves this far from the lock (a step) -> re-plant


@dataclass
class _Foot:
    planted: bool = False
    lock: np.ndarray = field(default_factory=lambda: np.zeros(3))
    last_xz: np.ndarray | None = None
    last_t: float | None = None


def two_bone(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray,
             forward: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """New knee and ankle positions with the ankle on ``target`` if reachable, the knee
    staying on its side of the hip-target line (``forward`` when the leg is straight).
    Returns (knee', ankle', reached)."""
    a = np.linalg.norm(knee - hip)
    b = np.linalg.norm(ankle - knee)
    d_vec = target - hip
    d = float(np.linalg.norm(d_vec))
    u = d_vec / d if d > 1e-9 else np.array([0.0, -1.0, 0.0])
    reached = abs(a - b) + 1e-6 <= d <= a + b - 1e-6
    d = float(np.clip(d, abs(a - b) + 1e-6, a + b - 1e-6))
    side = (knee - hip) - np.dot(knee - hip, u) * u
    if np.linalg.norm(side) < 1e-4:  # straight leg: bend toward the front
        side = forward - np.dot(forward, u) * u
    v = side / max(np.linalg.norm(side), 1e-12)
    cos_a = np.clip((a * a + d * d - b * b) / (2 * a * d), -1.0, 1.0)
    knee_new = hip + a * (cos_a * u + np.sqrt(1 - cos_a * cos_a) * v)
    return knee_new, hip + d * u, reached


class Grounding:
    def __init__(self, floor_y: float = 0.0, params: ContactParams | None = None,
                 offsets: np.ndarray = smpl.DEFAULT_OFFSETS) -> None:
        self.floor_y = floor_y
        self.p = params or ContactParams()
        self.offsets = offsets
        self.feet = {s: _Foot() for s in SIDES}
        self.ankle_h = floor_y + ANKLE_REST_HEIGHT

    def reset(self) -> None:
        self.feet = {s: _Foot() for s in SIDES}

    def __call__(self, root: np.ndarray, local: np.ndarray, t: float) -> tuple[np.ndarray, dict[str, bool]]:
        """Grounded local rotations (24, 4) and which feet are planted."""
        local = quat.normalize(np.array(local, dtype=np.float64, copy=True))
        gpos, grot = fk.forward_kinematics(root, local, self.offsets, joints=_LEGS)
        forward = quat.rotate(grot[J["pelvis"]], np.array([0.0, 0.0, 1.0]))
        planted = {}
        for s in SIDES:
            hip, knee, ankle = J[f"{s}_hip"], J[f"{s}_knee"], J[f"{s}_ankle"]
            target = self._target(self.feet[s], gpos[ankle], t)
            planted[s] = self.feet[s].planted
            if target is None:
                continue
            k_new, a_new, _ = two_bone(gpos[hip], gpos[knee], gpos[ankle], target, forward)
            ankle_global = grot[ankle]
            if planted[s]:
                # planted: sole flat, heading kept
                _, ankle_global = quat.swing_twist(ankle_global, np.array([0.0, 1.0, 0.0]))
            d_hip = quat.from_two_vectors(gpos[knee] - gpos[hip], k_new - gpos[hip])
            grot[hip] = quat.mul(d_hip, grot[hip])
            shin_old = quat.rotate(d_hip, gpos[ankle] - gpos[knee])
            d_knee = quat.from_two_vectors(shin_old, a_new - k_new)
            grot[knee] = quat.mul(quat.mul(d_knee, d_hip), grot[knee])
            grot[ankle] = ankle_global
            # the toe joint keeps its local rotation; everything below is re-derived
            for j in (J[f"{s}_foot"],):
                grot[j] = quat.mul(grot[ankle], local[j])
        out = local.copy()
        # only the legs changed: re-derive their local rotations
        out[_LEG_IDX] = quat.mul(quat.conj(grot[_LEG_PARENTS]), grot[_LEG_IDX])
        return quat.canonical(out), planted

    def _target(self, f: _Foot, ankle: np.ndarray, t: float) -> np.ndarray | None:
        """Where the ankle must be, or None when it is free (in the air, above the floor)."""
        speed = 0.0
        if f.last_xz is not None and f.last_t is not None and t > f.last_t:
            speed = float(np.linalg.norm(ankle[[0, 2]] - f.last_xz) / (t - f.last_t))
        f.last_xz, f.last_t = ankle[[0, 2]].copy(), t
        height = ankle[1] - self.ankle_h
        if f.planted:
            drift = float(np.linalg.norm(ankle[[0, 2]] - f.lock[[0, 2]]))
            if height > self.p.exit_height:
                f.planted = False
            elif drift > self.p.exit_drift:
                f.lock = np.array([ankle[0], self.ankle_h, ankle[2]])  # a step: plant anew
        elif height < self.p.enter_height and speed < self.p.enter_speed:
            f.planted = True
            f.lock = np.array([ankle[0], self.ankle_h, ankle[2]])
        if f.planted:
            return f.lock.copy()
        if ankle[1] < self.ankle_h:  # free foot below the floor: lift it onto it
            return np.array([ankle[0], self.ankle_h, ankle[2]])
        return None
