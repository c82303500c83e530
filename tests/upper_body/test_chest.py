"""The chest's smoothing (``upper_body.chest``): turning with the head is not delayed, the
network's wobble relative to the head is, by the stated time constant; the same sample
again, time going back and pauses; the solver keeps the hands on the controllers with it
and is the network frame by frame without it."""
from __future__ import annotations

import math

import committed
import numpy as np
import pytest

from virtooair.core import fk, quat, smpl
from virtooair.core import scalar as S
from virtooair.fusion.compose import compose_upper
from virtooair.shm import layouts
from virtooair.sources.driver_synthetic import sample_records
from virtooair.upper_body import features
from virtooair.upper_body.chest import GAP_S, TAU_S, Chest
from virtooair.upper_body.features import heading_scalar
from virtooair.upper_body.onnx_model import IKModel
from virtooair.upper_body.solver import UpperBodySolver

DT = 1_000_000_000 // 90
UP = (0.0, 1.0, 0.0)


def yaw(a: float) -> S.Quat:
    return (0.0, math.sin(0.5 * a), 0.0, math.cos(0.5 * a))


def axis_angle(axis, a: float) -> S.Quat:
    return tuple(float(v) for v in quat.from_axis_angle(np.array(axis, float), a))


def angle(a: S.Quat, b: S.Quat) -> float:
    return float(quat.geodesic_angle(np.array(a), np.array(b)))


NECK = (0.0, 0.0, 0.0, 1.0)


def sm(c: Chest, s3: S.Quat, hmd: S.Quat, t_ns: int) -> S.Quat:
    """The shown chest (with a still neck)."""
    return c.smooth(s3, NECK, hmd, t_ns)[0]


def test_the_neck_is_smoothed_with_the_chest_and_does_not_turn_with_the_head():
    """The network's neck wobbles ±3° from sample to sample while the user turns at 3 rad/s:
    the shown neck (local to spine3) keeps its mean, the wobble falls by the same low-pass as
    the chest's, and a step follows 1 − e^(−t/τ) on the sample clock."""
    c = Chest()
    bend = axis_angle((1.0, 0.0, 0.0), 0.25)
    necks = []
    for i in range(270):
        h = yaw(3.0 * i / 90)
        n = S.mul(bend, axis_angle((0.0, 0.0, 1.0), math.radians(3.0) * (-1) ** i))
        _, shown = c.smooth(h, n, h, i * DT)
        necks.append(shown)
    assert max(angle(n, bend) for n in necks[90:]) < math.radians(3.0) / 10
    c = Chest()
    a0, a1 = axis_angle((1.0, 0.0, 0.0), 0.0), axis_angle((1.0, 0.0, 0.0), math.radians(20.0))
    c.smooth(NECK, a0, NECK, 0)
    k = round(TAU_S * 90)
    for i in range(1, k + 1):
        _, got = c.smooth(NECK, a1, NECK, i * DT)
    assert angle(got, a0) / math.radians(20.0) == pytest.approx(1.0 - math.exp(-k * DT * 1e-9 / TAU_S), abs=0.01)
    again = c.smooth(NECK, a0, NECK, k * DT)[1]                  # the same sample again: the same neck
    assert again == pytest.approx(got, abs=1e-15)
    assert Chest(0.0).smooth(NECK, a1, NECK, 5)[1] == a1          # off: as given


def test_the_heading_scalar_is_the_batch_heading():
    rng = np.random.default_rng(0)
    q = quat.normalize(rng.normal(size=(200, 4)))
    from virtooair.upper_body.features import heading
    want = heading(q)
    got = np.array([heading_scalar(tuple(r)) for r in q.tolist()])
    assert np.allclose(np.abs(np.sum(want * got, axis=-1)), 1.0, atol=1e-12)


def test_turning_with_the_head_is_not_delayed():
    """The chest keeps its pose relative to the head while the user turns at 3 rad/s: the
    shown chest is the network's at every sample (a world-frame filter would trail ~0.5 rad)."""
    c = Chest()
    lean = axis_angle((1.0, 0.0, 0.2), 0.3)
    head_tilt = axis_angle((1.0, 0.0, 0.0), -0.2)
    worst = 0.0
    for i in range(180):
        h = yaw(3.0 * i / 90)
        hmd = S.mul(h, head_tilt)
        s3 = S.mul(h, lean)
        worst = max(worst, angle(sm(c, s3, hmd, i * DT), s3))
    assert worst < 1e-9


def test_wobble_relative_to_the_head_is_smoothed_by_the_time_constant():
    c = Chest()
    hmd = yaw(1.0)
    base = axis_angle((1.0, 0.0, 0.0), 0.2)
    # ±3° alternating every sample (45 Hz): the network's frame-to-frame wobble
    out = []
    for i in range(270):
        s3 = S.mul(yaw(1.0), S.mul(base, axis_angle((0.0, 1.0, 0.0), math.radians(3.0) * (-1) ** i)))
        out.append(sm(c, s3, hmd, i * DT))
    tail = [angle(o, S.mul(yaw(1.0), base)) for o in out[90:]]
    assert max(tail) < math.radians(3.0) / 10          # first-order low-pass at 45 Hz, τ 0.16 s: ≈ 1/30

    # a step of 20° relative to the head: 1 − e^(−t/τ) of it after t (an exponential on the sample clock)
    c = Chest()
    a0, a1 = axis_angle((1.0, 0.0, 0.0), 0.0), axis_angle((1.0, 0.0, 0.0), math.radians(20.0))
    sm(c, S.mul(hmd, a0), hmd, 0)
    k = round(TAU_S * 90)
    for i in range(1, k + 1):
        got = sm(c, S.mul(hmd, a1), hmd, i * DT)
    covered = angle(got, S.mul(hmd, a0)) / math.radians(20.0)
    assert covered == pytest.approx(1.0 - math.exp(-k * DT * 1e-9 / TAU_S), abs=0.01)


def test_the_same_sample_again_time_going_back_and_pauses():
    c = Chest()
    hmd = yaw(0.5)
    a = S.mul(hmd, axis_angle((1.0, 0.0, 0.0), 0.1))
    b = S.mul(hmd, axis_angle((1.0, 0.0, 0.0), 0.6))
    sm(c, a, hmd, 10 * DT)
    first = sm(c, b, hmd, 11 * DT)
    state = c.state.copy()
    assert sm(c, b, hmd, 11 * DT) == pytest.approx(first, abs=1e-15)      # re-solved: same chest
    assert c.state.tobytes() == state.tobytes()                               # and no step taken
    assert sm(c, b, hmd, 5 * DT) == b                                      # time went back: afresh
    sm(c, a, hmd, 6 * DT)
    assert sm(c, b, hmd, 6 * DT + int(GAP_S * 1e9) + 1) == b              # after a pause: afresh
    c.reset()
    assert sm(c, a, hmd, 0) == a
    assert sm(Chest(0.0), b, hmd, 1) == b and sm(Chest(0.0), a, hmd, 2) == a   # off
    with pytest.raises(ValueError):
        Chest(-1.0)


@pytest.fixture(scope="module")
def model():
    return IKModel(committed.model("ik_upper.onnx"))


def test_the_solver_smooths_the_chest_and_keeps_the_hands_on_the_controllers(model):
    recs = sample_records(600, 3, True)
    solvers = {"smooth": UpperBodySolver(model), "plain": UpperBodySolver(model, chest_tau_s=0.0)}
    out = np.zeros((), layouts.POSE)
    hands = [smpl.J["left_wrist"], smpl.J["right_wrist"]]
    chest: dict[str, list] = {k: [] for k in solvers}
    for r in recs:
        gt, _ = fk.forward_kinematics(r["gt_root"], r["gt_quats"])
        for name, solver in solvers.items():
            info = solver.solve(r, out)
            p = compose_upper(r, out)
            gp, _ = fk.forward_kinematics(p.root, p.quats)
            if not (info.unreachable or info.not_converged):          # CCD puts the hands on the controllers
                assert np.max(np.linalg.norm(gp[hands] - gt[hands], axis=-1)) < 1e-3
            chest[name].append(out["quats"][0].astype(np.float64))
            if name == "plain":                                         # the network's spine3 as it is
                x, h = model.build_inputs(r["dev_pos"][layouts.HMD], r["dev_rot"][layouts.HMD],
                                          r["dev_pos"][[layouts.LEFT, layouts.RIGHT]],
                                          r["dev_rot"][[layouts.LEFT, layouts.RIGHT]],
                                          float(r["arm_span"]) or features.default_arm_span())     # the solver's span
                net = features.spine3_to_world(model.predict(x)[0], h)
                assert angle(tuple(net), tuple(chest[name][-1])) < 1e-5
    wobble = {k: np.mean(quat.geodesic_angle(np.array(v[1:]), np.array(v[:-1]))) for k, v in chest.items()}
    assert wobble["smooth"] < wobble["plain"]


@pytest.mark.parametrize("compiled", [False, True])
def test_the_chest_runs_on_the_recorded_sample_clock(model, compiled):
    """A replay stamps ``t_sample`` by the host's schedule and carries the recorded time in
    ``t_clock``: the chest must come out the same however the samples were stamped."""
    from virtooair import native
    lib = native.load("on") if compiled else None
    recs = sample_records(300, 4, False)
    rng = np.random.default_rng(1)
    runs = []
    for jitter in (0, 4_000_000):
        solver = UpperBodySolver(model, native=lib)
        out = np.zeros((), layouts.POSE)
        chest = []
        for i, r in enumerate(recs):
            r = r.copy()
            r["t_clock"] = int(recs[i]["t_sample"])
            r["t_sample"] = int(recs[i]["t_sample"]) + 10**12 + int(rng.integers(0, jitter + 1))
            solver.solve(r, out)
            chest.append(out["quats"][0].copy())
        runs.append(np.array(chest))
    assert np.array_equal(runs[0], runs[1])


def test_walking_the_root_follows_the_head_without_lag(model):
    """At constant velocity (1.4 m/s, the devices carried along) the smoothed chest adds no
    lag: the root keeps its offset from the headset at every sample."""
    rec = sample_records(1, 3, False)[0]
    solver = UpperBodySolver(model)
    out = np.zeros((), layouts.POSE)
    slots = [layouts.HMD, layouts.LEFT, layouts.RIGHT]
    offsets = []
    for i in range(90):
        r = rec.copy()
        r["dev_pos"][slots] += np.array([0.0, 0.0, 1.4 * i / 90])
        r["t_sample"] = 10**9 + i * DT
        solver.solve(r, out)
        offsets.append(out["root"] - r["dev_pos"][layouts.HMD])
    np.testing.assert_allclose(np.array(offsets), np.array(offsets)[:1].repeat(90, 0), atol=1e-5)


def test_the_ik_shipping_gate_judges_the_network_unsmoothed(model, monkeypatch):
    """`train ik` ships no network whose own chest turns the demo's arms out of reach; with the
    live smoothing in the gate, `make train` once shipped such a network (ensemble4)."""
    from virtooair.training import ik
    from virtooair.upper_body import solver as sv
    seen = []

    class Recording(sv.UpperBodySolver):
        def __init__(self, *a, **k):
            seen.append(k.get("chest_tau_s", TAU_S))
            super().__init__(*a, **k)
    monkeypatch.setattr(sv, "UpperBodySolver", Recording)
    assert ik.demo_reach_misses(model.path, frames=40) == 0          # the shipped network passes
    assert seen == [0.0]
