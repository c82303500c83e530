"""The One-Euro filter (Casiez, Roussel, Vogel, CHI 2012) for a pose, on the sample clock.

An exponential low-pass whose cutoff rises with the filtered speed: ``min_cutoff_hz`` while
the pose is still (a tracker's jitter smoothed away), ``min_cutoff_hz + beta · speed`` while
it moves (the lag of an exponential filter, 1 / (2π · cutoff), falls as the speed rises, so
a moving joint is followed closely).  Position and rotation each have their own speed and
cutoff.  The state is immutable (``PoseFilter``, replaced every step) and runs on the
samples' own clock, so a replay filters bit for bit as the live run did; a gap longer than
``MAX_GAP_S`` (or time going backwards) starts afresh at the new pose rather than smoothing
across it.  The measured effect and the parameters' choice are in ``models/lower_body.md``
(trackers).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..core import scalar as S

MAX_GAP_S = 0.25
"""A step further apart than this restarts the filter at the new pose."""


@dataclass(frozen=True)
class Params:
    min_cutoff_hz: float = 1.0     # the cutoff of a still pose
    beta: float = 10.0             # + this many Hz per m/s of the filtered speed
    beta_rot: float = 2.0          # + this many Hz per rad/s of the filtered angular speed
    d_cutoff_hz: float = 1.0       # the low-pass of the speeds themselves

    def __post_init__(self) -> None:
        if not (self.min_cutoff_hz > 0 and self.d_cutoff_hz > 0 and self.beta >= 0 and self.beta_rot >= 0):
            raise ValueError(f"one-euro parameters must be positive cutoffs and non-negative betas: {self}")


@dataclass(frozen=True)
class PoseFilter:
    """The filtered pose after the sample at ``t_ns``, the sample itself (``raw_*``: the speeds
    are its differences, as in the reference implementation) and the filtered velocities (m/s,
    rad/s as a rotation vector; low-passed per axis, so a still pose's jitter averages out
    rather than adding up in a norm)."""
    t_ns: int
    pos: S.Vec
    rot: S.Quat
    raw_pos: S.Vec
    raw_rot: S.Quat
    vel: S.Vec = (0.0, 0.0, 0.0)
    ang_vel: S.Vec = (0.0, 0.0, 0.0)

    @property
    def speed(self) -> float:
        return S.norm(self.vel)

    @property
    def ang_speed(self) -> float:
        return S.norm(self.ang_vel)


def _alpha(cutoff_hz: float, dt: float) -> float:
    """Smoothing factor of an exponential low-pass at ``cutoff_hz`` for a step of ``dt`` s."""
    return 1.0 / (1.0 + 1.0 / (2.0 * math.pi * cutoff_hz * dt))


def step(prev: PoseFilter | None, t_ns: int, pos: S.Vec, rot: S.Quat, p: Params) -> PoseFilter:
    """The filter after the pose (``pos``, unit ``rot``) sampled at ``t_ns``."""
    if prev is None:
        return PoseFilter(t_ns, pos, rot, pos, rot)
    dt = (t_ns - prev.t_ns) * 1e-9
    if not 0.0 < dt <= MAX_GAP_S:
        return PoseFilter(t_ns, pos, rot, pos, rot)
    ad = _alpha(p.d_cutoff_hz, dt)
    vel = S.lerp(prev.vel, S.scale(S.sub(pos, prev.raw_pos), 1.0 / dt), ad)
    ang_vel = S.lerp(prev.ang_vel, S.scale(S.to_rotvec(S.mul(rot, S.conj(prev.raw_rot))), 1.0 / dt), ad)
    a = _alpha(p.min_cutoff_hz + p.beta * S.norm(vel), dt)
    ar = _alpha(p.min_cutoff_hz + p.beta_rot * S.norm(ang_vel), dt)
    return PoseFilter(t_ns, S.lerp(prev.pos, pos, a), S.normalize(S.slerp_q(prev.rot, rot, ar)), pos, rot,
                      vel, ang_vel)


def lag_s(p: Params, speed: float) -> float:
    """The steady lag (s) of the position filter at a constant ``speed`` (m/s): 1 / (2π · cutoff)."""
    return 1.0 / (2.0 * math.pi * (p.min_cutoff_hz + p.beta * speed))
