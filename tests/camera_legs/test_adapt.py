"""The legs stage's frame-budget controller on simulated timings (no clocks, no processes):
it steps down when the pose model stops fitting the camera's period, back up when it
fits again, and does not oscillate."""
import pytest
from virtooair.camera_legs import adapt
from virtooair.camera_legs.adapt import BudgetConfig, BudgetController, Rung, ladder

QUIET_MS = {"lite": 6.0, "full": 13.0, "heavy": 40.0}   # wall ms per frame, background model off


@pytest.fixture(autouse=True)
def _scenario_costs(monkeypatch):
    """The first-guess costs of these scenarios (the ladder's logic, not today's measured ratios):
    lite far cheaper than full, each int8 just under its float model except lite."""
    monkeypatch.setattr(adapt, "_DEFAULT_RATIO", {"lite": 0.45, "full": 1.0, "heavy": 3.0,
                                                  "lite_int8": 0.49, "full_int8": 0.94, "heavy_int8": 1.65})


def test_ladder_orders_from_configured_best_down():
    assert ladder("full", 30.0) == (Rung("full", 30.0, True), Rung("full", 30.0, False), Rung("lite", 30.0, False),
                                    Rung("lite", 20.0, False), Rung("lite", 15.0, False), Rung("lite", 10.0, False))
    assert [r.model for r in ladder("heavy", 30.0, min_fps=15.0)] == ["heavy", "heavy", "full", "lite", "lite", "lite"]
    assert ladder("lite", 15.0, background=False) == (Rung("lite", 15.0, False), Rung("lite", 10.0, False))
    with pytest.raises(ValueError, match="unknown pose model"):
        ladder("huge", 30.0)


def _simulate(c: BudgetController, seconds: float, slowdown, t0: float = 0.0) -> tuple[float, list]:
    """Feed the controller 30 fps camera frames for ``seconds``; a frame costs the rung's
    quiet time x slowdown(t) (preemption by the game).  A frame waits in the ring while
    the previous one is still being processed."""
    t, busy_until, moves = t0, t0, []
    while t < t0 + seconds:
        if t >= busy_until and c.take(t):
            r = c.rung
            cost = QUIET_MS[r.model] * (1.15 if r.background else 1.0) * slowdown(t) / 1e3
            age = max(0.0, busy_until - t)
            busy_until = t + cost
            new = c.observe(busy_until, cost, age)
            if new is not None:
                moves.append((round(busy_until, 2), new))
        t += 1 / 30
    return t, moves


def test_quiet_machine_stays_on_the_best_rung():
    c = BudgetController(ladder("full", 30.0), 30.0)
    _, moves = _simulate(c, 60.0, lambda t: 1.0)
    assert moves == [] and c.index == 0


def test_contention_steps_down_then_back_up_with_hysteresis():
    c = BudgetController(ladder("full", 30.0), 30.0)
    busy = lambda t: 4.0 if 10.0 <= t < 40.0 else 1.0   # noqa: E731 - the game runs from 10 s to 40 s
    _, moves = _simulate(c, 100.0, busy)
    during = [r for (t, r) in moves if 10.0 <= t < 40.0]
    assert during, moves
    low = c.rungs.index(during[-1])
    # lands on the first rung whose load under contention fits (full: 52 ms x 30 fps does not;
    # lite: 24 ms x 30 fps = 0.72 does) and not lower
    assert c.rungs[low] == Rung("lite", 30.0, False), moves
    first_down = next(t for (t, r) in moves if t >= 10.0)
    assert first_down - 10.0 <= 2.0 * c.cfg.down_after_s + 0.5
    assert all(t >= 10.0 for (t, r) in moves)                               # nothing before the game started
    assert c.index == 0, moves                                              # back on the best rung after
    ups = [t for (t, r) in moves if t >= 40.0]
    assert all(b - a >= c.cfg.up_after_s - 0.1 for a, b in zip(ups, ups[1:], strict=False))  # one step per wait
    assert c.steps_down == c.steps_up == len(moves) // 2


def test_a_step_up_that_fails_doubles_the_wait(monkeypatch):
    # the controller's guess for the heavier rung (cost ratio full/lite 2.2) is too
    # optimistic here: full really costs 6x lite, 36 ms x 30 fps = 1.08 load (behind)
    monkeypatch.setitem(QUIET_MS, "full", 36.0)
    c = BudgetController((Rung("full", 30.0, False), Rung("lite", 30.0, False)), 30.0,
                         BudgetConfig(up_after_s=2.0, max_up_after_s=32.0))
    _, moves = _simulate(c, 120.0, lambda t: 1.0)
    ups = [t for (t, r) in moves if r.model == "full"]
    assert len(ups) >= 3, moves
    gaps = [b - a for a, b in zip(ups, ups[1:], strict=False)]
    # backing off: each wait about twice the last, up to max_up_after_s
    assert all(g2 > g1 * 1.5 or g2 >= 32.0 for g1, g2 in zip(gaps, gaps[1:], strict=False)), gaps
    assert len(ups) <= 7                                                    # 120 s, waits 2, 4, 8, 16, 32, 32 s


def test_a_slow_start_does_not_step_down():
    c = BudgetController(ladder("full", 30.0), 30.0)
    _, moves = _simulate(c, 30.0, lambda t: 5.0 if t < 2.5 else 1.0)   # warm-up: first inferences slow
    assert moves == [] and c.index == 0


def test_late_frames_count_as_behind_even_when_load_looks_fine():
    c = BudgetController(ladder("full", 30.0), 30.0, BudgetConfig(down_after_s=0.5, warmup_s=0.0))
    moved = None
    t = 0.0
    for _ in range(60):                       # cheap frames, but each taken 0.1 s after capture
        t += 1 / 30
        moved = c.observe(t, 0.005, 0.1) or moved
    assert moved is not None and c.index >= 1


def test_take_keeps_the_rungs_rate():
    c = BudgetController((Rung("lite", 15.0, False),), 30.0)
    taken = sum(c.take(i / 30) for i in range(300))          # 10 s of 30 fps frames
    assert 148 <= taken <= 151


# A better int8 encoding than today's (each just below its float model) shows how int8 rungs
# take part; today's measured order (ACCURACY_ORDER: every int8 below float lite) drops them.
INT8_CLOSE = ("lite_int8", "lite", "full_int8", "full", "heavy_int8", "heavy")


def test_int8_rungs_join_the_ladder_only_where_they_are_cheaper_and_more_accurate():
    all8 = ("lite", "full", "heavy")
    assert [r.model for r in ladder("heavy", 30.0, int8=all8, accuracy=INT8_CLOSE, min_fps=30.0)] == \
        ["heavy", "heavy", "heavy_int8", "full", "full_int8", "lite"]          # lite_int8 costs more than lite
    assert [r.model for r in ladder("heavy", 30.0, int8=("heavy",), accuracy=INT8_CLOSE, min_fps=30.0)] == \
        ["heavy", "heavy", "heavy_int8", "full", "lite"]                       # only the files that exist
    # measured: every int8 encoding agrees with heavy less than float lite does -> none is a rung
    assert [r.model for r in ladder("heavy", 30.0, int8=all8, min_fps=30.0)] == ["heavy", "heavy", "full", "lite"]
    # a configured int8 model steps down to what is cheaper and, of that, the most accurate
    assert [r.model for r in ladder("full_int8", 30.0, int8=all8, min_fps=30.0)] == ["full_int8", "full_int8", "lite"]
    assert [r.model for r in ladder("heavy_int8", 30.0, accuracy=INT8_CLOSE, min_fps=30.0)] == \
        ["heavy_int8", "heavy_int8", "full", "lite"]


def test_int8_rungs_step_with_the_same_hysteresis(monkeypatch):
    for m, ms in {"heavy_int8": 22.0, "full_int8": 12.0, "lite_int8": 6.0}.items():
        monkeypatch.setitem(QUIET_MS, m, ms)
    c = BudgetController(ladder("heavy", 30.0, int8=("heavy", "full"), accuracy=INT8_CLOSE), 30.0)
    assert [r.model for r in c.rungs[:5]] == ["heavy", "heavy", "heavy_int8", "full", "full_int8"]
    # a little contention (x1.2): heavy, 48 ms x 30 fps = 1.44, is behind; heavy_int8, 26 ms x 30 = 0.79,
    # fits (below down_load) and stays: the step down ends there, not on full
    _, moves = _simulate(c, 60.0, lambda t: 1.2)
    assert moves and moves[-1][1] == Rung("heavy_int8", 30.0, False), moves
    assert [r.model for (_, r) in moves] == ["heavy", "heavy_int8"]           # one step at a time, no oscillation
    assert c.steps_up == 0
    # the game stops: up only after up_after_s of room, and only where the estimate fits
    _, moves = _simulate(c, 60.0, lambda t: 0.5, t0=60.0)
    assert all(t1 - 60.0 >= c.cfg.up_after_s - 0.1 for t1, _ in moves), moves
    assert c.rung.model == "heavy" and c.steps_up >= 1


def test_ladder_for_reads_the_int8_files_of_the_model_folder(tmp_path):
    from virtooair import config
    from virtooair.camera_legs.adapt import int8_available, ladder_for
    cfg = config.from_dict({"camera": {"enabled": True}, "legs": {"model": "heavy", "model_dir": str(tmp_path)}})
    assert int8_available(str(tmp_path)) == frozenset()
    (tmp_path / "pose_landmark_heavy_int8.onnx").write_bytes(b"")
    assert int8_available(str(tmp_path)) == frozenset({"heavy"})
    assert "heavy_int8" not in [r.model for r in ladder_for(cfg)]              # measured: less accurate than full
    assert int8_available() == frozenset()                                     # none shipped in models/
