"""The metrics of `eval ik`, `eval legs` and `eval legs --images` on constructed cases whose
value is known by hand: positions offset by a known distance, one joint rotated by a known
angle, a foot sliding at a known speed while the truth has it planted, a cubic and a
sinusoid whose jerk is known, a point set whose best similarity fit is known.

Every expected number below is worked out in the comment beside it, never by the code
under test.  tests/evaluation/test_eval_cli_known.py runs the real commands on generated
BVH files with known answers."""
from __future__ import annotations

import math

import numpy as np
import pytest
from virtooair.core import fk, quat, smpl
from virtooair.evaluation import ik as ev_ik
from virtooair.evaluation import legs as ev_legs
from virtooair.evaluation import legs_metrics as M
from virtooair.evaluation import pose_metrics as pm
from virtooair.upper_body import assemble as asm

J = smpl.J
FPS = 90.0


def _axis_angle(axis, deg):
    return quat.from_axis_angle(np.asarray(axis, float) / np.linalg.norm(axis), np.deg2rad(deg))


# ------------------------------------------------------------------ PA-MPJPE and friends
def test_pa_mpjpe_of_a_rectangle_against_a_square_is_three_tenths():
    # gt: the square (±1, 0), (0, ±1); pred: the rectangle (±1, 0), (0, ±2).  By symmetry the
    # best rotation is the identity and t = 0; the best scale is tr(gt^T pred) / |pred|^2
    # = (1 + 1 + 2 + 2) / (1 + 1 + 4 + 4) = 0.6, so the aligned points are (±0.6, 0) and
    # (0, ±1.2): errors 0.4, 0.4, 0.2, 0.2, mean 0.3.
    gt = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]])
    pred = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 2, 0], [0, -2, 0]])
    assert pm.pa_mpjpe(pred, gt) == pytest.approx(0.3, abs=1e-12)
    # PA-MPJPE ignores any similarity applied to the prediction ...
    r = quat.to_matrix(_axis_angle([0.2, -1.0, 0.4], 123.0))
    assert pm.pa_mpjpe(3.7 * pred @ r.T + [5.0, -2.0, 0.5], gt) == pytest.approx(0.3, abs=1e-12)
    # ... and is in the ground truth's units: the truth twice as big, errors twice as big.
    assert pm.pa_mpjpe(pred, 2.0 * gt) == pytest.approx(0.6, abs=1e-12)


def test_pa_mpjpe_of_a_collapsed_prediction_is_the_truths_mean_radius():
    # Every predicted joint at one point: no scale helps, the aligned set is the truth's
    # centroid, and the error is the mean distance of the truth's joints from it: here
    # three joints at 1 m and one at 3 m from the centroid -> 1.5.
    gt = np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1], [-1, -1, -1]])
    gt = gt - gt.mean(0)
    expect = float(np.mean(np.linalg.norm(gt, axis=1)))
    assert pm.pa_mpjpe(np.zeros((4, 3)), gt) == pytest.approx(expect, abs=1e-12)


def test_fit_rotation_and_angle_on_known_rotations():
    pts = np.array([[1.0, 0, 0], [0, 2, 0], [0, 0, 3], [-1, -2, -3.0]])
    r = quat.to_matrix(_axis_angle([0, 0, 1], 90.0))        # x -> y
    assert np.allclose(pm.fit_rotation(pts, pts @ r.T), r, atol=1e-12)
    assert np.allclose(r @ [1.0, 0, 0], [0, 1, 0], atol=1e-12)
    assert pm.angle_deg(np.array([1.0, 0, 0]), np.array([0.5, math.sqrt(3) / 2, 0])) == pytest.approx(60.0)
    assert pm.angle_deg(np.array([1.0, 0, 0]), np.array([-2.0, 0, 0])) == pytest.approx(180.0)


# ------------------------------------------------------------------ jerk (the jitter metric)
def test_jerk_of_a_cubic_is_six_times_its_coefficient():
    # x(t) = c t^3 has jerk 6c everywhere, and the third difference of a cubic is exact.
    t = np.arange(40) / FPS
    c = 0.7
    pos = np.zeros((40, 3, 3))
    pos[:, :, 0] = (c * t ** 3)[:, None]
    s, n = M.jerk_sum(pos, FPS)
    assert n == (40 - 3) * 3
    assert s / n == pytest.approx(6 * c, rel=1e-6)


def test_jerk_of_a_sinusoid():
    # x = A sin(w t): |jerk| = A w^3 |cos(w t)|, mean over whole periods A w^3 2/pi.  Sampled,
    # the third difference is exactly -8 A sin^3(w h / 2) cos(w (t + 3h/2)) / h^3.
    a, f = 0.02, 2.0
    w, h = 2 * np.pi * f, 1 / FPS
    n_frames = int(FPS / f) * 5 + 3                        # 5 whole periods of jerk samples
    t = np.arange(n_frames) * h
    pos = np.zeros((n_frames, 1, 3))
    pos[:, 0, 1] = a * np.sin(w * t)
    s, n = M.jerk_sum(pos, FPS)
    exact = np.abs(-8 * a * np.sin(w * h / 2) ** 3 * np.cos(w * (t[:-3] + 1.5 * h))) / h ** 3
    assert s / n == pytest.approx(exact.mean(), rel=1e-9)
    assert s / n == pytest.approx(a * w ** 3 * 2 / np.pi, rel=5e-3)   # sampling at 90 Hz costs < 0.5 %
    assert M.jerk_sum(pos[:3], FPS) == (0.0, 0)            # fewer than 4 frames: no jerk


# ------------------------------------------------------------------ foot plant and speed
def _standing(frames: int, speed=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(T, 24, 3) rest-pose positions gliding at ``speed`` m/s."""
    pos, _ = fk.forward_kinematics(np.array([0.0, 0.95, 0.0]), quat.identity((24,)))
    t = np.arange(frames)[:, None, None] / FPS
    return pos[None] + np.asarray(speed)[None, None] * t


def test_planted_and_foot_speed_on_known_motions():
    slow = _standing(30, (0.05, 0.0, 0.0))                # 5 cm/s < 10 cm/s: planted
    fast = _standing(30, (0.15, 0.0, 0.0))                # 15 cm/s: not planted
    assert M.planted(slow, FPS).all() and not M.planted(fast, FPS).any()
    assert np.allclose(M.foot_speed(fast, FPS), 0.15, atol=1e-12)
    lifted = slow.copy()
    lifted[10:20, M.FEET[0], 1] += 0.06                   # left foot 6 cm above its lowest: > 5 cm
    p = M.planted(lifted, FPS)
    assert not p[10:20, 0].any() and p[:10, 0].all() and p[20:, 0].all() and p[:, 1].all()
    # vertical motion is not skating: speed is horizontal only
    assert np.allclose(M.foot_speed(lifted, FPS)[11:20, 0], 0.05, atol=1e-12)


# ------------------------------------------------------------------ eval legs' system rows
def _row(p, q, gt, gt_local, view=None):
    a = ev_legs.SystemAcc()
    view = np.ones(len(gt), bool) if view is None else view
    ev_legs._score(a, p, q, gt, gt_local[:, 0], gt_local, view, FPS, "walk")
    return ev_legs.summarize_row(a)


def _gt(frames=60):
    """A truth that moves (cubic glide, so its jerk is known: 6 c), feet planted."""
    t = np.arange(frames) / FPS
    gt = _standing(frames)
    gt[:, :, 0] += (0.5 * t ** 3)[:, None]                 # jerk 3 m/s^3 on every joint
    local = np.repeat(quat.identity((1, 24)), frames, 0)
    return gt, local


def test_system_row_of_a_known_offset():
    gt, local = _gt()
    d = np.array([0.0, 0.03, 0.04])                        # |d| = 5 cm = 50 mm, on every joint
    row = _row(gt + d, local, gt, local)
    for kind in ev_legs.JOINT_TYPES:
        assert row[kind]["mean"] == pytest.approx(50.0) and row[kind]["p95"] == pytest.approx(50.0)
    assert row["rot_deg"] == 0.0 and row["pelvis_deg"] == 0.0
    assert row["jitter_ratio"] == pytest.approx(1.0)      # an offset does not change the jerk
    assert row["by_type"]["walk"]["knee"] == pytest.approx(50.0)
    assert row["by_type"]["walk"]["samples"] == 2 * 60


def test_system_row_of_one_rotated_joint_and_a_turned_pelvis():
    gt, local = _gt()
    q = local.copy()
    q[:, J["left_knee"]] = _axis_angle([1, 0, 0], 30.0)
    q[:, 0] = _axis_angle([0, 1, 0], 10.0)
    row = _row(gt, q, gt, local)
    assert row["rot_deg"] == pytest.approx(30.0 / len(smpl.LOWER_BODY), abs=0.01)   # 1 of 8 leg joints
    assert row["pelvis_deg"] == pytest.approx(10.0, abs=0.01)
    assert row["knee"]["mean"] == 0.0


def test_jitter_ratio_of_a_trajectory_twice_as_large_is_two():
    gt, local = _gt()
    row = _row(2.0 * gt, local, gt, local)                # jerk 6 m/s^3 against the truth's 3
    assert row["jitter_ratio"] == pytest.approx(2.0)


def test_jitter_ratio_of_an_added_tremor():
    # truth: the cubic glide (jerk 3 m/s^3 along x on the 9 scored joints); estimate: plus a
    # 2 cm, 6 Hz tremor along y on every joint.  The jerks are orthogonal, so per sample
    # |jerk| = sqrt(3^2 + tremor^2), tremor from the exact sampled formula (test above).
    frames = 90
    gt, local = _gt(frames)
    a, w, h = 0.02, 2 * np.pi * 6.0, 1 / FPS
    t = np.arange(frames) * h
    p = gt.copy()
    p[:, :, 1] += (a * np.sin(w * t))[:, None]
    trem = np.abs(8 * a * np.sin(w * h / 2) ** 3 * np.cos(w * (t[:-3] + 1.5 * h))) / h ** 3
    expect = np.sqrt(3.0 ** 2 + trem ** 2).mean() / 3.0
    assert _row(p, local, gt, local)["jitter_ratio"] == pytest.approx(expect, abs=0.006)   # rounded to 2 dp


def test_foot_skating_of_a_foot_sliding_while_the_truth_is_planted():
    gt, local = _gt()
    gt = _standing(60)                                     # the truth stands still: both feet planted
    p = gt.copy()
    t = np.arange(60) / FPS
    p[:, M.FEET[0], 2] += 0.2 * t                          # the estimated left foot slides at 20 cm/s
    row = _row(p, local, gt, local)
    # mean over both feet and all planted frames: (20 + 0) / 2 = 10 cm/s; the truth's own 0
    assert row["skate_cm_s"] == pytest.approx(10.0)
    assert row["skate_gt_cm_s"] == 0.0
    # frames where the person is out of view are not scored at all
    view = np.zeros(60, bool)
    view[:30] = True
    p2 = p.copy()
    p2[30:, M.FEET[1], 0] += 5.0 * t[30:, None].ravel()    # wild, but unseen
    assert _row(p2, local, gt, local, view)["skate_cm_s"] == pytest.approx(10.0)


def test_foot_skating_ignores_frames_where_the_truth_moves_the_foot():
    gt = _standing(60, (0.5, 0.0, 0.0))                    # walking pace: never planted
    local = np.repeat(quat.identity((1, 24)), 60, 0)
    row = _row(gt + [0.0, 0.0, 0.0], local, gt, local)
    assert row["skate_cm_s"] is None and row["skate_gt_cm_s"] is None


# ------------------------------------------------------------------ eval ik's MPJPE / MPJRE
@pytest.fixture(scope="module")
def ik_data(tmp_path_factory):
    """A generated BVH take (known SMPL poses), loaded the way `eval ik` loads it."""
    from mocap import bvh_gen
    from virtooair.training import dataset
    d = tmp_path_factory.mktemp("ikmocap")
    (d / "actor").mkdir()
    root, local = bvh_gen.random_pose(12, seed=4)
    bvh_gen.write(d / "actor" / "take.bvh", bvh_gen.Layout(units=100.0), root, local)
    return dataset.load_cached(d, d / "cache")


def _truth_with(data, joint: str, delta: np.ndarray):
    """A method that returns the true local rotations with ``joint`` turned by ``delta``
    (local = true local * delta)."""
    def method(f, prev):
        loc = data.local[f.index].copy()
        loc[J[joint]] = quat.mul(loc[J[joint]], delta)
        return asm.UpperBody(f.s3_pos, f.s3_rot, loc)
    return method


def test_ik_mpjre_and_mpjpe_of_the_truth_are_zero(ik_data):
    row = ev_ik.run_method("truth", _truth_with(ik_data, "left_elbow", quat.identity()), ik_data,
                           ik_data.signals())
    assert row.mpjpe_mm == pytest.approx(0.0, abs=1e-6) and row.mpjre_deg == pytest.approx(0.0, abs=1e-5)


def test_ik_one_elbow_turned_by_a_known_angle(ik_data):
    # left elbow turned 40 deg about an axis perpendicular to the forearm (the wrist's offset):
    # MPJRE of that joint 40 deg, of the others 0, mean over the 10 joints 4 deg; only the
    # wrist moves, by the chord 2 L sin(20 deg) with L the forearm length.
    fore = smpl.DEFAULT_OFFSETS[J["left_wrist"]]
    axis = np.cross(fore, [0.0, 1.0, 0.0])
    row = ev_ik.run_method("elbow", _truth_with(ik_data, "left_elbow", _axis_angle(axis, 40.0)), ik_data,
                           ik_data.signals())
    chord_mm = 2 * np.linalg.norm(fore) * np.sin(np.deg2rad(20.0)) * 1000
    assert row.per_joint_mpjre_deg["left_elbow"] == pytest.approx(40.0, abs=1e-4)
    assert row.mpjre_deg == pytest.approx(4.0, abs=1e-5)
    assert row.per_joint_mpjpe_mm["left_wrist"] == pytest.approx(chord_mm, abs=1e-6)
    assert row.mpjpe_mm == pytest.approx(chord_mm / len(asm.EVAL_JOINTS), abs=1e-6)
    others = [j for j in asm.EVAL_JOINTS if j != "left_elbow"]
    assert max(row.per_joint_mpjre_deg[j] for j in others) < 1e-5
    assert max(row.per_joint_mpjpe_mm[j] for j in asm.EVAL_JOINTS if j != "left_wrist") < 1e-6


def test_ik_mpjre_is_the_same_for_q_and_minus_q(ik_data):
    # q and -q are one rotation: the error of a 180-deg twist is 180, of its negation too.
    m = _truth_with(ik_data, "right_shoulder", -_axis_angle([1, 0, 0], 180.0))
    row = ev_ik.run_method("flip", m, ik_data, ik_data.signals())
    assert row.per_joint_mpjre_deg["right_shoulder"] == pytest.approx(180.0, abs=1e-4)
    m0 = _truth_with(ik_data, "right_shoulder", -quat.identity())
    assert ev_ik.run_method("neg", m0, ik_data, ik_data.signals()).mpjre_deg == pytest.approx(0.0, abs=1e-5)


def test_root_row_of_a_known_offset_and_turn():
    # spine3 placed 3 cm off and turned 25 deg: 30 mm and 25 deg.
    n = 5
    gp = np.zeros((n, 3))
    gr = quat.identity((n,))
    r = ev_ik._root_row("x", gp + [0.0, 0.0, 0.03], np.repeat(_axis_angle([0, 0, 1], 25.0)[None], n, 0), gp, gr)
    assert r["spine3_pos_mm"] == pytest.approx(30.0) and r["spine3_mpjre_deg"] == pytest.approx(25.0)


def test_joint_table_statistics_and_units():
    # errors 1, 2, ..., 100 mm (stored in metres): mean = median = 50.5 mm; p95 by linear
    # interpolation at rank 0.95 * 99 = 94.05 -> 95 + 0.05 = 95.05 mm.  Confidence: 30 of the
    # 100 samples at >= 0.5 -> confident fraction 0.3, mean error over them (71..100) 85.5 mm.
    acc = ev_legs.Accumulator()
    e = np.arange(1, 101) / 1000.0
    conf = np.zeros(100)
    conf[70:] = 0.5
    for kind in ev_legs.JOINT_TYPES:
        acc.pos_camera[kind].append(2 * e)
        acc.pos_fused[kind].append(e)
        acc.pos_stage[kind].append(e[:50])
        acc.rot[kind].append(np.full(100, 12.5))
        acc.conf[kind].append(conf)
    j = ev_legs.summarize(acc)["joints"]["knee"]
    assert j["pos_fused_mm"] == {"mean": 50.5, "median": 50.5, "p95": 95.05}
    assert j["pos_camera_mm"]["mean"] == 101.0
    assert j["pos_stage_mm"]["mean"] == 25.5                  # 1..50 mm
    assert j["confident_fraction"] == 0.3 and j["pos_fused_confident_mm"] == 85.5
    assert j["rot_deg"] == {"mean": 12.5, "median": 12.5}
    assert j["paper_mm"] == ev_legs.PAPER_MM["knee"]


def test_per_motion_type_means_weight_every_sample():
    # a walk window with 10 mm errors (60 frames) and a run window with 40 mm errors (30 frames):
    # per type 10 and 40 mm; the row's overall mean is sample-weighted: (60*10 + 30*40) / 90 = 20 mm.
    a = ev_legs.SystemAcc()
    for frames, err, mtype in ((60, 0.01, "walk"), (30, 0.04, "run")):
        gt, local = _gt(frames)
        ev_legs._score(a, gt + [err, 0.0, 0.0], local, gt, local[:, 0], local, np.ones(frames, bool), FPS, mtype)
    row = ev_legs.summarize_row(a)
    assert row["by_type"]["walk"]["foot"] == pytest.approx(10.0) and row["by_type"]["run"]["foot"] == pytest.approx(40.0)
    assert row["by_type"]["run"]["samples"] == 2 * 30
    assert row["foot"]["mean"] == pytest.approx(20.0)


def test_skating_per_motion_type_is_the_speed_over_that_types_planted_frames():
    # both feet planted in the truth; the shown feet glide at 0.1 m/s in the walk window and 0.4 m/s
    # in the run window: per type 10 and 40 cm/s, the row's mean frame-weighted (60*10 + 30*40) / 90 = 20
    a = ev_legs.SystemAcc()
    for frames, v, mtype in ((60, 0.1, "walk"), (30, 0.4, "run")):
        gt = _standing(frames)
        local = np.repeat(quat.identity((1, 24)), frames, 0)
        shown = gt.copy()
        shown[:, :, 2] += (v * np.arange(frames) / FPS)[:, None]
        ev_legs._score(a, shown, local, gt, local[:, 0], local, np.ones(frames, bool), FPS, mtype)
    row = ev_legs.summarize_row(a)
    assert row["by_type"]["walk"]["skate"] == pytest.approx(10.0)
    assert row["by_type"]["run"]["skate"] == pytest.approx(40.0)
    assert row["skate_cm_s"] == pytest.approx(20.0)


def test_the_skating_split_by_what_the_grounding_did_with_each_foot():
    # the truth stands still (both feet planted); the shown left foot slides at 20 cm/s while the
    # grounding says it is touching down, the right one stands still on its pin for the first half
    # and is free (not sliding either) for the second: all the skating is the touch-down's
    from virtooair.fusion.grounding import FOOT_STATES
    gt = _standing(60)
    local = np.repeat(quat.identity((1, 24)), 60, 0)
    p = gt.copy()
    p[:, M.FEET[0], 2] += 0.2 * np.arange(60) / FPS
    feet = np.empty((60, 2), np.int8)
    feet[:, 0] = FOOT_STATES.index("touching down")
    feet[:30, 1] = FOOT_STATES.index("pinned")
    feet[30:, 1] = FOOT_STATES.index("free")
    a = ev_legs.SystemAcc()
    ev_legs._score(a, p, local, gt, local[:, 0], local, np.ones(60, bool), FPS, "walk", feet)
    row = ev_legs.summarize_row(a)
    by = row["skate_by_state"]
    assert list(by) == list(FOOT_STATES)
    assert by["touching down"] == {"frames": 0.5, "cm_s": pytest.approx(20.0), "share": 1.0}
    assert by["pinned"] == {"frames": 0.25, "cm_s": 0.0, "share": 0.0}
    assert by["free"] == {"frames": 0.25, "cm_s": 0.0, "share": 0.0}
    assert by["lifting off"] == {"frames": 0.0, "cm_s": None, "share": 0.0}
    # the frames' mean speed over the states is the row's skating
    assert sum(d["frames"] * (d["cm_s"] or 0.0) for d in by.values()) == pytest.approx(row["skate_cm_s"])
    # without the grounding's states there is no split
    assert "skate_by_state" not in _row(p, local, gt, local)
