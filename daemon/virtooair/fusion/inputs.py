"""What the fusion stage waits on: the tracker ring alone, the tracker ring with the
upper body solved in this process, or the upper-body ring.

With the upper body merged into the fusion stage (``hot_path.topology = "merged"``,
``SolvedInput``), each sample is solved here the moment it arrives: no second process
to wake, no ring in between.  When behind, the newest sample is taken (latency over
completeness, as the upper-body stage does).

With the upper-body stage, fusion wakes on its results and pairs each with the tracker
sample it was made from (by ``input_seq``: ground truth, trackers and flags live
there).  If the upper stage goes silent while samples keep coming (it crashed and is
being restarted), fusion publishes from the samples alone, flagged DEGRADED, so clients
never see the stream stop.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from ..protocol.v1 import Flag
from ..shm import layouts
from ..shm.ring import Overrun, Record, Ring
from .compose import ComposedPose, compose, compose_upper

if TYPE_CHECKING:
    from ..upper_body.solver import UpperBodySolver

UPPER_SILENT_S = 0.1       # a sample waiting this long for its upper result → publish it without


class TrackerInput:
    def __init__(self, tracker: Ring) -> None:
        self.tracker = tracker
        self.after = tracker.write_seq
        self._last: Record | None = None

    def next(self, timeout_s: float) -> tuple[int, ComposedPose] | None:
        """(items missed, pose) or None on timeout."""
        res = self.tracker.next(self.after, timeout_s=timeout_s)
        if res is None:
            return None
        self.after = res.seq
        self._last = res.record
        return res.missed, compose(res.record)

    def prewarm(self) -> None:
        """Run the (pure) composition on the last input again: warms caches, no output."""
        if self._last is not None:
            compose(self._last)


_SOLVE_ERRORS = (ValueError, FloatingPointError, np.linalg.LinAlgError)


class SolvedInput:
    """Tracker samples, each with its learned upper body solved in this process.

    ``on_errors`` gets the bad-input messages of a sample (the solver then holds the last
    good pose, as the upper-body stage does); ``prewarm_solver`` (its own state, sharing
    the model) runs on the previous sample when the next is nearly due.
    """

    def __init__(self, tracker: Ring, solver: UpperBodySolver, prewarm_solver: UpperBodySolver | None = None,
                 on_errors: Callable[[list[str]], None] | None = None, native: Any = None) -> None:
        self.tracker = tracker
        self.native = native                         # the C library for compose_upper, or None
        self.after = tracker.write_seq
        self.solver, self.prewarm_solver = solver, prewarm_solver
        self.on_errors = on_errors
        self.upper = np.zeros((), layouts.POSE)      # this sample's upper body (the POSE record)
        self._scratch = np.zeros((), layouts.POSE)
        self._last: Record | None = None
        self.skipped = 0                             # samples passed over to take the newest

    def next(self, timeout_s: float) -> tuple[int, ComposedPose] | None:
        res = self.tracker.next(self.after, timeout_s=timeout_s, copy=True)
        if res is None:
            return None
        missed = res.missed
        if self.tracker.write_seq > res.seq:                  # behind: take the newest
            newest = self.tracker.latest()
            if newest is not None and newest.seq > res.seq:
                missed += newest.seq - res.seq
                self.skipped += newest.seq - res.seq
                res = newest
        self.after = res.seq
        self._last = res.record
        rec = self.upper
        try:
            errors = self.solver.solve(res.record, rec).errors
        except _SOLVE_ERRORS as e:
            errors = [f"solver failed: {e}"]
            self.solver.hold_into(res.record, rec)
        except Exception as e:     # a bug in the solver must not stop the stream (split: fusion goes on)
            errors = [f"solver raised {type(e).__name__}: {e}"]
            self.solver.hold_into(res.record, rec)
            rec["flags"] = int(rec["flags"]) | int(Flag.DEGRADED)
        rec["input_seq"] = res.seq
        rec["t_out"] = time.monotonic_ns()
        if errors and self.on_errors is not None:
            self.on_errors(errors)
        return missed, compose_upper(res.record, rec, self.native)

    def prewarm(self) -> None:
        """The pre-warm solver and the composition on the last sample (no output, the
        live solver's state untouched)."""
        if self._last is None:
            return
        if self.prewarm_solver is not None:
            try:
                self.prewarm_solver.solve(self._last, self._scratch)
            except Exception:      # noqa: BLE001 - warming only; the live solve reports errors
                pass
        compose_upper(self._last, self.upper, self.native)


class UpperInput:
    def __init__(self, upper: Ring, tracker: Ring, silent_s: float = UPPER_SILENT_S, native: Any = None) -> None:
        self.upper, self.tracker = upper, tracker
        self.native = native
        self.after = upper.write_seq
        self.tracker_after = tracker.write_seq   # newest sample already published (either way)
        self.silent_s = silent_s
        self._last_upper = time.monotonic()
        self._down = False                        # publishing samples without the upper body
        self.degraded_frames = 0
        self._last: tuple[Record | None, Record] | None = None

    def _from_upper(self, res) -> tuple[int, ComposedPose] | None:
        self.after = res.seq
        self._last_upper = time.monotonic()
        self._down = False
        seq = int(res.record["input_seq"])
        if seq <= self.tracker_after:            # already published without it while it was down
            return None
        self.tracker_after = seq
        try:
            sample = self.tracker.read(seq)
        except Overrun:                           # the sample was overwritten (upper stage stalled)
            sample = None
        self._last = (sample, res.record)
        return res.missed, compose_upper(sample, res.record, self.native)

    def prewarm(self) -> None:
        """Run the (pure) composition on the last pair again: warms caches, no output."""
        if self._last is not None:
            compose_upper(*self._last, native=self.native)

    def _upper_down(self) -> bool:
        """A sample has waited ``silent_s`` for its upper-body result (not: no samples came);
        stays true until the next upper-body result."""
        if self._down:
            return True
        if time.monotonic() - self._last_upper < self.silent_s:
            return False
        try:
            rec = self.tracker.read(self.tracker_after + 1)
        except Overrun:
            rec = None
            self._down = True
        if rec is not None and time.monotonic_ns() - int(rec["t_sample"]) > self.silent_s * 1e9:
            self._down = True
        return self._down

    def next(self, timeout_s: float) -> tuple[int, ComposedPose] | None:
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if not self._upper_down():
                res = self.upper.next(self.after, timeout_s=max(0.0, min(remaining, self.silent_s / 4)))
                if res is not None:
                    got = self._from_upper(res)
                    if got is not None:
                        return got
                    continue
            else:
                # The upper stage is down: publish the samples themselves until it is back.
                res = self.upper.next(self.after, timeout_s=0.0)
                if res is not None:
                    got = self._from_upper(res)
                    if got is not None:
                        return got
                    continue
                t = self.tracker.next(self.tracker_after, timeout_s=max(0.0, min(remaining, 0.02)))
                if t is not None and self.tracker.write_seq > t.seq:   # stale backlog: newest only
                    t = self.tracker.latest() or t
                if t is not None:
                    self.tracker_after = t.seq
                    self.degraded_frames += 1
                    pose = compose(t.record)
                    pose.flags |= Flag.DEGRADED
                    return t.missed, pose
            if time.monotonic() >= deadline:
                return None


def make_input(rings: dict[str, Ring], native: Any = None) -> TrackerInput | UpperInput:
    if "upper" in rings:
        return UpperInput(rings["upper"], rings["tracker"], native=native)
    return TrackerInput(rings["tracker"])
