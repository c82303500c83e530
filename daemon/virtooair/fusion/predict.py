"""Latency-compensating smoother for the camera joints: an alpha-beta filter on SO(3).

A camera estimate shows the body ~40 ms before the tracker sample it is fused with
(exposure, transfer, inference).  Per joint the filter keeps a rotation and an angular
velocity; each new estimate corrects both by its residual (``alpha`` for the rotation,
``beta`` for the velocity), and a query at a later time extrapolates at that velocity,
at most ``horizon_s`` ahead.  Why this and not a low-pass: a low-pass adds lag on top
of the camera's, while an alpha-beta filter follows constant-velocity motion without
steady-state lag and still averages noise.  The defaults (alpha 0.6, beta 0.02; a still
joint's noise variance falls to 43 %, ``variance_ratio``) were chosen on the CMU
*training* subjects with the legs evaluation (`models/legs.md`): there, a larger
velocity gain extrapolates the landmark noise more than the motion, so the filter is
mostly a lag-free smoother and the camera's latency remains (≈ 10 mm of knee error).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..core import quat
from ..native import fusion as fusion_native


def variance_ratio(alpha: float, beta: float) -> float:
    """Steady-state output / input noise variance of an alpha-beta filter (Kalata 1984)."""
    return (2 * alpha**2 + 2 * beta - 3 * alpha * beta) / (alpha * (4 - 2 * alpha - beta))


@dataclass
class PredictorState:
    q: np.ndarray | None = None      # filtered rotations (..., 4)
    w: np.ndarray | None = None      # angular velocities (..., 3), rad/s
    t: float = 0.0                   # capture time of the last estimate (s)

    def copy(self) -> PredictorState:
        return dataclasses.replace(self)   # the arrays are replaced, never changed in place


class RotationPredictor:
    """Per-joint rotation + angular velocity (..., 4) / (..., 3); world-side velocity,
    i.e. q(t + h) = exp(omega h) q(t)."""

    def __init__(self, alpha: float = 0.6, beta: float = 0.02, horizon_s: float = 0.1,
                 max_gap_s: float = 0.3, native=None) -> None:
        """``native``: the compiled library (``virtooair.native.load``) for the legs' (8, 4)
        rotations, None: numpy."""
        self.alpha, self.beta, self.horizon_s, self.max_gap_s = alpha, beta, horizon_s, max_gap_s
        self.state = PredictorState()
        self._native = None if native is None else fusion_native.Predict(native)

    def reset(self) -> None:
        self.state.q = self.state.w = None

    def add(self, t_ns: int, q: np.ndarray) -> None:
        """One estimate captured at ``t_ns``; older or equal times are ignored, and a gap
        longer than ``max_gap_s`` restarts the filter (no velocity across a loss)."""
        s = self.state
        t = t_ns * 1e-9
        raw = np.asarray(q, dtype=np.float64)
        if s.q is not None and t <= s.t:
            return
        if s.q is None or s.w is None or t - s.t > self.max_gap_s or s.q.shape != raw.shape:
            s.q, s.w, s.t = quat.normalize(raw), np.zeros(raw.shape[:-1] + (3,)), t
            return
        dt = t - s.t
        if self._native is not None and raw.shape == self._native.q.shape:
            s.q, s.w = self._native.update(raw, s.q, s.w, dt, self.alpha, self.beta)
            s.t = t
            return
        q = quat.normalize(raw)
        pred = quat.mul(quat.from_rotvec(s.w * dt), s.q)
        r = quat.to_rotvec(quat.canonical(quat.mul(q, quat.conj(pred))))
        s.q = quat.normalize(quat.mul(quat.from_rotvec(self.alpha * r), pred))
        s.w = s.w + (self.beta / dt) * r
        s.t = t

    def at(self, t_ns: int) -> np.ndarray | None:
        """The rotations predicted for time ``t_ns`` (None before the first estimate)."""
        s = self.state
        if s.q is None or s.w is None:
            return None
        h = min(max(t_ns * 1e-9 - s.t, 0.0), self.horizon_s)
        if self._native is not None and s.q.shape == self._native.q.shape and s.w.shape == self._native.w.shape:
            return self._native.at(s.q, s.w, h)
        return quat.normalize(quat.mul(quat.from_rotvec(s.w * h), s.q))
