"""The tracking stage's loop for self-timed sources (replays).

Real time (speed > 0): each sample is injected when the source says it is due; a
sample that is late (the machine was busy) goes out at once, never skipped.

As fast as possible (speed 0): a ring has no back-pressure, so "fast" could mean
"lapped readers and lost samples".  Instead the stage keeps one sample in flight: it
injects the next sample once every stage downstream of the tracker ring (transitively)
is done with the previous one — a stage that writes a ring has written (or skipped) it,
the publishing stage has published it (counters in the telemetry table).  Nothing is
dropped, every stage sees every sample, and each measured latency is pure processing
time without queueing.  With recorded camera frames, a sample is injected only once the
stages reading the camera ring are done with every frame recorded before the previous
sample (and the session camera source waits for them frame by frame), so both streams
keep their recorded interleaving.  If a stage makes no progress for ``GATE_TIMEOUT_S``
(it crashed and restarts, or emits less than one item per sample), the stage goes on
and counts an error instead of hanging.

Before the first sample it waits until every consumer runs its main loop, plus a
short lead-in so subscribers that connect at start-up see the first frame; at the end
it waits for the last frame to be published and exits with FINISHED.  Which stages
are downstream comes from the topology the stage was given (``Topology.downstream``,
``Topology.readers``).
"""
from __future__ import annotations

import time

from .. import exit_codes
from ..shm.ring import segment_name
from ..shm.telemetry import COUNTERS, State, Telemetry
from ..sources.base import TimedSource
from .base import Stage, sleep_until

LEAD_IN_S = 0.5
START_TIMEOUT_S = 20.0
GATE_TIMEOUT_S = 1.0
_POLL_S = 50e-6
_PUB, _OUT, _OVR, _DROP = (COUNTERS.index(c) for c in ("published", "frames_out", "overruns", "dropped"))


class Progress:
    """Items each given stage is done with, counted from when this object was made."""

    def __init__(self, tel: Telemetry, stages: list[str]) -> None:
        self.tel = tel
        self.rows = [tel.index(n) for n in stages]
        self.base = self._now()

    def _now(self) -> list[int]:
        c = self.tel.rows["counters"]
        # one of these moves per item: published (fusion), written, skipped or lost
        return [int(c[i, _PUB]) + int(c[i, _OUT]) + int(c[i, _OVR]) + int(c[i, _DROP]) for i in self.rows]

    def done(self) -> int:
        return min((n - b for n, b in zip(self._now(), self.base, strict=True)), default=1 << 62)

    def rebase(self, written: int) -> None:
        self.base = [n - written for n in self._now()]


def _wait_consumers(stage: Stage, tel: Telemetry, names: list[str]) -> None:
    """Until every named stage runs its main loop: a stage heartbeats once before its
    set-up (model loading, binding) and then every loop turn, so two fresh heartbeats
    mean it is past set-up and reading its rings."""
    t_start = time.monotonic_ns()
    seen = {n: (0, 0) for n in names}  # last heartbeat, fresh heartbeats counted
    deadline = time.monotonic() + START_TIMEOUT_S
    while not stage.stopping and time.monotonic() < deadline:
        for n in names:
            r = tel.rows[tel.index(n)]
            hb, count = int(r["heartbeat_ns"]), seen[n][1]
            if int(r["state"]) == State.RUNNING and hb > t_start and hb != seen[n][0]:
                seen[n] = (hb, count + 1)
        if all(c >= 2 for _, c in seen.values()):
            break
        time.sleep(0.01)
    else:
        if not stage.stopping:
            late = [n for n, (_, c) in seen.items() if c < 2]
            stage.log.warning("stages %s not ready after %.0f s; replaying anyway", late, START_TIMEOUT_S)
    time.sleep(LEAD_IN_S)


def _gate(stage, prog, target: int, what: str, warned: bool) -> bool:
    """Wait until ``prog`` reaches ``target``; on a stall count an error, warn once, and
    rebase so one stall does not stall every later sample.  Returns the new ``warned``."""
    if _wait_done(stage, prog, target) or stage.stopping:
        return warned
    stage.stats.inc("errors")
    if not warned:
        stage.log.warning("%s made no progress for %.1f s; not waiting for it", what, GATE_TIMEOUT_S)
    prog.rebase(target)
    return True


def _wait_done(stage: Stage, prog: Progress, target: int) -> bool:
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


def run_timed(stage: Stage, source: TimedSource, out) -> int:
    tel = Telemetry.attach(segment_name(stage.cfg.daemon.instance, "telemetry"))
    try:
        down = stage.topology.downstream("tracker")
        cams = stage.topology.readers("camera")
        names = down
        _wait_consumers(stage, tel, names + cams + (stage.topology.writers("camera") if cams else []))
        prog = Progress(tel, down)
        cam_prog = Progress(tel, cams) if cams and source.lossless else None
        source.start(time.monotonic_ns())
        written = 0
        warned = False
        while not stage.stopping:
            due = source.due_ns()
            if due is None:
                break
            if source.lossless and written and names:
                warned = _gate(stage, prog, written, "a downstream stage", warned)
                if cam_prog is not None:  # camera frames recorded before this sample are processed
                    warned = _gate(stage, cam_prog, source.camera_frames_due(), "the camera stages", warned)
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
            return exit_codes.OK
        if names:
            _wait_done(stage, prog, written)  # let the last frames go out
        stage.log.info("replay finished: %d samples injected", written)
        return exit_codes.FINISHED
    finally:
        tel.close()
