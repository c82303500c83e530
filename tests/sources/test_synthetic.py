import numpy as np

from virtooair.core import fk, quat, rig, smpl
from virtooair.shm import layouts
from virtooair.sources.driver_synthetic import SyntheticSource, default_calibration
from virtooair.sources.synthetic_motion import CYCLE_S, SyntheticMotion


def test_motion_is_deterministic_and_seed_dependent():
    t = np.linspace(0, 2 * CYCLE_S, 500)
    r1, q1 = SyntheticMotion(3).pose(t)
    r2, q2 = SyntheticMotion(3).pose(t)
    _, q3 = SyntheticMotion(4).pose(t)
    assert np.array_equal(q1, q2) and np.array_equal(r1, r2)
    assert not np.allclose(q1, q3)
    assert np.allclose(np.linalg.norm(q1, axis=-1), 1.0)


def test_motion_covers_walk_turn_reach_wave():
    t = np.arange(0, CYCLE_S, 1 / 90)
    root, local = SyntheticMotion(0).pose(t)
    gpos, grot = fk.forward_kinematics(root, local)
    yaw = np.degrees(quat.geodesic_angle(local[:, 0], local[0, 0]))
    assert yaw.max() > 40  # turning
    knee = np.degrees(quat.geodesic_angle(local[:, smpl.J["left_knee"]], quat.identity()))
    assert knee.max() > 40  # walking in place lifts the knees
    head_h = gpos[:, smpl.J["head"], 1]
    wrist_r = gpos[:, smpl.J["right_wrist"], 1]
    assert (wrist_r > head_h).any()  # waving: right hand above the head
    for wrist in ("left_wrist", "right_wrist"):
        rel = gpos[:, smpl.J[wrist]] - gpos[:, 0]
        assert np.linalg.norm(np.ptp(rel, axis=0)) > 0.5  # reaching moves the hands a lot
    # feet stay near the floor, body stays upright and grounded
    foot_y = gpos[:, [smpl.J["left_foot"], smpl.J["right_foot"]], 1].min(axis=1)
    assert foot_y.min() > -0.05 and foot_y.max() < 0.15


def test_devices_are_where_a_vive_would_report_them():
    src = SyntheticSource(seed=1)
    rec = np.zeros((), layouts.TRACKER_SAMPLE)
    for _ in range(60):
        assert src.read(rec, 0)
        src.idle()
    gpos, grot = fk.forward_kinematics(rec["gt_root"], rec["gt_quats"])
    hp, hq = rig.attach(gpos[smpl.J["head"]], grot[smpl.J["head"]], rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT)
    assert np.allclose(rec["dev_pos"][layouts.HMD], hp, atol=1e-5)
    assert quat.geodesic_angle(rec["dev_rot"][layouts.HMD], hq) < 1e-4
    # detach recovers the wrist from the controller
    wp, wq = rig.detach(rec["dev_pos"][layouts.LEFT], rec["dev_rot"][layouts.LEFT],
                        rig.WRIST_TO_CONTROLLER_POS["left"], rig.WRIST_TO_CONTROLLER_ROT["left"])
    assert np.allclose(wp, gpos[smpl.J["left_wrist"]], atol=1e-5)
    # the headset looks where the face looks (+z of the head joint = -z of the HMD)
    face = quat.rotate(grot[smpl.J["head"]], [0, 0, 1])
    hmd_fwd = quat.rotate(rec["dev_rot"][layouts.HMD], [0, 0, -1])
    assert np.dot(face, hmd_fwd) > 0.999
    assert all(rec["dev_valid"][:3]) and rec["source_seq"] == 60 and rec["has_gt"] == 1


def test_stream_does_not_depend_on_chunking():
    a, b = SyntheticSource(seed=2), SyntheticSource(seed=2)
    ra, rb = np.zeros((), layouts.TRACKER_SAMPLE), np.zeros((), layouts.TRACKER_SAMPLE)
    for _ in range(SyntheticSource.CHUNK * 2 + 7):
        a.read(ra, 0)
        a.idle()
    for _ in range(SyntheticSource.CHUNK * 2 + 7):
        b.read(rb, 0)  # never calls idle(): chunks computed on demand
    assert np.array_equal(ra["gt_quats"], rb["gt_quats"])


def test_calibration_of_default_skeleton():
    span, head = default_calibration()
    assert 1.45 < span < 1.65 and 1.55 < head < 1.75
