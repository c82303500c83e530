"""Interface of tracking sources (driver_synthetic, driver_openvr, driver_replay).

A source fills one TRACKER_SAMPLE record per tick; the tracking stage owns the timing
(ticks at ``source.rate_hz``) and the ring.  Sources that cannot deliver (SteamVR not
running, end of a recording) return False or set flags, they never raise for
conditions a user can fix while the daemon runs.
"""
from __future__ import annotations

import abc

import numpy as np


class TrackerSource(abc.ABC):
    name: str = "?"

    def open(self) -> None:
        """Acquire the device / file.  Called once before the first read."""

    @abc.abstractmethod
    def read(self, rec: np.ndarray, now_ns: int) -> bool:
        """Fill ``rec`` (a 0-d TRACKER_SAMPLE view) for the tick at ``now_ns``.
        Return False when there is no sample this tick (the record is discarded)."""

    def idle(self) -> None:
        """Called after each tick, off the latency path: prepare work for the next one."""

    def close(self) -> None:
        """Release the device / file."""

    @property
    def finished(self) -> bool:
        """True when a finite source (a recording) has nothing more to give."""
        return False
