"""Deterministic procedural full-body motion as SMPL poses.

A 40-second cycle blends four activities — walking in place, turning, reaching and
waving — with smooth weights, over idle breathing and head look-around.  The seed
changes phases, amplitudes and the activity order; the same (seed, t) always gives
the same pose.  Rotations are built as per-joint rotation vectors in each joint's
parent frame (SMPL rest: T-pose facing +z, left = +x, y up).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import quat, smpl

J = smpl.J
CYCLE_S = 40.0


def _bump(t: np.ndarray, centre: float, width: float) -> np.ndarray:
    """Smooth 0..1 window (raised cosine) of the cycle phase, periodic in CYCLE_S."""
    d = (t - centre + CYCLE_S / 2) % CYCLE_S - CYCLE_S / 2
    return np.where(np.abs(d) < width, 0.5 * (1 + np.cos(np.pi * d / width)), 0.0)


@dataclass(frozen=True)
class SyntheticMotion:
    seed: int = 0
    # drawn from the seed in __post_init__: per-channel phases and amplitudes, activity centres (s)
    _phase: np.ndarray = field(init=False, repr=False, compare=False)
    _amp: np.ndarray = field(init=False, repr=False, compare=False)
    _centres: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        rng = np.random.default_rng(self.seed)
        object.__setattr__(self, "_phase", rng.uniform(0, 2 * np.pi, size=8))
        object.__setattr__(self, "_amp", rng.uniform(0.8, 1.2, size=8))
        order = rng.permutation(4)
        object.__setattr__(self, "_centres", 5.0 + 10.0 * order)  # walk, turn, reach, wave

    def pose(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(root position (..., 3), local quaternions (..., 24, 4)) at time(s) t seconds."""
        t = np.asarray(t, dtype=np.float64)
        ph, amp, c = self._phase, self._amp, self._centres
        w_walk, w_turn = _bump(t % CYCLE_S, c[0], 7.0), _bump(t % CYCLE_S, c[1], 7.0)
        w_reach, w_wave = _bump(t % CYCLE_S, c[2], 7.0), _bump(t % CYCLE_S, c[3], 7.0)
        rv = np.zeros(t.shape + (24, 3))

        def add(joint: str, axis: int, angle: np.ndarray) -> None:
            rv[..., J[joint], axis] += angle

        # idle: breathing sway and looking around
        add("spine2", 0, 0.03 * np.sin(2 * np.pi * 0.25 * t + ph[0]))
        add("spine3", 2, 0.04 * np.sin(2 * np.pi * 0.11 * t + ph[1]))
        add("neck", 1, 0.25 * amp[2] * np.sin(2 * np.pi * 0.07 * t + ph[2]))
        add("head", 0, 0.12 * np.sin(2 * np.pi * 0.13 * t + ph[3]))
        # arms relaxed at the sides: shoulders rotate ~70 deg down about z
        down = np.deg2rad(70.0) * (1 - 0.6 * w_wave)
        add("left_shoulder", 2, -np.deg2rad(70.0) + 0 * t)
        add("right_shoulder", 2, down)
        add("left_elbow", 1, -np.deg2rad(15.0) + 0 * t)
        add("right_elbow", 1, np.deg2rad(15.0) + 0 * t)
        # walking in place: alternating hip flexion, knee bend on the lifted leg, arm swing
        f = 2 * np.pi * 0.9 * t + ph[4]
        s = np.sin(f)
        lift_l, lift_r = np.maximum(s, 0), np.maximum(-s, 0)
        hip_amp = np.deg2rad(35.0) * amp[4] * w_walk
        add("left_hip", 0, -hip_amp * lift_l)
        add("right_hip", 0, -hip_amp * lift_r)
        add("left_knee", 0, 1.8 * hip_amp * lift_l)
        add("right_knee", 0, 1.8 * hip_amp * lift_r)
        add("left_ankle", 0, -0.3 * hip_amp * lift_l)
        add("right_ankle", 0, -0.3 * hip_amp * lift_r)
        add("left_shoulder", 1, 0.4 * hip_amp * s)
        add("right_shoulder", 1, 0.4 * hip_amp * s)
        # reaching: both arms forward/up in turn, elbows extending
        r = 0.5 * (1 + np.sin(2 * np.pi * 0.3 * t + ph[5]))
        reach = np.deg2rad(80.0) * amp[5] * w_reach
        add("left_shoulder", 1, -reach * r)
        add("right_shoulder", 1, reach * (1 - r))
        add("left_shoulder", 2, np.deg2rad(40.0) * w_reach * r)
        add("right_shoulder", 2, -np.deg2rad(40.0) * w_reach * (1 - r))
        add("left_elbow", 1, np.deg2rad(15.0) * w_reach * r)
        add("right_elbow", 1, -np.deg2rad(15.0) * w_reach * (1 - r))
        # waving with the right hand: forearm up, oscillating
        wave = w_wave
        add("right_shoulder", 2, -np.deg2rad(60.0) * wave)
        add("right_elbow", 2, -np.deg2rad(80.0) * wave)
        add("right_elbow", 1, np.deg2rad(25.0) * wave * np.sin(2 * np.pi * 1.5 * t + ph[6]))
        add("right_wrist", 2, np.deg2rad(20.0) * wave * np.sin(2 * np.pi * 1.5 * t + ph[6] + 0.5))
        # turning: the whole body yaws; the user faces SteamVR forward (-z) on average
        yaw = np.pi + np.deg2rad(70.0) * amp[7] * w_turn * np.sin(2 * np.pi * 0.12 * t + ph[7])
        pelvis = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), yaw)
        local = quat.from_rotvec(rv)
        local[..., 0, :] = quat.mul(pelvis, local[..., 0, :])
        bob = 0.02 * w_walk * np.abs(s)
        root = np.stack((0.05 * np.sin(2 * np.pi * 0.05 * t + ph[0]), smpl.PELVIS_HEIGHT + bob - 0.005,
                         0.05 * np.cos(2 * np.pi * 0.05 * t + ph[1])), axis=-1)
        return root, quat.canonical(local)
