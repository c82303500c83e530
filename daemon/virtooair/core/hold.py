"""The held pose: what is published when input stops or is unusable.

The last good pose is re-sent rather than nothing (clients keep a body, and the
stream's timing does not depend on an input stage restarting), flagged STALE_INPUT and
DEGRADED, every held joint marked HELD, its confidence decaying as
exp(-age / ``fusion.hold_decay_s``) so a client can fade it out.  Both holds use this:
the upper-body solver (a lost headset or controller) and the fusion stage (no input
at all).
"""
from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Final

import numpy as np

from ..protocol.v1 import Flag, JointSource

if TYPE_CHECKING:
    from ..fusion.compose import ComposedPose

HELD_FLAGS: Final[int] = int(Flag.STALE_INPUT | Flag.DEGRADED)
_HELD: Final[int] = int(JointSource.HELD)


def held_confidence(age_ns: int, decay_s: float) -> float:
    """Factor on a held joint's confidence after ``age_ns`` (1 when fresh)."""
    return math.exp(-max(0, age_ns) * 1e-9 / decay_s)


def hold_record(out: np.ndarray, last: np.ndarray, t_sample: int, flags: int, last_t: int,
                decay_s: float) -> None:
    """``out`` (a POSE record) = ``last`` held at ``t_sample``: the joints ``last`` set
    become HELD with decayed confidence; ``flags`` (the new sample's) get HELD_FLAGS."""
    out[...] = last
    # The frame is this sample's (latency is measured from it); STALE_INPUT says the body is old.
    out["t_sample"] = t_sample
    v = out["valid"].astype(bool)
    out["src"][v] = _HELD
    out["conf"][v] = last["conf"][v] * held_confidence(t_sample - last_t, decay_s)
    out["flags"] = int(flags) | HELD_FLAGS


class HeldPose:
    """The last published pose, re-sent with decaying confidence when input stops."""

    def __init__(self, decay_s: float) -> None:
        self.decay_s = decay_s
        self.last: ComposedPose | None = None

    def frame(self, now_ns: int) -> ComposedPose:
        """The held frame at ``now_ns`` (only once a pose was published)."""
        p = self.last
        if p is None:
            raise RuntimeError("nothing to hold before the first pose")
        k = held_confidence(now_ns - p.t_sample, self.decay_s)
        return dataclasses.replace(p, conf=p.conf * k, src=np.full_like(p.src, _HELD),
                                   flags=int(p.flags) | HELD_FLAGS)
