"""The chest's smoothing: the network's spine3, low-passed relative to where the head faces.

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
STATE = np.dtype([("chest", "<f8", (4,)), ("chest_t", "<i8"), ("chest_set", "<i4")])
"""The filter's state: the smoothed spine3 relative to the heading, its sample clock, 0 = none yet."""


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

    def smooth(self, s3r: S.Quat, hmd_rot: S.Quat, t_ns: int) -> S.Quat:
        """The shown spine3 (world) for the network's ``s3r`` at sample clock ``t_ns``, the
        headset's unit rotation ``hmd_rot``; updates the state.  The same sample again
        (``t_ns`` unchanged) gives the same chest; time going back or a gap starts afresh."""
        if self.tau_s <= 0.0:
            return s3r
        st = self.state
        hh = heading_scalar(hmd_rot)
        rel = S.normalize(S.mul(S.conj(hh), s3r))
        dt = int(t_ns) - int(st["chest_t"])
        if not st["chest_set"] or dt < 0 or dt > self.gap_ns:
            st["chest"] = rel
            st["chest_t"] = int(t_ns)
            st["chest_set"] = 1
            return s3r
        prev = S.quat(st["chest"])
        if dt == 0:
            return S.normalize(S.mul(hh, prev))
        if prev[0] * rel[0] + prev[1] * rel[1] + prev[2] * rel[2] + prev[3] * rel[3] < 0.0:
            rel = (-rel[0], -rel[1], -rel[2], -rel[3])
        a = 1.0 - math.exp(-float(dt) * 1e-9 / self.tau_s)
        f = S.normalize((prev[0] + a * (rel[0] - prev[0]), prev[1] + a * (rel[1] - prev[1]),
                         prev[2] + a * (rel[2] - prev[2]), prev[3] + a * (rel[3] - prev[3])))
        st["chest"] = f
        st["chest_t"] = int(t_ns)
        return S.normalize(S.mul(hh, f))
