"""Pre-warm: re-running a stage's work on the previous input just before the next
periodic input is due (``PrewarmTimer`` says when).

A stage that sleeps a whole sample period (11 ms at 90 Hz) finds its caches and branch
predictors cold, and the same Python work then takes much longer (figures in
daemon/CHANGELOG.md and README "Benchmarks").  Re-running the stage's work on the
previous input ``lead`` before the next one is due brings the real run back near warm
speed for a few percent of one core.
"""
from __future__ import annotations

import time


class PrewarmTimer:
    """When to pre-warm: ``lead_s`` before the next input of a periodic source."""

    def __init__(self, lead_s: float) -> None:
        self.lead_s = lead_s
        self.period = 0.0
        self.last_arrival = 0.0
        self.pending = False

    def arrived(self) -> None:
        """A real input came in (call once per input)."""
        now = time.monotonic()
        if self.last_arrival:
            dt = now - self.last_arrival
            if 0.002 < dt < 0.05:  # a periodic source; ignore pauses and bursts
                self.period = dt if self.period == 0 else 0.9 * self.period + 0.1 * dt
        self.last_arrival = now
        self.pending = self.lead_s > 0

    def timeout(self, default: float) -> float:
        """How long to wait for the next input before pre-warming."""
        if not self.pending or self.period == 0:
            return default
        return min(default, max(0.0, self.last_arrival + self.period - self.lead_s - time.monotonic()))

    def due(self) -> bool:
        """After a wait timed out: is it time to pre-warm (once per period)?"""
        if self.pending and self.period and time.monotonic() >= self.last_arrival + self.period - self.lead_s:
            self.pending = False
            return True
        return False
