"""BVH export: the written file read back with the project's own BVH loader (mocap.bvh)
and with the independent `bvh` package from PyPI gives back every rotation to 0.01°;
`virtooair export bvh` on the embedded demo writes a take both parsers accept."""
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from bvh import Bvh

from virtooair.commands.export import frames_in_order
from virtooair.core import quat, smpl
from virtooair.core.fk import forward_kinematics
from virtooair.mocap.bvh import _fk, read_bvh
from virtooair.mocap.source import euler_to_quat
from virtooair.outputs import bvh

TOL_DEG = 0.01


def _take(n=60, seed=1):
    rng = np.random.default_rng(seed)
    q = quat.normalize(rng.normal(size=(n, 24, 4)))
    q[:5, :, :] = quat.from_axis_angle((1, 0, 0), np.pi / 2)  # gimbal (x = 90°) frames too
    root = np.cumsum(rng.normal(scale=0.01, size=(n, 3)), axis=0) + (0, 0.95, 0)
    return root, q


def _angles_deg(a, b):
    return np.degrees(quat.geodesic_angle(a, b))


def test_round_trip_through_the_project_loader(tmp_path):
    root, q = _take()
    off = bvh.skeleton(1.75, 1.7)
    path = tmp_path / "t.bvh"
    bvh.write(path, root, q, 1 / 90, off)
    data = read_bvh(path)
    names = [j.name for j in data.joints]
    assert sorted(names) == sorted(smpl.JOINT_NAMES)
    assert all(smpl.PARENTS[smpl.J[j.name]] == (smpl.J[names[j.parent]] if j.parent >= 0 else -1)
               for j in data.joints)
    assert data.frame_time == pytest.approx(1 / 90, abs=1e-9) and data.frames.shape[0] == len(root)
    for j in data.joints:
        i = smpl.J[j.name]
        assert j.channels[-3:] == ("zrotation", "xrotation", "yrotation")
        vals = data.frames[:, j.first + len(j.channels) - 3: j.first + len(j.channels)]
        assert _angles_deg(euler_to_quat(vals, "zxy"), q[:, i]).max() <= TOL_DEG, j.name
        if i:
            np.testing.assert_allclose(j.offset, off[i], atol=1e-6)
    np.testing.assert_allclose(data.frames[:, :3], root, atol=1e-6)
    # the loader's forward kinematics puts every joint where ours does
    pos, _ = _fk(data, data.frames)
    want, _ = forward_kinematics(root, q, off)
    np.testing.assert_allclose(pos, want[:, [smpl.J[n] for n in names]], atol=1e-4)


def test_round_trip_through_the_bvh_package(tmp_path):
    root, q = _take(seed=2)
    path = tmp_path / "t.bvh"
    bvh.write(path, root, q, 1 / 72, bvh.skeleton())
    m = Bvh(path.read_text())
    assert m.nframes == len(root) and m.frame_time == pytest.approx(1 / 72, abs=1e-9)
    assert sorted(m.get_joints_names()) == sorted(smpl.JOINT_NAMES)
    assert m.joint_channels("pelvis") == ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"]
    for i, name in enumerate(smpl.JOINT_NAMES):
        vals = np.array(m.frames_joint_channels(name, ["Zrotation", "Xrotation", "Yrotation"]), dtype=float)
        assert _angles_deg(euler_to_quat(vals, "zxy"), q[:, i]).max() <= TOL_DEG, name
        if i:
            np.testing.assert_allclose(m.joint_offset(name), smpl.DEFAULT_OFFSETS[i], atol=1e-6)
        parent = m.joint_parent(name)
        assert (smpl.J[parent.name] if parent is not None else -1) == smpl.PARENTS[i]


def test_calibrated_skeleton_scales_height_and_arms():
    """The skeleton the live upper body solves on (core.body_scale): its T-pose has the
    calibration's head height and arm span (the devices' mounting offsets not scaled)."""
    from virtooair.core.rig import default_head_height
    from virtooair.evaluation.ik import calibrate
    from virtooair.upper_body.features import default_arm_span
    base = bvh.skeleton()
    np.testing.assert_array_equal(base, smpl.DEFAULT_OFFSETS)
    np.testing.assert_array_equal(bvh.skeleton(default_head_height(), default_arm_span()), smpl.DEFAULT_OFFSETS)
    tall = bvh.skeleton(default_head_height() * 1.1)
    h = tall[smpl.J["left_knee"], 1] / smpl.DEFAULT_OFFSETS[smpl.J["left_knee"], 1]
    assert 1.1 < h < 1.11                                  # the whole body, arms alike
    np.testing.assert_allclose(tall, smpl.DEFAULT_OFFSETS * h, atol=1e-12)
    assert calibrate(tall).head_height == pytest.approx(default_head_height() * 1.1, abs=1e-9)
    wide = bvh.skeleton(default_head_height(), default_arm_span() * 1.2)
    arm = smpl.J["left_elbow"]
    assert wide[arm][0] > smpl.DEFAULT_OFFSETS[arm][0] * 1.2    # the arm bones make up the whole span
    assert wide[smpl.J["left_knee"]] == pytest.approx(smpl.DEFAULT_OFFSETS[smpl.J["left_knee"]])
    assert calibrate(wide).arm_span == pytest.approx(default_arm_span() * 1.2, abs=1e-9)


def test_missing_frames_are_filled_by_the_frame_before():
    def mk(seq, x):
        return SimpleNamespace(seq=seq, root=np.array([x, 0, 0]), quats=quat.identity((24,)))

    root, q, filled = frames_in_order([mk(3, 0.0), mk(4, 1.0), mk(7, 2.0)])
    assert filled == 2 and q.shape == (5, 24, 4)
    np.testing.assert_allclose(root[:, 0], [0, 1, 1, 1, 2])


def test_bad_input_is_refused(tmp_path):
    with pytest.raises(ValueError):
        bvh.write(tmp_path / "x.bvh", np.zeros((3, 3)), np.zeros((2, 24, 4)), 1 / 90)
    with pytest.raises(ValueError):
        bvh.write(tmp_path / "x.bvh", np.zeros((3, 3)), np.zeros((3, 24, 4)), 0.0)


@pytest.mark.timeout(180)
def test_export_command_on_the_demo(tmp_path):
    from virtooair.session import load
    from virtooair.sources.driver_replay import resolve
    out = tmp_path / "take.bvh"
    r = subprocess.run([sys.executable, "-m", "virtooair", "export", "bvh", "--out", str(out)],
                       check=False, capture_output=True, text=True, timeout=170)
    assert r.returncode == 0, r.stderr[-3000:]
    samples = len(load(resolve("demo")).samples)
    data = read_bvh(out)
    assert data.frames.shape[0] >= samples and data.frame_time == pytest.approx(1 / 90, abs=1e-9)
    m = Bvh(out.read_text())
    assert m.nframes == data.frames.shape[0]
    np.testing.assert_allclose(np.array(m.frames, dtype=float), data.frames, atol=1e-9)
    pos, _ = _fk(data, data.frames)
    head = [j.name for j in data.joints].index("head")
    assert 0.6 < np.median(pos[:, 0, 1]) < 1.2 and np.median(pos[:, head, 1]) > 1.3  # a standing body
    assert "missing filled" in r.stderr
