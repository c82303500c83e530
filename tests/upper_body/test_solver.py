"""Upper-body solver and stage: accuracy against ground truth on synthetic motion, bad
input (NaN, non-unit/zero quaternions, lost controller, bad arm span, out of reach),
missing/corrupt model."""
import numpy as np
import pytest

import committed

from virtooair import config
from virtooair.core import fk, quat, smpl
from virtooair.fusion.compose import compose_upper
from virtooair.upper_body import features
from virtooair.upper_body.onnx_model import IKModel
from virtooair.protocol.v1 import Flag, JointSource as S
from virtooair.shm import layouts
from virtooair.sources.driver_synthetic import SyntheticSource
from virtooair.stages.base import StageConfigError
from virtooair import model_files as paths
from virtooair.upper_body.solver import ARM_JOINTS, ESTIMATED, UpperBodySolver

J = smpl.J
MODEL = paths.model_path("ik_upper.onnx")
@pytest.fixture(autouse=True)
def _committed_model():
    """A missing committed model fails every test here (tests/committed.py)."""
    committed.model("ik_upper.onnx")


@pytest.fixture(scope="module")
def model():
    return IKModel(MODEL)


def samples(n, seed=0, every=3):
    src = SyntheticSource(seed)
    out = []
    for i in range(n * every):
        r = np.zeros((), layouts.TRACKER_SAMPLE)
        src.read(r, 0)
        src.idle()
        if i % every == 0:
            out.append(r)
    return out


def solve(solver, rec):
    out = np.zeros((), layouts.POSE)
    info = solver.solve(rec, out)
    return out, info


def test_accuracy_against_ground_truth(model):
    solver = UpperBodySolver(model)
    pos_err, rot_err, hands_ok = [], [], []
    for r in samples(60, seed=3, every=4):
        out, info = solve(solver, r)
        assert not info.errors and not info.held
        p = compose_upper(r, out)
        gp, gr = fk.forward_kinematics(p.root, p.quats)
        gt, gtr = fk.forward_kinematics(r["gt_root"], r["gt_quats"])
        e = np.linalg.norm(gp - gt, axis=-1)
        pos_err.append(e)
        rot_err.append(np.rad2deg(quat.geodesic_angle(gr[J["spine3"]], gtr[J["spine3"]])))
        hands_ok.append(max(e[J["left_wrist"]], e[J["right_wrist"]]) <= 1e-3 or bool(info.not_converged))
        assert set(np.unique(p.src[list(ESTIMATED)])) <= {S.LEARNED_IK, S.CCD, S.HEADSET, S.CONTROLLER}
        assert p.flags & Flag.GROUND_TRUTH          # the lower body is the synthetic ground truth
    pos_err = np.array(pos_err)
    assert np.all(pos_err[:, J["head"]] < 1e-3)     # head exactly under the headset
    assert np.mean(hands_ok) == 1.0                 # hands on the controllers (≤ 1 mm) whenever CCD converged
    assert np.mean(pos_err[:, [J["left_wrist"], J["right_wrist"]]] <= 1e-3) >= 0.95
    assert np.mean(pos_err[:, [J["left_elbow"], J["right_elbow"]]]) < 0.10
    # spine3's world rotation (the network's, measured ≈ 10°).  Local arm rotations are not
    # asserted: the synthetic motion is not CMU-like (collars never move) and shoulder twist
    # is unobservable from hand positions; joint positions above are what users see.
    assert np.mean(rot_err) < 20.0, np.mean(rot_err)


def test_output_is_self_consistent_pose_with_sources(model):
    r = samples(1)[0]
    out, _ = solve(UpperBodySolver(model), r)
    assert out["valid"].sum() == len(ESTIMATED) and out["t_sample"] == r["t_sample"]
    assert np.allclose(np.linalg.norm(out["quats"], axis=-1), 1.0, atol=1e-5)
    assert out["src"][J["head"]] == S.HEADSET and out["src"][J["left_wrist"]] == S.CONTROLLER
    assert out["src"][J["spine3"]] == S.LEARNED_IK
    gp, _ = fk.forward_kinematics(out["root"], out["quats"])
    assert np.linalg.norm(gp[J["head"]] - fk.forward_kinematics(r["gt_root"], r["gt_quats"])[0][J["head"]]) < 1e-3


def test_lower_body_fallback_without_ground_truth(model):
    r = samples(1)[0]
    out, _ = solve(UpperBodySolver(model), r)
    r["has_gt"] = 0
    p = compose_upper(r, out)
    assert p.flags & Flag.LEGS_FALLBACK and not p.flags & Flag.GROUND_TRUTH
    assert p.src[J["left_knee"]] == S.FALLBACK and p.conf[J["left_knee"]] == 0
    gp, _ = fk.forward_kinematics(p.root, p.quats)
    gt, _ = fk.forward_kinematics(r["gt_root"], r["gt_quats"])
    assert np.linalg.norm(gp[J["left_wrist"]] - gt[J["left_wrist"]]) < 2e-3   # hands stay on the controllers
    assert abs(gp[J["pelvis"], 1] - gt[J["pelvis"], 1]) < 0.15


@pytest.mark.parametrize("bad", ["nan", "inf", "zero_quat", "non_unit", "invalid"])
def test_bad_headset_holds_last_pose_with_decaying_confidence(model, bad):
    solver = UpperBodySolver(model, hold_decay_s=0.5)
    recs = samples(3)
    good, _ = solve(solver, recs[0])
    r = recs[1].copy()
    r["t_sample"] = recs[0]["t_sample"] + 250_000_000
    if bad == "nan":
        r["dev_pos"][0, 1] = np.nan
    elif bad == "inf":
        r["dev_pos"][0, 0] = np.inf
    elif bad == "zero_quat":
        r["dev_rot"][0] = 0
    elif bad == "non_unit":
        r["dev_rot"][0] *= 3.0
    else:
        r["dev_valid"][0] = 0
    out, info = solve(solver, r)
    assert info.held and out["flags"] & Flag.STALE_INPUT and out["flags"] & Flag.DEGRADED
    v = out["valid"].astype(bool)
    assert np.all(out["src"][v] == S.HELD)
    assert np.allclose(out["conf"][v], np.exp(-0.5), atol=1e-3)
    assert np.array_equal(out["quats"], good["quats"])
    assert out["t_sample"] == r["t_sample"]                     # this sample's frame, flagged stale
    assert bool(info.errors) == (bad != "invalid")


def test_slightly_non_unit_quaternion_is_renormalised(model):
    r = samples(1)[0]
    r["dev_rot"][1] *= 1.05
    out, info = solve(UpperBodySolver(model), r)
    assert not info.held and not info.held_hands


def test_nothing_to_hold_yet_gives_invalid_record(model):
    r = samples(1)[0]
    r["dev_valid"][0] = 0
    out, info = solve(UpperBodySolver(model), r)
    assert info.held and out["valid"].sum() == 0
    p = compose_upper(r, out)                      # fusion falls back to the sample (ground truth here)
    assert p.flags & Flag.DEGRADED and np.all(np.isfinite(p.quats))


def test_lost_controller_holds_hand_relative_to_headset(model):
    solver = UpperBodySolver(model, hold_decay_s=0.5)
    recs = samples(3)
    solve(solver, recs[0])
    r = recs[1].copy()
    r["dev_valid"][layouts.LEFT] = 0
    r["dev_pos"][layouts.LEFT] = np.nan
    r["t_sample"] = recs[0]["t_sample"] + 100_000_000
    out, info = solve(solver, r)
    assert info.held_hands == ("left",) and out["flags"] & Flag.DEGRADED
    assert all(out["src"][j] == S.HELD for j in ARM_JOINTS["left"])
    assert np.allclose(out["conf"][list(ARM_JOINTS["left"])], np.exp(-0.2), atol=1e-3)
    assert out["src"][J["right_wrist"]] == S.CONTROLLER and out["conf"][J["right_wrist"]] == 1.0
    assert np.all(np.isfinite(out["quats"]))


def test_never_seen_controller_hangs_arm(model):
    r = samples(1)[0]
    r["dev_valid"][layouts.RIGHT] = 0
    out, info = solve(UpperBodySolver(model), r)
    assert info.held_hands == ("right",)
    assert out["src"][J["right_wrist"]] == S.FALLBACK and out["conf"][J["right_wrist"]] == 0
    gp, _ = fk.forward_kinematics(out["root"], out["quats"])
    assert gp[J["right_wrist"], 1] < gp[J["right_shoulder"], 1] - 0.3      # hanging, not a T


@pytest.mark.parametrize("span", [3.0, 0.5, float("nan")])
def test_arm_span_out_of_range_is_flagged_and_defaulted(model, span):
    r = samples(1)[0]
    r["arm_span"] = span
    out, info = solve(UpperBodySolver(model), r)
    assert info.bad_span and info.errors and out["flags"] & Flag.DEGRADED and not out["flags"] & Flag.CALIBRATED
    assert out["valid"].sum() == len(ESTIMATED)


def test_out_of_reach_goes_straight_and_is_flagged(model):
    r = samples(1)[0]
    r["dev_pos"][layouts.RIGHT] = r["dev_pos"][layouts.HMD] + np.array([-2.0, 0.0, 0.0])
    out, info = solve(UpperBodySolver(model), r)
    assert out["flags"] & Flag.RIGHT_OUT_OF_REACH and not out["flags"] & Flag.LEFT_OUT_OF_REACH
    assert info.unreachable == ("right",)
    gp, _ = fk.forward_kinematics(out["root"], out["quats"])
    arm = gp[J["right_wrist"]] - gp[J["right_shoulder"]]
    tgt = r["dev_pos"][layouts.RIGHT] - gp[J["right_shoulder"]]
    ang = np.degrees(np.arccos(arm @ tgt / np.linalg.norm(arm) / np.linalg.norm(tgt)))
    assert ang < 10.0


def _stage(tmp_path, model_value):
    from virtooair.stages.upper_body import UpperBodyStage
    cfg = config.from_dict({"upper_body": {"model": str(model_value)}})
    st = UpperBodyStage.__new__(UpperBodyStage)
    st.cfg, st.log = cfg, __import__("logging").getLogger("t")
    st.topology = __import__("virtooair.pipeline").pipeline.resolve(cfg)
    return st


def test_missing_model_is_a_configuration_error(tmp_path):
    with pytest.raises(StageConfigError, match="not found"):
        _stage(tmp_path, tmp_path / "nope.onnx").load()


def test_corrupt_model_is_a_configuration_error(tmp_path):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x08\x07garbage" * 10)
    with pytest.raises(StageConfigError, match="cannot be loaded"):
        _stage(tmp_path, bad).load()


def test_ccd_stays_close_to_the_network_and_never_flips_elbows(model):
    """CCD's own change (the arm swivel off: its turn is meant to leave the network's shoulder,
    ``tests/upper_body/test_swivel.py`` bounds it)."""
    from virtooair.upper_body import assemble
    from virtooair.ik import chain as ch
    solver = UpperBodySolver(model, arm_swivel=0.0)
    worst = 0.0
    for r in samples(40, seed=5, every=5):
        out, info = solve(solver, r)
        x, h = model.build_inputs(r["dev_pos"][0], r["dev_rot"][0], r["dev_pos"][1:3], r["dev_rot"][1:3],
                                  float(r["arm_span"]))
        t = assemble.device_targets(r["dev_pos"][0], r["dev_rot"][0], r["dev_pos"][1:3], r["dev_rot"][1:3])
        net = assemble.from_network(model.predict(x), h, t).local
        for side in ("left", "right"):
            e = J[f"{side}_elbow"]
            f = ch.flexion(out["quats"][e].astype(np.float64), ch.HINGE_AXIS[side])
            assert -1e-3 <= f <= ch.ELBOW_MAX_FLEX + 1e-3
            for j in ARM_JOINTS[side][:3]:
                worst = max(worst, float(np.rad2deg(quat.geodesic_angle(out["quats"][j], net[j]))))
    # measured on this motion: the paper-input ensemble4r 62°, ensemble4rh (the hands) 77° — the
    # synthetic wrists are not CMU-like and the hands network's raw arms lean on them; after CCD
    # and the swivel both place the elbows 59 mm from the truth (models/ik_upper.md)
    assert worst < 90.0, worst


def test_trackers_pass_through_with_the_upper_body(model):
    r = samples(1)[0]
    r["dev_valid"][3], r["dev_role"][3] = 1, layouts.TRACKER_ROLES.index("left_foot")
    r["dev_pos"][3] = (0.1, 0.05, 0.2)
    out, _ = solve(UpperBodySolver(model), r)
    p = compose_upper(r, out)
    assert set(p.trackers) == {"left_foot"} and np.allclose(p.trackers["left_foot"][:3], (0.1, 0.05, 0.2))


def test_fusion_input_pairs_results_with_samples_and_survives_lapped_samples(model):
    import uuid
    from virtooair.fusion.inputs import UpperInput
    from virtooair.shm.ring import Ring
    name = "vt_t-" + uuid.uuid4().hex[:8]
    tracker = Ring.create(name + "_tracker", layouts.TRACKER_SAMPLE, 4)
    upper = Ring.create(name + "_upper", layouts.POSE, 4)
    try:
        inp = UpperInput(upper, tracker)
        solver = UpperBodySolver(model)
        recs = samples(8)
        seqs = []
        for r in recs:                             # 8 samples into 4 slots: the first ones are lapped
            r["dev_valid"][4], r["dev_role"][4] = 1, layouts.TRACKER_ROLES.index("hip")
            seqs.append(tracker.write(r))
        for s in (seqs[0], seqs[-1]):
            out = np.zeros((), layouts.POSE)
            solver.solve(recs[s - 1], out)
            out["input_seq"] = s
            upper.write(out)
        got = [inp.next(0.05) for _ in range(2)]
        lapped, fresh = got[0][1], got[1][1]
        assert lapped.trackers == {} and lapped.src[J["spine3"]] == S.LEARNED_IK     # no sample: no crash
        assert "hip" in fresh.trackers and fresh.flags & Flag.GROUND_TRUTH
    finally:
        for r in (tracker, upper):
            r.unlink()
            r.close()
