"""The tracking stage's loop for self-timed sources (replays).

Real time (speed > 0): each sample is injected when the source says it is due; a
sample that is late (the machine was busy) goes out at once, never skipped.

As fast as possible (speed 0): a ring has no back-pressure, so "fast" could mean
"lapped readers and lost samples".  Instead the stage keeps one sample in flight: it
injects the next sample once every stage downstream of the tracker ring (transitively)
is done with the previous one — a stage that writes a ring has written (or skipped) it,
the publishing stage has published it (counters in the telemetry table).  Nothing is
dropped, every stage sees every sample, and each measured latency is pure processing
time without queueing.  If a stage makes no progress for ``GATE_TIMEOUT_S`` (it crashed
and restarts, or emits less than one item per sample), the stage goes on and counts an
error instead of hanging.

Before the first sample it waits until every consumer of the tracker ring runs, plus a
short lead-in so subscribers that connect at start-up see the first frame; at the end
it waits for the last frame to be published and exits with EXIT_FINISHED.
"""
from __future__ import annotations

import time

from ..shm.ring import segment_name
from ..shm.telemetry import COUNTERS, State, Telemetry
from .base import EXIT_FINISHED, Stage, sleep_until

LEAD_IN_S = 0.5
START_TIMEOUT_S = 20.0
GATE_TIMEOUT_S = 1.0
_POLL_S = 50e-6
_PUB, _OUT, _OVR = (COUNTERS.index(c) for c in ("published", "frames_out", "overruns"))


def _downstream(stage: Stage) -> dict[str, bool]:
    """Stages fed (transitively) by the tracker ring -> whether they publish (write no ring)."""
    from .. import pipeline
    specs = [s for s in pipeline.stages(stage.cfg) if s.name not in ("tracking", "recorder")]
    fed, out = {"tracker"}, {}
    for _ in specs:
        for s in specs:
            if s.name not in out and fed & set(s.reads):
                out[s.name] = not s.writes
                fed |= set(s.writes)
    return out


class _Progress:
    """Samples each downstream stage is done with, counted from when the replay started."""

    def __init__(self, tel: Telemetry, stages: dict[str, bool]) -> None:
        self.tel = tel
        self.rows = [(tel.index(n), pub) for n, pub in stages.items()]
        self.base = self._now()

    def _now(self) -> list[int]:
        c = self.tel.rows["counters"]
        return [int(c[i, _PUB]) if pub else int(c[i, _OUT]) + int(c[i, _OVR]) for i, pub in self.rows]

    def done(self) -> int:
        return min((n - b for n, b in zip(self._now(), self.base)), default=1 << 62)

    def rebase(self, written: int) -> None:
        self.base = [n - written for n in self._now()]


def _wait_consumers(stage: Stage, tel: Telemetry, names: list[str]) -> None:
    t_start = time.monotonic_ns()
    deadline = time.monotonic() + START_TIMEOUT_S
    while not stage.stopping and time.monotonic() < deadline:
        rows = [tel.rows[tel.index(n)] for n in names]
        if all(int(r["state"]) == State.RUNNING and int(r["heartbeat_ns"]) > t_start for r in rows):
            break
        time.sleep(0.01)
    time.sleep(LEAD_IN_S)


def _wait_done(stage: Stage, prog: _Progress, target: int) -> bool:
    """Until every downstream stage is done with ``target`` samples; False on timeout."""
    deadline = time.monotonic() + GATE_TIMEOUT_S
    while prog.done() < target:
        if stage.stopping or time.monotonic() > deadline:
            return False
        time.sleep(_POLL_S)
    return True


def _sleep_interruptible(stage: Stage, due_ns: int) -> None:
    while not stage.stopping:
        left = due_ns - time.monotonic_ns()
        if left <= 0:
            return
        if left > 100_000_000:
            time.sleep(0.1)
        else:
            sleep_until(due_ns)
            return


def run_timed(stage: Stage, source, out) -> int:
    tel = Telemetry.attach(segment_name(stage.cfg.daemon.instance, "telemetry"))
    try:
        down = _downstream(stage)
        names = list(down)
        _wait_consumers(stage, tel, names)
        prog = _Progress(tel, down)
        source.start(time.monotonic_ns())
        written = 0
        warned = False
        while not stage.stopping:
            due = source.due_ns()
            if due is None:
                break
            if source.lossless and written and names:
                if not _wait_done(stage, prog, written) and not stage.stopping:
                    stage.stats.inc("errors")
                    if not warned:
                        stage.log.warning("a downstream stage made no progress for %.1f s; not waiting for it",
                                          GATE_TIMEOUT_S)
                        warned = True
                    prog.rebase(written)  # so one stall does not stall every later sample
            else:
                _sleep_interruptible(stage, due)
            if stage.stopping:
                break
            rec = out.claim()
            if source.read(rec, time.monotonic_ns()):
                out.commit()
                written += 1
                stage.stats.inc("frames_out")
                stage.stats.observe("stage", (time.monotonic_ns() - int(rec["t_sample"])) * 1e-9)
            stage.stats.heartbeat()
        if stage.stopping:
            return 0
        if names:
            _wait_done(stage, prog, written)  # let the last frames go out
        stage.log.info("replay finished: %d samples injected", written)
        return EXIT_FINISHED
    finally:
        tel.close()
