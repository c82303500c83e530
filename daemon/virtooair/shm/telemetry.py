"""Per-stage counters and latency histograms in one shared-memory table.

Each stage process writes only its own row (single writer per field group: the
supervisor writes pid/state/restarts, the stage the counters), so no locks are needed;
the supervisor's /metrics collector reads all rows.  Histograms use fixed buckets so a
restarted stage can keep accumulating into the same row.
"""
from __future__ import annotations

import enum
import time
from multiprocessing import shared_memory
from typing import Final

import numpy as np

from .layouts import LegsState
from .ring import open_segment, unlink_segment

BUCKETS: Final[tuple[float, ...]] = (
    # fine where the targets are (1 ms publish, 25 ms camera): a quantile interpolated
    # inside a 10 ms bucket says little about a 25 ms target
    10e-6, 20e-6, 50e-6, 100e-6, 200e-6, 300e-6, 400e-6, 500e-6, 600e-6, 700e-6, 800e-6, 900e-6, 1e-3,
    1.25e-3, 1.5e-3, 2e-3, 2.5e-3, 3e-3, 4e-3, 5e-3, 7.5e-3, 10e-3, 12.5e-3, 15e-3, 17.5e-3, 20e-3,
    22.5e-3, 25e-3, 27.5e-3, 30e-3, 32.5e-3, 35e-3, 40e-3, 45e-3, 50e-3, 75e-3, 0.1, 0.25, 1.0,
)
_EDGES: Final[np.ndarray] = np.array(BUCKETS)
HISTOGRAMS: Final[tuple[str, ...]] = ("stage", "publish", "camera", "spare")
"""stage: input sample -> this stage's output; publish: sensor sample -> ZeroMQ send;
camera: camera frame capture -> legs published."""
MAX_STAGES: Final[int] = 16
COUNTERS: Final[tuple[str, ...]] = ("frames_in", "frames_out", "overruns", "errors", "published", "dropped",
                                    "frames_bad", "person_missing", "held", "messages", "send_errors",
                                    "budget_down", "budget_up")
STATUS_NAMES: Final[dict[str, tuple[str, ...]]] = {
    # stage -> names of its ``status`` values (exported as virtooair_stage_status{stage,status})
    "camera": ("closed", "streaming", "reconnecting", "ended", "failed"),
    "legs": tuple(s.label for s in LegsState),    # ok, no_person, lost, black, ... (value = index)
}


def status_names(stage: str) -> tuple[str, ...] | None:
    """STATUS_NAMES of a stage row; camera i's stages (camera1, legs1, ...) share camera's / legs'."""
    kind = stage.rstrip("0123456789")
    return STATUS_NAMES.get(stage) or (STATUS_NAMES.get(kind) if kind != stage else None)


class State(enum.IntEnum):
    STOPPED = 0
    STARTING = 1
    RUNNING = 2
    RESTARTING = 3
    FAILED = 4


ROW: Final[np.dtype] = np.dtype([
    ("name", "S24"),
    ("pid", "<u4"),
    ("state", "u1"),
    ("restarts", "<u4"),
    ("status", "u1"),
    ("heartbeat_ns", "<i8"),
    ("last_send_ns", "<i8"),        # output stages: when a datagram last went out (0 = never)
    ("counters", "<u8", (len(COUNTERS),)),
    ("hist_buckets", "<u8", (len(HISTOGRAMS), len(BUCKETS) + 1)),
    ("hist_sum", "<f8", (len(HISTOGRAMS),)),
    ("hist_count", "<u8", (len(HISTOGRAMS),)),
    # a legs stage's row: how the fusion stage used that camera's view (written by fusion only)
    ("view_weight", "<f4"),         # its share of the combined legs, last combination (0..1)
    ("view_dropped", "<u8"),        # estimates dropped: disagreeing with the other views and the body
    ("view_rejected", "<u8"),       # estimates rejected: upper-body misfit (another person, a moved camera)
    ("budget_rung", "u1"),          # a legs stage's frame budget: index into camera_legs.adapt.ladder_for (0 = best)
], align=True)


class Telemetry:
    def __init__(self, shm: shared_memory.SharedMemory, owner: bool) -> None:
        self._shm = shm
        self.owner = owner
        self.rows = np.ndarray((MAX_STAGES,), dtype=ROW, buffer=shm.buf)

    @classmethod
    def create(cls, name: str, stages: list[str]) -> Telemetry:
        if len(stages) > MAX_STAGES:
            raise ValueError(f"at most {MAX_STAGES} stages")
        shm = open_segment(name, create=True, size=ROW.itemsize * MAX_STAGES)
        t = cls(shm, owner=True)
        t.rows[...] = np.zeros((), ROW)
        for i, s in enumerate(stages):
            t.rows[i]["name"] = s.encode()
        return t

    @classmethod
    def attach(cls, name: str) -> Telemetry:
        shm = open_segment(name, create=False)
        return cls(shm, owner=False)

    def index(self, stage: str) -> int:
        names = [bytes(n).decode() for n in self.rows["name"]]
        try:
            return names.index(stage)
        except ValueError:
            raise KeyError(f"stage {stage!r} has no telemetry row") from None

    def stage(self, stage: str) -> StageStats:
        return StageStats(self, self.index(stage))

    def names(self) -> list[str]:
        return [bytes(n).decode() for n in self.rows["name"] if bytes(n)]

    def close(self) -> None:
        self.__dict__.pop("rows", None)
        try:
            self._shm.close()
        except BufferError:
            pass

    def unlink(self) -> None:
        unlink_segment(self._shm.name)


class StageStats:
    """A stage's view of its own row."""

    def __init__(self, tel: Telemetry, i: int) -> None:
        self._row = tel.rows[i: i + 1].reshape(())
        self._counters = self._row["counters"]
        self._buckets = self._row["hist_buckets"]
        self._sum = self._row["hist_sum"]
        self._count = self._row["hist_count"]

    def inc(self, counter: str, n: int = 1) -> None:
        self._counters[COUNTERS.index(counter)] += n

    def set(self, counter: str, value: int) -> None:
        """For counters whose truth lives elsewhere (e.g. ZeroMQ drops)."""
        self._counters[COUNTERS.index(counter)] = value

    def observe(self, hist: str, seconds: float) -> None:
        h = HISTOGRAMS.index(hist)
        self._buckets[h, int(np.searchsorted(_EDGES, seconds, side="left"))] += 1
        self._sum[h] += seconds
        self._count[h] += 1

    def heartbeat(self) -> None:
        self._row["heartbeat_ns"] = time.monotonic_ns()

    def set_state(self, state: State, pid: int | None = None) -> None:
        self._row["state"] = int(state)
        if pid is not None:
            self._row["pid"] = pid

    def set_status(self, stage: str, status: str) -> None:
        """A stage's own state (STATUS_NAMES[stage]), e.g. the camera reconnecting."""
        self._row["status"] = STATUS_NAMES[stage].index(status)

    def set_view(self, weight: float, dropped: int = 0, rejected: int = 0) -> None:
        """The fusion stage's use of this (legs) stage's camera view."""
        self._row["view_weight"] = weight
        self._row["view_dropped"] += dropped
        self._row["view_rejected"] += rejected

    def set_budget_rung(self, index: int) -> None:
        self._row["budget_rung"] = index

    def add_restart(self) -> None:
        self._row["restarts"] += 1

    @property
    def row(self) -> np.ndarray:
        return self._row
