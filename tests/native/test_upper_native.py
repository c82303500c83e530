"""The compiled upper body (native/csrc/ccd.c, upper.c) against the Python reference.

Both compute the same doubles in the same order (no FMA: ``native.build``; libm for the
transcendental functions on both sides), so the CCD results must be equal to 1e-12 with
the same iterations and outcome, the POSE records equal (doubles to 1e-12, float32
fields to 1e-6, src/valid/flags exactly) and the solver's state — held hands and held
poses after dropouts — the same.  On this machine they come out bit for bit equal."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from virtooair import config
from virtooair import model_files as paths
from virtooair import native
from virtooair.core import quat, smpl
from virtooair.ik import ccd
from virtooair.ik import chain as ch
from virtooair.native import upper as nu
from virtooair.session import load as load_session
from virtooair.shm import layouts
from virtooair.sources.driver_replay import demo_path
from virtooair.sources.driver_synthetic import sample_records
from virtooair.stages import upper_body as stage
from virtooair.stages.base import StageConfigError
from virtooair.training.dataset import virtual_vive
from virtooair.upper_body.onnx_model import IKModel
from virtooair.upper_body.solver import UpperBodySolver

from ik.helpers import random_poses

MODEL = paths.model_path("ik_upper.onnx")
CMU = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "cmu"
needs_model = pytest.mark.usefixtures("model")     # a missing committed model fails (tests/committed.py)
TOL = 1e-12
TOL_F32 = 1e-6           # float32 fields: a last-bit difference in a double may round either way


@pytest.fixture(scope="module")
def lib():
    return native.load("on")


@pytest.fixture(scope="module")
def compiled_ccd(lib):
    return nu.CompiledCCD(lib)


def same_result(a: ccd.Result, b: ccd.Result) -> None:
    assert (a.iterations, a.reachable, a.converged) == (b.iterations, b.reachable, b.converged)
    assert abs(a.residual - b.residual) <= TOL
    assert a.local.shape == b.local.shape and np.max(np.abs(a.local - b.local)) <= TOL


def ccd_cases(seed: int, n: int):
    """(chain, base_pos, base_rot, local0, target): network-like starts, far and
    unreachable targets, targets on the joints, straight and folded arms."""
    rng = np.random.default_rng(seed)
    chains = [ch.arm("left"), ch.arm("right"), ch.neck()]
    for i in range(n):
        c = chains[i % 3]
        k = len(c.joints)
        bp = rng.normal(0, 1, 3)
        br = quat.from_rotvec(rng.normal(0, 0.5, 3))
        local = quat.from_rotvec(rng.normal(0, [0.1, 0.8, 0.3][:k], size=(k, 3)))
        if 2 in c.hinge:
            flex = rng.choice([rng.uniform(-0.3, 3.0), 0.0, ch.ELBOW_MAX_FLEX, 1e-9])
            local[2] = quat.mul(quat.from_axis_angle(c.hinge[2], flex), quat.from_rotvec(rng.normal(0, 0.05, 3)))
        if rng.uniform() < 0.2:
            local = -local                                  # the other hemisphere
        pos, _ = ch.forward(c, bp, br, local)
        reach = float(np.sum(c.lengths))
        kind = i // 3 % 6
        if kind == 0:                                       # near the start's end
            t = pos[-1] + rng.normal(0, 0.05, 3)
        elif kind == 1:                                     # anywhere within reach
            d = rng.normal(size=3)
            t = pos[0] + d / np.linalg.norm(d) * rng.uniform(0, reach)
        elif kind == 2:                                     # out of reach
            d = rng.normal(size=3)
            t = pos[0] + d / np.linalg.norm(d) * reach * rng.uniform(1.0, 3.0)
        elif kind == 3:                                     # at the reach limit
            d = rng.normal(size=3)
            t = pos[0] + d / np.linalg.norm(d) * (reach + rng.normal(0, 1e-4))
        elif kind == 4:                                     # on a joint (singular directions)
            t = pos[rng.integers(0, k + 1)] + rng.normal(0, 1e-10, 3) * rng.integers(0, 2)
        else:                                               # collinear with the collar bone
            t = pos[0] + (pos[1] - pos[0]) * rng.uniform(-2.0, 3.0)
        yield c, bp, br, local, t


def test_compiled_ccd_equals_the_reference(compiled_ccd):
    kinds = {"unreachable": 0, "not_converged": 0, "converged": 0}
    for c, bp, br, local, t in ccd_cases(0, 3000):
        for tol, it in ((ccd.DEFAULT_TOL, ccd.DEFAULT_MAX_ITER), (1e-9, 3)):
            a = ccd.solve(c, bp, br, local, t, tol, it)
            b = compiled_ccd.solve(c, bp, br, local, t, tol, it)
            same_result(a, b)
            kinds["unreachable" if not a.reachable else "converged" if a.converged else "not_converged"] += 1
    assert min(kinds.values()) > 50          # the cases cover every outcome


def test_compiled_ccd_refuses_what_the_reference_refuses(compiled_ccd):
    c = ch.arm("left")
    with pytest.raises(ValueError, match="not finite"):
        compiled_ccd.solve(c, np.zeros(3), quat.identity(), quat.identity((3,)), np.array([np.nan, 0.0, 0.0]))
    two = ch.Chain(c.joints, c.end, c.offsets, c.root_offset, {1: c.hinge[2], 2: c.hinge[2]})
    with pytest.raises(ValueError, match="at most one hinge"):
        compiled_ccd.solve(two, np.zeros(3), quat.identity(), quat.identity((3,)), np.zeros(3))


# ---- the whole solve ---------------------------------------------------------------------

class HeadingModel:
    """The model fed heading-frame inputs (its outputs are then just numbers: enough to
    compare the two paths on that frame's input building)."""

    def __init__(self, m: IKModel) -> None:
        self.m, self.input_frame, self.swivel, self.hands = m, "heading", m.swivel, m.hands

    def run(self, x):
        return self.m.run(x)


class FlakyModel:
    """NaN outputs on every 7th call: the non-finite result path."""

    def __init__(self, m: IKModel) -> None:
        self.m, self.input_frame, self.n, self.swivel, self.hands = m, m.input_frame, 0, m.swivel, m.hands

    def run(self, x):
        self.n += 1
        y = self.m.run(x)
        return np.full_like(y, np.nan) if self.n % 7 == 0 else y


@pytest.fixture(scope="module")
def model():
    import committed
    return IKModel(committed.model("ik_upper.onnx"))


def compare(model, lib, records, **kw) -> dict:
    """Run both solvers over ``records`` in order; every field of every record and every
    SolveInfo must agree.  Returns counts of what happened."""
    ref, com = UpperBodySolver(model, **kw), UpperBodySolver(model, native=lib, **kw)
    a, b = np.zeros((), layouts.POSE), np.zeros((), layouts.POSE)
    seen = {"frames": 0, "held": 0, "held_hands": 0, "unreachable": 0, "errors": 0, "max_diff": 0.0, "compiled": 0,
            "lowered": 0}
    kernel_finish = com._kernel.finish

    def counted(*args):
        seen["compiled"] += 1
        return kernel_finish(*args)
    com._kernel.finish = counted
    for r in records:
        ia, ib = ref.solve(r, a), com.solve(r, b)
        assert ia == ib
        for f in ("t_sample", "flags", "src", "valid"):
            assert np.array_equal(a[f], b[f]), f
        for f, tol in (("root", TOL), ("quats", TOL_F32), ("conf", TOL_F32)):
            if not np.array_equal(a[f], b[f], equal_nan=True):      # NaN only where both hold a NaN pose
                d = float(np.max(np.abs(a[f] - b[f])))
                assert d <= tol, f
                seen["max_diff"] = max(seen["max_diff"], d)
        seen["frames"] += 1
        seen["held"] += ia.held
        seen["held_hands"] += bool(ia.held_hands)
        seen["unreachable"] += bool(ia.unreachable)
        seen["errors"] += bool(ia.errors)
        seen["lowered"] += ia.lowered
    return seen


def synthetic(n: int, seed: int, ground_truth: bool) -> list[np.ndarray]:
    return sample_records(n, seed, ground_truth)


def damaged(records: list[np.ndarray], seed: int) -> list[np.ndarray]:
    """Dropouts (runs of lost devices), NaN and non-unit poses, bad and unknown spans,
    far-away controllers (out of reach), in the order a session would have them."""
    rng = np.random.default_rng(seed)
    out = []
    lost = np.zeros(3, int)                        # frames each device stays lost
    for r in records:
        r = r.copy()
        for d in range(3):
            if lost[d] == 0 and rng.uniform() < 0.02:
                lost[d] = rng.integers(1, 30)
            if lost[d]:
                lost[d] -= 1
                r["dev_valid"][d] = 0
        u = rng.uniform()
        if u < 0.02:
            r["dev_pos"][rng.integers(0, 3), rng.integers(0, 3)] = np.nan
        elif u < 0.04:
            r["dev_rot"][rng.integers(0, 3)] *= rng.choice([0.0, 1.05, 1.3])
        elif u < 0.06:
            r["arm_span"] = rng.choice([0.0, 5.0, np.nan])
        elif u < 0.12:
            r["dev_pos"][rng.integers(1, 3)] += rng.normal(0, 0.6, 3)     # often beyond the arm
        elif u < 0.13:
            r["dev_pos"][0] = 1e3
        out.append(r)
    return out


@needs_model
@pytest.mark.parametrize("ground_truth", [False, True])
def test_solver_equals_the_reference_on_synthetic_motion(model, lib, ground_truth):
    seen = compare(model, lib, synthetic(1500, 5, ground_truth))
    assert seen["frames"] == seen["compiled"] == 1500 and seen["held"] == 0


@needs_model
def test_solver_equals_the_reference_with_dropouts_and_bad_input(model, lib):
    seen = compare(model, lib, damaged(synthetic(2500, 7, False), 1), hold_decay_s=0.3)
    assert seen["held"] > 20 and seen["held_hands"] > 50 and seen["unreachable"] > 20 and seen["errors"] > 20
    assert seen["compiled"] > 500


@needs_model
@pytest.mark.parametrize("floor_y", [0.0, -0.08])
def test_spine3_limit_equals_the_reference(model, lib, floor_y):
    """spine3 kept within the legs' reach (assemble.limit_spine3) alike: on the floor, and on
    one 8 cm lower (so the limit bites on most frames); far controllers, calibrated heights."""
    records = damaged(synthetic(1200, 13, False), 4)
    rng = np.random.default_rng(5)
    for r in records[::7]:
        r["head_height"] = rng.choice([0.0, 1.45, 1.8, np.nan])
    seen = compare(model, lib, records, floor_y=floor_y)
    assert seen["compiled"] > 300, seen
    assert seen["lowered"] > (100 if floor_y else 0)


@pytest.mark.parametrize("name", ["ik_upper.onnx", "ik_upper_paper.onnx"])
def test_solver_equals_the_reference_with_and_without_the_hand_inputs(lib, name):
    """The shipped network takes the controllers' rotations (features.build_inputs, 22 inputs), the
    paper's does not (10): the compiled inputs are Python's for both, with bad input too."""
    import committed
    m = IKModel(committed.model(name))
    assert m.hands == (name == "ik_upper.onnx")
    seen = compare(m, lib, damaged(synthetic(1200, 21, False), 22))
    assert seen["compiled"] > 400 and seen["held_hands"] > 10


@needs_model
def test_solver_equals_the_reference_in_the_heading_frame(model, lib):
    m = HeadingModel(model)
    seen = compare(m, lib, damaged(synthetic(1500, 9, True), 2))
    assert seen["held_hands"] > 10 and seen["compiled"] > 500


@needs_model
def test_non_finite_results_hold_the_last_pose_alike(model, lib):
    records = damaged(synthetic(400, 11, False), 3)
    ref, com = UpperBodySolver(FlakyModel(model)), UpperBodySolver(FlakyModel(model), native=lib)
    a, b = np.zeros((), layouts.POSE), np.zeros((), layouts.POSE)
    held = 0
    for r in records:
        ia, ib = ref.solve(r, a), com.solve(r, b)
        assert ia == ib
        held += "solver produced non-finite values" in ia.errors
        assert a.tobytes() == b.tobytes()
    assert held > 20


def vive_records(root: np.ndarray, local: np.ndarray, dt_ns: int = 11_111_111) -> list[np.ndarray]:
    """Tracker samples the virtual Vive gives for SMPL frames."""
    sig = virtual_vive(root, local)
    out = []
    for i in range(len(root)):
        r = np.zeros((), layouts.TRACKER_SAMPLE)
        r["t_sample"] = i * dt_ns
        r["dev_valid"][:3] = 1
        r["dev_pos"][0], r["dev_rot"][0] = sig.hmd_pos[i], sig.hmd_rot[i]
        r["dev_pos"][1:3], r["dev_rot"][1:3] = sig.ctrl_pos[i], sig.ctrl_rot[i]
        out.append(r)
    return out


@needs_model
def test_solver_equals_the_reference_on_random_poses(model, lib):
    data = random_poses(2000, seed=4)
    seen = compare(model, lib, vive_records(data.root, data.local))
    assert seen["frames"] == seen["compiled"] == 2000


@needs_model
def test_solver_equals_the_reference_on_the_demo_session(model, lib):
    samples = load_session(demo_path()).samples
    assert len(samples) > 500
    for records in ([samples[i] for i in range(len(samples))],                 # np.void, as a ring copy gives
                    [samples[i:i + 1].reshape(()) for i in range(len(samples))]):  # 0-d views
        seen = compare(model, lib, records)
        assert seen["compiled"] > 0.9 * len(samples)


@needs_model
def test_solver_equals_the_reference_on_cmu_test_frames(model, lib):
    from virtooair.training import dataset
    if not CMU.is_dir():
        pytest.skip(f"CMU mocap data not at {CMU} (the random and recorded cases above still run)")
    cache = Path(__file__).resolve().parents[2] / ".cache" / "ik"
    data = dataset.load_cached(CMU, cache, subjects={1, 2})     # two test subjects: quick to import
    keep = np.arange(len(data)) % max(1, len(data) // 3000) == 0
    data = data.subset(keep)
    seen = compare(model, lib, vive_records(data.root, data.local))
    assert seen["frames"] == seen["compiled"] >= 1000


def test_compiled_off_is_the_python_reference():
    assert stage.load_native("off") is None
    assert config.load(None).hot_path.compiled == "auto"


def test_the_stage_refuses_compiled_on_without_the_library(monkeypatch):
    def unavailable(mode):
        if mode == "on":
            raise native.NativeUnavailable("no compiler here")
        return None
    monkeypatch.setattr(native, "load", unavailable)
    with pytest.raises(StageConfigError, match="no compiler here.*hot_path.compiled"):
        stage.load_native("on")
    assert stage.load_native("auto") is None


def test_the_compiled_structs_match_the_library(lib):
    nu.bind(lib)
    assert lib.vt_ub_params_size() == nu.PARAMS.itemsize and lib.vt_ccd_chain_size() == nu.CHAIN.itemsize
    p = nu.solver_params()
    assert p["arm"][0]["k"] == 3 and p["arm"][0]["hinge"] == 2 and p["neck"]["k"] == 1
    assert tuple(p["neck"]["joints"][:1]) == (smpl.J["neck"],) and p["neck"]["end"] == smpl.J["head"]


@needs_model
def test_solver_equals_the_reference_at_the_users_scale(model, lib):
    """Calibrated users (issue 28): the compiled path solves on the same scaled skeleton,
    the calibration changing mid-stream (bit patterns the kernel has not seen yet, bad and
    unknown spans and head heights among them), with the spine3 limit on."""
    records = damaged(synthetic(1500, 17, False), 6)
    rng = np.random.default_rng(8)
    cal = (1.7, 1.75)
    for i, r in enumerate(records):
        if i % 150 == 0:
            cal = (float(rng.uniform(1.3, 2.1)), float(rng.choice([0.0, rng.uniform(1.3, 2.0), np.nan])))
        span = float(r["arm_span"])
        if np.isfinite(span) and 0.0 < span < 3.0:          # damaged() left this one's span alone
            r["arm_span"], r["head_height"] = cal
    seen = compare(model, lib, records, floor_y=0.0)
    assert seen["compiled"] > 500 and seen["unreachable"] > 10, seen


@needs_model
def test_the_chest_smoothing_equals_the_reference_through_pauses_and_time_going_back(model, lib):
    """``upper_body.chest`` in C (``smooth_chest``) and Python: a pause past ``chest.GAP_S`` and
    time going back (a replay seek) restart both alike; smoothing off is the network as it is."""
    recs = synthetic(400, 7, False)
    seq = recs[:150] + recs[250:320] + recs[100:160]       # a 1.1 s pause, then 2.3 s back in time
    seen = compare(model, lib, seq)
    assert seen["frames"] == seen["compiled"] == len(seq)
    off = compare(model, lib, seq, chest_tau_s=0.0)
    assert off["frames"] == off["compiled"] == len(seq)
    smoothed, plain = UpperBodySolver(model, native=lib), UpperBodySolver(model, native=lib, chest_tau_s=0.0)
    a, b = np.zeros((), layouts.POSE), np.zeros((), layouts.POSE)
    differ = 0
    for r in seq:
        smoothed.solve(r, a)
        plain.solve(r, b)
        differ += not np.array_equal(a["quats"][0], b["quats"][0])
    assert differ > len(seq) // 2                          # the compiled path does smooth


@needs_model
@pytest.mark.parametrize("arm_swivel", [0.0, 0.25, 1.0])
def test_the_arm_swivel_equals_the_reference(model, lib, arm_swivel):
    """``upper_body.swivel`` in C (``swivel_arm``) and Python, off, shipped and all the way, on
    synthetic motion with bad input; and the compiled path does turn the arms."""
    recs = damaged(synthetic(600, 11, False), 12)
    seen = compare(model, lib, recs, arm_swivel=arm_swivel)
    assert seen["frames"] == len(recs) and seen["compiled"] > len(recs) // 3   # damaged ones run Python
    turned, plain = UpperBodySolver(model, native=lib, arm_swivel=arm_swivel), \
        UpperBodySolver(model, native=lib, arm_swivel=0.0)
    a, b = np.zeros((), layouts.POSE), np.zeros((), layouts.POSE)
    differ = 0
    sh = smpl.J["left_shoulder"]
    for r in recs[:200]:
        turned.solve(r, a)
        plain.solve(r, b)
        differ += not np.array_equal(a["quats"][sh], b["quats"][sh])
    assert (differ > 100) == (arm_swivel > 0.0)


class SwivelModel:
    """The shipped network with other swivel weights (None: the hand vote)."""

    def __init__(self, m: IKModel, weights) -> None:
        self.m, self.input_frame, self.swivel, self.hands = m, m.input_frame, weights, m.hands

    def run(self, x):
        return self.m.run(x)

    def bound(self, x, y):
        return self.m.bound(x, y)


@needs_model
@pytest.mark.parametrize("weights", ["hand vote", "random"])
def test_the_learned_swivel_equals_the_reference_for_any_weights(model, lib, weights):
    """The hand vote (a network without fitted weights) and random weights large enough that the
    turn is clipped at ``swivel.MAX_TURN`` on many frames: C and Python agree."""
    from virtooair.upper_body import swivel
    rng = np.random.default_rng(13)
    w = None if weights == "hand vote" else \
        {side: tuple(rng.normal(0, 0.6, swivel.N_WEIGHTS)) for side in ("left", "right")}
    m = SwivelModel(model, w)
    recs = damaged(synthetic(400, 14, False), 15)
    seen = compare(m, lib, recs)
    assert seen["frames"] == len(recs) and seen["compiled"] > len(recs) // 3
