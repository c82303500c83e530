"""Tracking stage: ticks the configured source at ``source.rate_hz`` into the tracker ring
(a ``TimedSource`` keeps its own timing instead, ``stages/timed.py``)."""
from __future__ import annotations

import time

from .. import exit_codes
from ..sources import registry
from ..sources.base import TimedSource, TrackerSource
from .base import Stage, StageConfigError, sleep_until


def make_source(cfg) -> TrackerSource:
    """The configured source, built by its registry entry."""
    try:
        entry = registry.of(cfg)
    except registry.UnknownSource as e:
        raise StageConfigError(str(e)) from None
    return entry.build(cfg)


class TrackingStage(Stage):
    name = "tracking"

    def run(self) -> int:
        source = make_source(self.cfg)
        source.open()
        out = self.ring("tracker")
        if isinstance(source, TimedSource):  # a replay keeps the recording's own timing
            from .timed import run_timed
            try:
                return run_timed(self, source, out)
            finally:
                source.close()
        period = int(1e9 / self.cfg.source.rate_hz)
        nxt = time.monotonic_ns()
        try:
            while not self.stopping and not source.finished:
                sleep_until(nxt)
                now = time.monotonic_ns()
                # Fell far behind (suspended, debugger): resynchronise instead of bursting.
                nxt = nxt + period if now - nxt < 5 * period else now + period
                rec = out.claim()
                if source.read(rec, now):
                    out.commit()
                    self.stats.inc("frames_out")
                    self.stats.observe("stage", (time.monotonic_ns() - int(rec["t_sample"])) * 1e-9)
                self.stats.heartbeat()
                # Work for later ticks runs a third of a period after this sample, when
                # downstream stages are done with it, so it never competes with them.
                sleep_until(now + period // 3)
                source.idle()
        finally:
            source.close()
        return exit_codes.FINISHED if source.finished else exit_codes.OK
