"""The chest's smoothing: the network's spine3, low-passed relative to where the head faces,
and its neck, which places spine3 below the head.

The frame-by-frame network's spine3 wobbles from one sample to the next (ReLU kinks in
a 10-input regression); the pelvis and the legs hang from it, so its wobble was the
torso's and most of the whole body's jitter (per-joint split in ``models/lower_body.md``).
The rotation is smoothed *relative to the headset's heading* (``features.heading_scalar``)
and turned back by the current heading: turning on the spot, the chest turns with the
head at once; only how it leans and twists relative to the head is low-passed — the part
that moves slowly in people and quickly in the network.  An exponential low-pass on the
recorded sample clock (``shm.layouts.sample_clock``: two replays stay bit-identical however
the host schedules them), τ ``TAU_S``; the floor limit
(``assemble.limit_spine3``) and CCD act on the smoothed chest, so the hands stay on the
controllers and the body on the floor.  Measurements and the sweep: ``models/ik_upper.md``.

The state (``STATE`` fields) lives in the compiled kernel's work struct when there is one
(``csrc/upper.c`` ``smooth_chest`` is the same step), so the Python and compiled paths
continue each other's filter.
"""
from __future__ import annotations

import math

import numpy as np

from ..core import scalar as S
from .features import heading_scalar

TAU_S = 0.16
"""Time constant (s) of the shipped smoothing (``upper_body.chest_smoothing_ms``)."""
GAP_S = 0.25
"""A pause in the samples longer than this (a lost headset, a replay seek) starts afresh."""
STATE = np.dtype([("chest", "<f8", (4,)), ("neck", "<f8", (4,)), ("chest_t", "<i8"), ("chest_set", "<i4")])
"""The filter's state: the smoothed spine3 relative to the heading and the smoothed neck (local),
their sample clock, 0 = none yet."""


class Chest:
    """One solver's chest smoothing; ``state`` is a record with ``STATE``'s fields (the
    kernel's work struct, or its own)."""

    def __init__(self, tau_s: float = TAU_S, state: np.ndarray | None = None) -> None:
        if not (tau_s >= 0.0 and math.isfinite(tau_s)):
            raise ValueError(f"chest smoothing time constant must be ≥ 0 s, got {tau_s!r}")
        self.tau_s = tau_s
        self.gap_ns = int(round(GAP_S * 1e9))
        self.state = state if state is not None else np.zeros((), STATE)

    def reset(self) -> None:
        self.state["chest_set"] = 0

    def smooth(self, s3r: S.Quat, neck: S.Quat, hmd_rot: S.Quat, t_ns: int) -> tuple[S.Quat, S.Quat]:
        """(the shown spine3 (world), the shown neck (local)) for the network's ``s3r`` and ``neck``
        at sample clock ``t_ns``, the headset's unit rotation ``hmd_rot``; updates the state.  The
        neck is low-passed as it is (it is relative to spine3 already): spine3 hangs below the
        head by it, so its wobble moved the torso and everything below (``models/ik_upper.md``).
        The same sample again (``t_ns`` unchanged) gives the same result; time going back or a
        gap starts afresh."""
        if self.tau_s <= 0.0:
            return s3r, neck
        st = self.state
        hh = heading_scalar(hmd_rot)
        rel = S.normalize(S.mul(S.conj(hh), s3r))
        neck = S.normalize(neck)
        dt = int(t_ns) - int(st["chest_t"])
        if not st["chest_set"] or dt < 0 or dt > self.gap_ns:
            st["chest"] = rel
            st["neck"] = neck
            st["chest_t"] = int(t_ns)
            st["chest_set"] = 1
            return s3r, neck
        prev, prev_neck = S.quat(st["chest"]), S.quat(st["neck"])
        if dt == 0:
            return S.normalize(S.mul(hh, prev)), prev_neck
        a = 1.0 - math.exp(-float(dt) * 1e-9 / self.tau_s)
        f, n = _nlerp(prev, rel, a), _nlerp(prev_neck, neck, a)
        st["chest"] = f
        st["neck"] = n
        st["chest_t"] = int(t_ns)
        return S.normalize(S.mul(hh, f)), n


def _nlerp(prev: S.Quat, q: S.Quat, a: float) -> S.Quat:
    """One low-pass step from ``prev`` toward ``q`` (the nearer sign), normalised."""
    if prev[0] * q[0] + prev[1] * q[1] + prev[2] * q[2] + prev[3] * q[3] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return S.normalize((prev[0] + a * (q[0] - prev[0]), prev[1] + a * (q[1] - prev[1]),
                        prev[2] + a * (q[2] - prev[2]), prev[3] + a * (q[3] - prev[3])))
