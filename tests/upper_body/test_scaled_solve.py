"""Solving at the user's scale (issue 28, item 2): the calibration's skeleton
(``core.body_scale``), the hands on the controllers of a scaled body, the default body
untouched, bad calibrations never NaN."""
import math

import committed
import numpy as np
import pytest
from ik.helpers import random_poses

from virtooair import calibration
from virtooair.core import body_scale, fk, rig, smpl
from virtooair.evaluation import ik as evik
from virtooair.protocol.v1 import Flag
from virtooair.shm import layouts
from virtooair.sources.driver_synthetic import default_calibration, sample_records
from virtooair.training import body
from virtooair.training.dataset import virtual_vive
from virtooair.upper_body import assemble
from virtooair.upper_body.features import default_arm_span
from virtooair.upper_body.onnx_model import IKModel
from virtooair.upper_body.solver import UpperBodySolver

J = smpl.J
SPINE = [J["spine1"], J["spine2"], J["spine3"]]


@pytest.fixture(scope="module")
def model():
    return IKModel(committed.model("ik_upper.onnx"))


# ---- the skeleton from the calibration -------------------------------------------------

@pytest.mark.parametrize("span,hh", [(1.45, 1.5), (1.8, 1.75), (1.2, 2.35), (2.3, 0.95), (1.6, 1.62)])
def test_the_scaled_body_has_the_calibrated_span_and_head_height(span, hh):
    sc = body_scale.from_calibration(span, hh)
    off = body_scale.offsets(sc)
    assert body.arm_span(off) == pytest.approx(span, abs=1e-12)
    cal = evik.calibrate(off)                     # calibration.measure on its T-pose
    assert cal.arm_span == pytest.approx(span, abs=1e-12)
    assert cal.head_height == pytest.approx(hh, abs=1e-12)
    assert 0.5 < sc.height < 1.7 and 0.5 < sc.arm < 1.7
    # bone directions are the default body's (v1 rotations keep their meaning)
    d = np.linalg.norm(smpl.DEFAULT_OFFSETS, axis=-1)[1:]
    ratio = np.linalg.norm(off, axis=-1)[1:] / d
    assert np.allclose(off[1:], smpl.DEFAULT_OFFSETS[1:] * ratio[:, None], atol=1e-15)


def test_a_uniformly_scaled_person_is_recovered_exactly():
    for f in (0.85, 1.15):
        b = body.scaled(np.full(len(body.LIMB_GROUPS), f))
        sc = evik.calibrated_skeleton(b).scale
        assert sc.height == pytest.approx(f, abs=1e-6) and sc.arm == pytest.approx(f, abs=1e-6)


def test_the_default_calibration_is_the_default_body_bit_for_bit():
    span, hh = default_calibration()
    for s, h in ((span, hh), (float(np.float32(span)), float(np.float32(hh))), (default_arm_span(), 0.0),
                 (float(np.float32(default_arm_span())), 0.0), (0.0, 0.0)):
        sc = body_scale.from_calibration(s, h)
        assert sc.is_default, (s, h)
        assert assemble.skeleton(sc) is assemble.DEFAULT_SKELETON
    assert np.array_equal(body_scale.offsets(body_scale.DEFAULT), smpl.DEFAULT_OFFSETS)
    assert assemble.DEFAULT_SKELETON.arms is assemble.ARMS and assemble.DEFAULT_SKELETON.neck is assemble.NECK
    assert evik.calibrated_skeleton(smpl.DEFAULT_OFFSETS) is assemble.DEFAULT_SKELETON
    assert body_scale.describe(body_scale.from_calibration(span, hh)) == "solved on the default skeleton"
    assert "×1.091 (arm bones ×1.175)" in body_scale.describe(body_scale.from_calibration(1.8, 1.75))


@pytest.mark.parametrize("span,hh", [(0.0, 1.8), (float("nan"), 1.8), (5.0, 1.8), (-1.0, 1.8), (1e30, 1.8),
                                     (1.7, float("nan")), (1.7, float("inf")), (1.7, 0.0), (1.7, 9.0),
                                     (1.7, -1.0), (float("inf"), float("-inf"))])
def test_unusable_calibration_values_give_finite_factors(span, hh):
    sc = body_scale.from_calibration(span, hh)
    assert math.isfinite(sc.height) and math.isfinite(sc.arm) and sc.height > 0 and sc.arm > 0
    if not body_scale.usable(hh, calibration.HEAD_HEIGHT_RANGE):
        assert sc.height == 1.0
    if not body_scale.usable(span, calibration.ARM_SPAN_RANGE):
        assert sc.arm == sc.height                 # the arms follow the height
    assert np.all(np.isfinite(body_scale.offsets(sc)))


# ---- the solve -------------------------------------------------------------------------

def scaled_records(off: np.ndarray, n: int, seed: int) -> tuple[list[np.ndarray], object]:
    """Tracker samples of random poses of body ``off``, carrying its calibration."""
    data = random_poses(n, seed=seed)
    sig = virtual_vive(data.root, data.local, off)
    cal = evik.calibrate(off)
    out = []
    for i in range(n):
        r = np.zeros((), layouts.TRACKER_SAMPLE)
        r["t_sample"] = i * 11_111_111
        r["dev_valid"][:3] = 1
        r["dev_pos"][0], r["dev_rot"][0] = sig.hmd_pos[i], sig.hmd_rot[i]
        r["dev_pos"][1:3], r["dev_rot"][1:3] = sig.ctrl_pos[i], sig.ctrl_rot[i]
        r["arm_span"], r["head_height"] = cal.arm_span, cal.head_height
        r["flags"] = int(Flag.CALIBRATED)
        out.append(r)
    return out, sig


def record_fk(rec: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Joint positions of a POSE record on body ``off``, its torso below spine3 the default
    one (the record's rigid stand-in, which the fusion re-parents)."""
    o = off.copy()
    o[SPINE] = smpl.DEFAULT_OFFSETS[SPINE]
    return fk.forward_kinematics(rec["root"], rec["quats"].astype(np.float64), o)[0]


@pytest.mark.parametrize("native_on", [False, True])
@pytest.mark.parametrize("scale", [body_scale.BodyScale(1.1, 1.15), body_scale.BodyScale(0.88, 0.85)])
def test_hands_reach_the_controllers_of_a_scaled_body(model, native_on, scale):
    from virtooair import native
    off = body_scale.offsets(scale)
    records, sig = scaled_records(off, 300, seed=11)
    solver = UpperBodySolver(model, native=native.load("on") if native_on else None)
    out = np.zeros((), layouts.POSE)
    sk = solver.skeleton_of(float(records[0]["arm_span"]), float(records[0]["head_height"]))
    assert abs(sk.scale.arm - scale.arm) < 1e-6 and abs(sk.scale.height - scale.height) < 1e-6
    err_user, err_default, head = [], [], []
    for r in records:
        info = solver.solve(r, out)
        assert not info.errors and not info.held and not info.bad_span
        assert np.all(np.isfinite(out["root"])) and np.all(np.isfinite(out["quats"]))
        t = assemble.device_targets(r["dev_pos"][0], r["dev_rot"][0], r["dev_pos"][1:3], r["dev_rot"][1:3])
        on_user, on_default = record_fk(out, off), record_fk(out, smpl.DEFAULT_OFFSETS)
        head.append(np.linalg.norm(on_user[J["head"]] - t.head_pos))
        for side in ("left", "right"):
            if side in info.unreachable or side in info.not_converged:
                continue
            w = J[f"{side}_wrist"]
            err_user.append(np.linalg.norm(on_user[w] - t.wrist_pos[side]))
            err_default.append(np.linalg.norm(on_default[w] - t.wrist_pos[side]))
    # the true body's poses: reachable but for near-straight arms (about 5 %, as on the default body)
    assert len(err_user) > 0.9 * 2 * len(records)
    assert max(err_user) < 1e-3 and max(head) < 1e-3       # CCD tol 0.5 mm (+ float32 quats)
    assert np.median(err_default) > 0.02                   # on the default arms they would be off


def test_the_solve_follows_a_new_calibration(model):
    """A recalibration mid-session (another user) switches the skeleton at once, in C too."""
    from virtooair import native
    lib = native.load("on")
    ref, com = UpperBodySolver(model), UpperBodySolver(model, native=lib)
    sets = []
    set_skeleton = com._kernel.set_skeleton

    def counted(sk, span, hh):
        sets.append((float(span), float(hh)))
        set_skeleton(sk, span, hh)
    com._kernel.set_skeleton = counted
    a, b = np.zeros((), layouts.POSE), np.zeros((), layouts.POSE)
    recs = sample_records(60, 3, False)
    for i, r in enumerate(recs):
        if i >= 20:
            r["arm_span"], r["head_height"] = (1.8, 1.85) if i < 40 else (1.4, 1.5)
        ref.solve(r, a)
        com.solve(r, b)
        assert a.tobytes() == b.tobytes() or np.max(np.abs(a["quats"] - b["quats"])) <= 1e-6
        want = ref.skeleton_of(float(r["arm_span"]), float(r["head_height"]))
        assert (want is assemble.DEFAULT_SKELETON) == (i < 20)
        np.testing.assert_array_equal(com._kernel.params["arm"][0]["offsets"][:3], want.arms["left"].offsets)
    assert len(sets) == 3                          # once per calibration, not per sample


def test_bad_spans_solve_on_the_default_body_and_never_nan(model):
    from virtooair import native
    for lib in (None, native.load("on")):
        solver = UpperBodySolver(model, native=lib)
        out = np.zeros((), layouts.POSE)
        for k, r in enumerate(sample_records(40, 5, False)):
            r["arm_span"] = [np.nan, np.inf, 5.0, -1.0, 1e30, 0.0, 1.3, 2.3][k % 8]
            r["head_height"] = [np.nan, 0.0, 9.0, -np.inf, 1.7, 2.4, 0.9, 1e-30][k % 8]
            info = solver.solve(r, out)
            assert not info.held
            assert np.all(np.isfinite(out["root"])) and np.all(np.isfinite(out["quats"]))
            span = float(r["arm_span"])
            if span != 0.0 and not body_scale.usable(span, calibration.ARM_SPAN_RANGE):
                assert info.bad_span and out["flags"] & Flag.DEGRADED
                assert solver.skeleton_of(span, float(r["head_height"])) is assemble.DEFAULT_SKELETON


def test_rig_head_height_is_the_scaled_bodys_reference():
    """The default body's calibration is what body_scale inverts (one reference height)."""
    assert default_calibration()[1] == pytest.approx(rig.default_head_height(), abs=1e-12)
    assert evik.calibrate(smpl.DEFAULT_OFFSETS).head_height == pytest.approx(rig.default_head_height(), abs=1e-12)
