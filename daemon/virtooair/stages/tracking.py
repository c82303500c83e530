"""Tracking stage: ticks the configured source at ``source.rate_hz`` into the tracker ring."""
from __future__ import annotations

import time

from ..sources.base import TrackerSource
from .base import EXIT_FINISHED, Stage, StageConfigError, sleep_until


def make_source(cfg) -> TrackerSource:
    kind = cfg.source.kind
    if kind == "synthetic":
        from ..sources.driver_synthetic import SyntheticSource
        return SyntheticSource(seed=cfg.source.synthetic.seed, rate_hz=cfg.source.rate_hz,
                               ground_truth=cfg.source.synthetic.ground_truth)
    if kind == "openvr":
        from ..sources.driver_openvr import OpenVRSource, load_user_calibration
        cal, path = load_user_calibration(cfg)
        return OpenVRSource(rate_hz=cfg.source.rate_hz, trackers=cfg.source.openvr.trackers, calibration=cal,
                            calibration_path=path, live_calibration=cfg.calibration.live, user=cfg.daemon.user,
                            retry_max_s=cfg.source.openvr.retry_max_s)
    if kind == "replay":
        from ..sources.driver_replay import ReplaySource
        return ReplaySource.from_config(cfg)
    raise StageConfigError(f"source.kind {kind!r} is not available in this build")


class TrackingStage(Stage):
    name = "tracking"

    def run(self) -> int:
        source = make_source(self.cfg)
        source.open()
        out = self.ring("tracker")
        if getattr(source, "self_timed", False):  # a replay keeps the recording's own timing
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
        return EXIT_FINISHED if source.finished else 0
