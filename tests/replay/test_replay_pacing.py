"""The replay's pacing without a wall clock: when each sample is due at a given speed (exact
integer arithmetic on the recording's own timestamps), looping, and that the timed stage's
sleep never returns before a sample is due (a lower bound, which load cannot break).  The
time a whole replay takes is a benchmark's number, not a test's."""
import time

import numpy as np
import pytest

from virtooair.session import load
from virtooair.sources.driver_replay import ReplaySource, demo_path
from virtooair.stages import timed


@pytest.fixture(scope="module")
def session():
    return load(demo_path())


def _due_times(src: ReplaySource, n: int) -> list[int]:
    rec = np.zeros((), src.samples.dtype)
    out = []
    for _ in range(n):
        d = src.due_ns()
        if d is None:
            break
        out.append(d)
        src.read(rec, d)
    return out


@pytest.mark.parametrize("speed", [4.0, 1.0, 0.5])
def test_sample_i_is_due_at_t0_plus_its_recorded_offset_over_speed(session, speed):
    t = session.samples["t_sample"].astype(np.int64)
    src = ReplaySource(session, speed=speed)
    t0 = 5_000_000_000
    src.start(t0)
    due = _due_times(src, len(t) + 1)
    assert len(due) == len(t) and src.finished                       # then None: the replay is over
    assert due == [t0 + int(int(x - t[0]) / speed) for x in t]
    span = (due[-1] - due[0]) * speed
    assert abs(span - (t[-1] - t[0])) <= speed                       # 4x: a quarter of the recording


def test_loop_restarts_one_median_period_after_the_last_sample(session):
    t = session.samples["t_sample"].astype(np.int64)
    src = ReplaySource(session, speed=2.0, loop=True)
    src.start(0)
    due = _due_times(src, 2 * len(t))
    cycle = int(t[-1] - t[0] + np.median(np.diff(t)))
    assert due[len(t)] == int(cycle / 2.0)
    assert due[len(t):] == [int((cycle + int(x - t[0])) / 2.0) for x in t]
    assert src.injected == 2 * len(t)


def test_speed_zero_is_lossless_and_never_waits(session):
    src = ReplaySource(session, speed=0.0)
    src.start(123)
    assert src.lossless and set(_due_times(src, 5)) == {0}


class _Stage:
    stopping = False


@pytest.mark.parametrize("ahead_ms", [0, 3, 30, 150])
def test_the_timed_sleep_never_returns_before_the_sample_is_due(ahead_ms):
    due = time.monotonic_ns() + ahead_ms * 1_000_000
    timed._sleep_interruptible(_Stage(), due)
    assert time.monotonic_ns() >= due
