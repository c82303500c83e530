"""Replay source: the tracker samples of a session file (proto/session_v1.md), fed into
the tracking stage with the recording's own timing.

Sample i is due at ``t0 + (t_i - t_0) / speed`` on this host's monotonic clock; it is
published with ``t_sample`` = the moment it is injected (so every latency the pipeline
measures is this run's own), its recorded ``source_seq``, the REPLAY flag and ``t_clock``
= its recorded time (later laps continue that clock): the fusion's time-dependent filters
run on ``t_clock``, so two replays of a devices-only session publish the same bits at any
speed and load.  Speed 0
means "as fast as the stages go": the stage then injects a sample only after the
previous one was published (``stages/timed.py``), so nothing is dropped.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from ..protocol.v1 import Flag
from ..session import Session, SessionError, load
from .base import TrackerSource

DEMO = "demo"


def demo_path() -> Path:
    """The embedded demo session (package data, made by `virtooair record`, see data/README.md)."""
    return Path(str(resources.files("virtooair") / "data" / "demo_session.vts"))


def resolve(file: str) -> Path:
    return demo_path() if file == DEMO else Path(file).expanduser()


class ReplaySource(TrackerSource):
    name = "replay"

    def __init__(self, session: Session, speed: float = 1.0, loop: bool = False) -> None:
        if len(session.samples) == 0:
            raise SessionError(f"{session.path}: no tracker samples to replay")
        self.session = session
        self.samples = session.samples
        self.speed = float(speed)
        self.loop = loop
        t = self.samples["t_sample"].astype(np.int64)
        self._t_first = int(t[0])
        self._rel = t - t[0]
        # A loop restarts one median sample period after the last sample.
        gaps = np.diff(self._rel)
        self._cycle = int(self._rel[-1] + (np.median(gaps) if gaps.size else 11_111_111))
        self._i = 0
        self._lap = 0
        self._t0 = 0
        self.camera_times = np.array(sorted(t for t, _ in session.camera), dtype=np.int64)

    @classmethod
    def from_config(cls, cfg) -> ReplaySource:
        from ..stages.base import StageConfigError
        r = cfg.source.replay
        try:
            return cls(load(resolve(r.file)), r.speed, r.loop)
        except SessionError as e:
            raise StageConfigError(f"source.replay.file: {e}") from None

    @classmethod
    def session_metadata(cls, cfg) -> dict:
        return {"replayed_from": Path(cfg.source.replay.file).name}

    @property
    def lossless(self) -> bool:
        return self.speed == 0

    @property
    def injected(self) -> int:
        return self._lap * len(self.samples) + self._i

    def camera_frames_due(self) -> int:
        """Camera frames recorded up to the last injected sample, over all laps."""
        if self._i == 0 and self._lap == 0:
            return 0
        if self._i == 0:  # just wrapped: the whole previous lap
            return self._lap * len(self.camera_times)
        t_last = int(self.samples["t_sample"][self._i - 1])  # recorded time (read() stamps only the copy)
        return self._lap * len(self.camera_times) + int(np.searchsorted(self.camera_times, t_last, side="right"))

    def start(self, t0_ns: int) -> None:
        self._t0 = t0_ns

    def due_ns(self) -> int | None:
        """When the next sample is due (monotonic ns); None when the replay is over."""
        if self._i >= len(self.samples):
            if not self.loop:
                return None
            self._i, self._lap = 0, self._lap + 1
        if self.lossless:
            return 0
        return self._t0 + int((self._lap * self._cycle + int(self._rel[self._i])) / self.speed)

    def read(self, rec: np.ndarray, now_ns: int) -> bool:
        rec[...] = self.samples[self._i]
        rec["t_sample"] = now_ns
        rec["t_clock"] = max(1, self._t_first + self._lap * self._cycle + int(self._rel[self._i]))
        rec["flags"] = int(rec["flags"]) | int(Flag.REPLAY)
        self._i += 1
        return True

    @property
    def finished(self) -> bool:
        return not self.loop and self._i >= len(self.samples)
