"""Interface of tracking sources (driver_synthetic, driver_openvr, driver_replay;
registered by kind in ``registry``).

A source fills one TRACKER_SAMPLE record per tick; the tracking stage owns the timing
(ticks at ``source.rate_hz``) and the ring — except for a ``TimedSource`` (a replay),
which says itself when each sample is due.  Sources that cannot deliver (SteamVR not
running, end of a recording) return False or set flags, they never raise for
conditions a user can fix while the daemon runs.
"""
from __future__ import annotations

import abc
from typing import Any, Protocol, runtime_checkable

import numpy as np


class TrackerSource(abc.ABC):
    name: str = "?"

    @classmethod
    def from_config(cls, cfg: Any) -> TrackerSource:
        """The source for this configuration (the registry builds sources with it);
        a configuration it cannot use raises ``StageConfigError``."""
        return cls()

    @classmethod
    def session_metadata(cls, cfg: Any) -> dict[str, Any]:
        """What a recording made with this source stores about it (``devices`` entries
        are merged into the session's device list)."""
        return {}

    def open(self) -> None:  # noqa: B027 (an optional hook: a source that needs none inherits the no-op)
        """Acquire the device / file.  Called once before the first read."""

    @abc.abstractmethod
    def read(self, rec: np.ndarray, now_ns: int) -> bool:
        """Fill ``rec`` (a 0-d TRACKER_SAMPLE view) for the tick at ``now_ns``.
        Return False when there is no sample this tick (the record is discarded)."""

    def idle(self) -> None:  # noqa: B027 (an optional hook: a source that needs none inherits the no-op)
        """Called after each tick, off the latency path: prepare work for the next one."""

    def close(self) -> None:  # noqa: B027 (an optional hook: a source that needs none inherits the no-op)
        """Release the device / file."""

    @property
    def finished(self) -> bool:
        """True when a finite source (a recording) has nothing more to give."""
        return False


@runtime_checkable
class TimedSource(Protocol):
    """A source that keeps its own timing (a replay keeps the recording's): the tracking
    stage asks it when each sample is due instead of ticking at ``source.rate_hz``
    (``stages/timed.py``)."""

    @property
    def lossless(self) -> bool:
        """Every sample must reach every stage: inject the next one only when the
        stages downstream are done with the previous one (as fast as they go)."""

    def start(self, t0_ns: int) -> None:
        """The monotonic time the first sample is due at."""

    def due_ns(self) -> int | None:
        """When the next sample is due (monotonic ns); None when there is none left."""

    def camera_frames_due(self) -> int:
        """Recorded camera frames that come before the last injected sample (lossless
        replays with camera frames wait until the camera stages are done with them)."""

    def read(self, rec: np.ndarray, now_ns: int) -> bool:
        """As ``TrackerSource.read``."""
