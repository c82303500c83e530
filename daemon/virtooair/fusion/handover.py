"""Handing over a step instead of showing it at once: when a new camera estimate arrives, what
it changes in a shown value (the learned legs' output, the camera pelvis's hip offset) becomes
an offset that fades out by a smoothstep over ``span_s`` of sample time.  Each step has its own
fade, so one that arrives while the last is still fading does not slow it: every step is
shown in full ``span_s`` after it arrived, and what the devices drive between arrivals is not
delayed at all.  (The camera's 30 Hz steps were most of the legs' jitter with the camera.)

A handover is a tuple of ``Step`` (replaced, never changed, so fusion states copy it as is).
"""
from __future__ import annotations

from typing import Generic, NamedTuple, TypeVar

P = TypeVar("P")
SPAN_S = 0.075
"""How long a step is handed over, for the learned legs and the camera pelvis alike (chosen on
the validation people by `eval legs`' user score: ``models/lower_body.md``, "Round 4")."""


class Step(NamedTuple, Generic[P]):
    t_ns: int         # sample time the step arrived
    offset: P         # what is still shown of the old value at that time (old - new, in the value's terms)


def fade(step_t_ns: int, t_ns: int, span_s: float) -> float:
    """Share of a step's offset still shown at ``t_ns``: 1 on arrival, smoothstep down to 0 at
    ``span_s`` after it."""
    u = (t_ns - step_t_ns) * 1e-9 / span_s if span_s > 0 else 1.0
    if u <= 0.0:
        return 1.0
    if u >= 1.0:
        return 0.0
    return 1.0 - u * u * (3.0 - 2.0 * u)


def live(steps: tuple[Step[P], ...], t_ns: int, span_s: float) -> tuple[tuple[Step[P], ...], list[tuple[float, P]]]:
    """(the steps still fading at ``t_ns``, their (share shown, offset) newest first)."""
    faded = [(k, s) for s in steps if (k := fade(s.t_ns, t_ns, span_s)) > 0.0]
    return tuple(s for _, s in faded), [(k, s.offset) for k, s in reversed(faded)]
