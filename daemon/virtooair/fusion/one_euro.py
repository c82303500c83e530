"""One-Euro filters (Casiez, Roussel, Vogel, CHI 2012) for positions and quaternions.

A low-pass whose cutoff rises with speed: steady joints stop jittering, fast motion
keeps little lag.  Added latency of a first-order low-pass at cutoff f is about
1 / (2 pi f): with the defaults (min_cutoff 1.5 Hz, beta 0.5 rad^-1) about 106 ms for
a joint at rest, falling below 25 ms once it moves faster than ~10 rad/s.  The camera
joints get this filter; headset/controller-driven joints are never filtered.
"""
from __future__ import annotations

import math

import numpy as np

from ..core import quat


def _alpha(cutoff: np.ndarray | float, dt: float) -> np.ndarray | float:
    tau = 1.0 / (2.0 * math.pi * np.maximum(cutoff, 1e-6))
    return 1.0 / (1.0 + tau / dt)


def lag_seconds(min_cutoff: float, beta: float, speed: float) -> float:
    """Approximate added latency at a given speed (units of the signal per second)."""
    return 1.0 / (2.0 * math.pi * (min_cutoff + beta * speed))


class OneEuro:
    """Vector One-Euro filter over arrays of shape (..., D); speed = |d/dt| over D."""

    def __init__(self, min_cutoff: float = 1.5, beta: float = 0.5, d_cutoff: float = 1.0) -> None:
        self.min_cutoff, self.beta, self.d_cutoff = min_cutoff, beta, d_cutoff
        self._x: np.ndarray | None = None
        self._dx: np.ndarray | None = None
        self._t: float | None = None

    def reset(self) -> None:
        self._x = self._dx = self._t = None

    def __call__(self, x: np.ndarray, t: float) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if self._x is None or self._t is None or t <= self._t:
            self._x, self._dx, self._t = x.copy(), np.zeros_like(x), t
            return x.copy()
        dt = t - self._t
        dx = (x - self._x) / dt
        a_d = _alpha(self.d_cutoff, dt)
        self._dx = a_d * dx + (1 - a_d) * self._dx
        speed = np.linalg.norm(self._dx, axis=-1, keepdims=True)
        a = _alpha(self.min_cutoff + self.beta * speed, dt)
        self._x = a * x + (1 - a) * self._x
        self._t = t
        return self._x.copy()


class QuatOneEuro:
    """One-Euro on unit quaternions (..., 4): speed is angular velocity (rad/s), the
    blend is a slerp, so the output stays a unit rotation on the input's hemisphere."""

    def __init__(self, min_cutoff: float = 1.5, beta: float = 0.5, d_cutoff: float = 1.0) -> None:
        self.min_cutoff, self.beta, self.d_cutoff = min_cutoff, beta, d_cutoff
        self._q: np.ndarray | None = None
        self._w: np.ndarray | None = None
        self._t: float | None = None

    def reset(self) -> None:
        self._q = self._w = self._t = None

    def __call__(self, q: np.ndarray, t: float) -> np.ndarray:
        q = quat.normalize(q)
        if self._q is None or self._t is None or t <= self._t:
            self._q, self._w, self._t = q.copy(), np.zeros(q.shape[:-1]), t
            return q.copy()
        dt = t - self._t
        rate = quat.geodesic_angle(self._q, q) / dt
        a_d = _alpha(self.d_cutoff, dt)
        self._w = a_d * rate + (1 - a_d) * self._w
        a = _alpha(self.min_cutoff + self.beta * self._w, dt)
        self._q = quat.slerp(self._q, q, a)
        self._t = t
        return self._q.copy()
