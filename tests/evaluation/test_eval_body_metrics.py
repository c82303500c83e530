"""`eval body`'s metrics against numbers known by hand: the metric functions
(``evaluation.pose_metrics``) and the command's own scoring (``evaluation.body.score`` →
``summarize_row``, what the table and the JSON print) on constructed motions."""
from __future__ import annotations

import numpy as np
import pytest

from virtooair.core import fk, quat, smpl
from virtooair.evaluation import body as B
from virtooair.evaluation import pose_metrics as P

J = smpl.J
FPS = 90.0
N = 180
X = np.array([1.0, 0.0, 0.0])


def _standing(n: int = N) -> tuple[np.ndarray, np.ndarray]:
    """A still T-pose with the feet on the floor: (root (n, 3), local (n, 24, 4))."""
    local = quat.identity((n, smpl.NUM_JOINTS))
    gpos, _ = fk.forward_kinematics(np.zeros(3), local[0])
    root = np.tile([0.0, -gpos[:, 1].min(), 0.0], (n, 1))
    return root, local


def _scored(pred_root, pred_local, gt_root, gt_local, mtype="other", acc=None) -> dict:
    gpos, grot = fk.forward_kinematics(gt_root, gt_local)
    acc = acc or B.RowAcc()
    B.score(acc, pred_root, pred_local, gpos, grot, gt_local, FPS, mtype)
    return B.summarize_row(acc)


def test_the_22_body_joints_are_smpl_minus_the_hands():
    assert len(B.BODY_JOINTS) == 22
    assert J["left_hand"] not in B.BODY_JOINTS and J["right_hand"] not in B.BODY_JOINTS
    assert sorted(B.UPPER + B.LOWER) == list(B.BODY_JOINTS)          # AGRoL's two index sets cover them


def test_positions_offset_by_a_known_distance():
    root, local = _standing()
    r = _scored(root + [0.03, 0.04, 0.0], local, root, local)           # 5 cm everywhere
    for k in ("mpjpe_mm", "root_mm", "head_mm", "hands_mm", "feet_mm", "upper_mm", "lower_mm"):
        assert r[k] == pytest.approx(50.0, abs=1e-6), k
    assert r["mpjpe_root_relative_mm"] == pytest.approx(0.0, abs=1e-6)
    assert r["mpjre_deg"] == r["mpjre_local_deg"] == r["mpjre_papers_deg"] == 0.0
    assert r["mpjve_mm_s"] == pytest.approx(0.0, abs=1e-6)
    assert r["frames"] == N


def test_one_joint_rotated_by_a_known_angle():
    """Left elbow turned 60° about an axis across its forearm: the elbow and the wrist
    (its descendants among the 22) turn 60° in the world, the wrist moves by the chord
    60° spans on the forearm (= its length)."""
    root, local = _standing()
    forearm = smpl.DEFAULT_OFFSETS[J["left_wrist"]]
    axis = np.cross(forearm, [0.0, 1.0, 0.0])
    axis /= np.linalg.norm(axis)
    pred = local.copy()
    pred[:, J["left_elbow"]] = quat.from_axis_angle(axis, np.deg2rad(60.0))
    r = _scored(root, pred, root, local)
    assert r["mpjre_deg"] == pytest.approx(2 * 60.0 / 22, abs=1e-6)         # global: elbow + wrist
    assert r["mpjre_local_deg"] == pytest.approx(60.0 / 22, abs=1e-6)       # local: the elbow alone
    # the papers' form: |axis-angle component differences| averaged over 22 joints x 3
    assert r["mpjre_papers_deg"] == pytest.approx(60.0 * np.abs(axis).sum() / 66, abs=1e-6)
    chord = np.linalg.norm(forearm) * 1e3
    assert r["mpjpe_mm"] == pytest.approx(chord / 22, abs=1e-6)
    assert r["mpjpe_root_relative_mm"] == pytest.approx(chord / 21, abs=1e-6)  # pelvis left out
    assert r["hands_mm"] == pytest.approx(chord / 2, abs=1e-6)
    assert r["feet_mm"] == r["root_mm"] == 0.0


def test_rotation_error_is_the_geodesic_angle_and_sign_blind():
    q = quat.from_axis_angle([0.0, 0.0, 1.0], np.deg2rad(170.0))
    assert P.rotation_errors_deg(q[None], quat.identity((1,)))[0] == pytest.approx(170.0)
    assert P.rotation_errors_deg(-q[None], q[None])[0] == pytest.approx(0.0, abs=1e-6)


def test_papers_form_wraps_component_differences():
    """A 170° and a −170° turn about z differ by 20°, which the wrap gives (not 340°)."""
    a = quat.from_axis_angle([0.0, 0.0, 1.0], np.deg2rad(170.0))
    b = quat.from_axis_angle([0.0, 0.0, 1.0], np.deg2rad(-170.0))
    d = P.axis_angle_component_errors_deg(a[None], b[None])[0]
    assert d == pytest.approx([0.0, 0.0, 20.0], abs=1e-6)


def test_velocity_error_of_a_body_drifting_at_a_known_speed():
    root, local = _standing()
    t = np.arange(N) / FPS
    r = _scored(root + np.outer(0.5 * t, X), local, root, local)           # 0.5 m/s along x
    assert r["mpjve_mm_s"] == pytest.approx(500.0, rel=1e-9)
    assert P.velocity_errors(root[:, None] + np.outer(0.5 * t, X)[:, None], root[:, None], FPS) \
        == pytest.approx(np.full((N - 1, 1), 0.5))


def test_jitter_of_a_cubic_is_its_constant_jerk():
    """y = c t³ has jerk 6c everywhere; the truth stands still (no ratio: its jerk is 0)."""
    root, local = _standing()
    t = np.arange(N) / FPS
    c = 2.0
    r = _scored(root + np.outer(c * t ** 3, [0.0, 1.0, 0.0]), local, root, local)
    assert r["jitter_m_s3"] == pytest.approx(6 * c, rel=1e-6)
    assert r["jitter_gt_m_s3"] == 0.0 and r["jitter_ratio"] is None


def test_jitter_of_a_sinusoid_and_its_ratio_to_the_truth():
    """y = A sin(ωt) sampled every h: the third difference is 8 A sin³(ωh/2) cos(ω(n+3/2)h) (the
    identity of finite differences of a sine), so the mean jerk magnitude is known in closed
    form (→ A ω³ 2/π as h → 0).  The truth oscillates at half the amplitude: ratio 2."""
    root, local = _standing()
    a, w, h = 0.01, 2 * np.pi * 3.0, 1 / FPS
    n = np.arange(N)
    y = a * np.sin(w * n * h)
    expect = float(np.mean(np.abs(8 * a * np.sin(w * h / 2) ** 3 * np.cos(w * (n[:-3] + 1.5) * h)))) / h ** 3
    assert expect == pytest.approx(a * w ** 3 * 2 / np.pi, rel=0.05)
    up = np.array([0.0, 1.0, 0.0])
    r = _scored(root + np.outer(y, up), local, root + np.outer(y / 2, up), local)
    assert r["jitter_m_s3"] == pytest.approx(expect, rel=1e-6)
    assert r["jitter_gt_m_s3"] == pytest.approx(expect / 2, rel=1e-6)
    assert r["jitter_ratio"] == pytest.approx(2.0, abs=0.01)


def test_foot_skating_of_a_planted_foot_sliding_at_a_known_speed():
    """The truth stands (feet planted every frame); the published body slides at 0.2 m/s:
    20 cm/s of skating, the truth's own 0."""
    root, local = _standing()
    t = np.arange(N) / FPS
    r = _scored(root + np.outer(0.2 * t, X), local, root, local)
    assert r["skate_cm_s"] == pytest.approx(20.0, rel=1e-9)
    assert r["skate_gt_cm_s"] == 0.0


def test_skating_counts_only_frames_with_the_truths_foot_planted():
    """The truth walks off at 1 m/s halfway (feet no longer planted: faster than 10 cm/s);
    the published body slides at 0.3 m/s in the first half and follows the truth exactly after."""
    root, local = _standing()
    t = np.arange(N) / FPS
    move = np.clip(t - t[N // 2], 0.0, None)
    gt_root = root + np.outer(move, X)
    pred_root = gt_root + np.outer(0.3 * np.minimum(t, t[N // 2]), X)
    r = _scored(pred_root, local, gt_root, local)
    assert r["skate_cm_s"] == pytest.approx(30.0, rel=1e-6)


def test_per_motion_type_means_and_the_pooled_mean():
    root, local = _standing()
    acc = B.RowAcc()
    _scored(root + [0.01, 0.0, 0.0], local, root, local, "walk", acc)
    r = _scored(root[:N // 2] + [0.04, 0.0, 0.0], local[:N // 2], root[:N // 2], local[:N // 2], "run", acc)
    assert r["by_type"]["walk"]["mpjpe_mm"] == pytest.approx(10.0)
    assert r["by_type"]["run"]["mpjpe_mm"] == pytest.approx(40.0)
    assert r["by_type"]["run"]["frames"] == N // 2
    assert r["mpjpe_mm"] == pytest.approx((10.0 * N + 40.0 * N / 2) / (1.5 * N))   # every frame counts once


def test_markdown_prints_the_rows_and_the_published_numbers():
    root, local = _standing()
    row = _scored(root + [0.03, 0.04, 0.0], local, root, local)
    res = {"motions": 1, "frames": N, "fps": FPS, "seconds_of_motion": 2.0, "seed": 0, "joints": ["x"] * 22,
           "rows": {"devices only": row}, "motion_types": {"other": 1}}
    md = B.markdown(res)
    assert "| devices only | 50.0 | 0.0 | 0.00 | 0.00 | 0 |" in md
    assert "AGRoL (AMASS, published) | 37.1 |" in md and "3.08" in md
