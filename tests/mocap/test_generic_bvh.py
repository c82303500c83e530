"""Generic BVH import: known SMPL poses written in each convention come back as the same pose."""
import numpy as np
import pytest

from virtooair.core import fk, quat, smpl
from virtooair.mocap import loader, profiles
from virtooair.mocap import retarget as retarget_mod
from virtooair.mocap.bvh import load_bvh
from virtooair.mocap.normalize import to_y_up
from virtooair.mocap.retarget import retarget, use_leading_tpose
from virtooair.mocap.source import MocapError

from . import bvh_gen
from .bvh_gen import A_POSE, Layout

Z_UP = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi / 2)     # canonical y → file z
FACING_X = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 2)  # rest pose faces +x


def _retarget(path, skeleton_map=None, tpose_frame=None):
    src = load_bvh(path)
    prof = profiles.resolve_with(skeleton_map, src.names, str(path))
    src = to_y_up(src, src.index(prof.source("pelvis")), src.index(prof.source("head")))
    src = use_leading_tpose(src, prof, tpose_frame)
    return retarget(src, prof), prof, src


def _max_error_deg(res, root, local, joints=None):
    """Largest angle between retargeted and true global rotations, yaw of the whole body
    aside (a file's facing is arbitrary; training turns every frame about y anyway)."""
    got = bvh_gen.truth(res.root, res.local)
    want = bvh_gen.truth(root, local)
    # one constant yaw aligns the two (the rest pose may face another axis)
    d = quat.mul(want[0, 0], quat.conj(got[0, 0]))
    got = quat.mul(d, got)
    sel = list(joints if joints is not None else range(smpl.NUM_JOINTS))
    return float(np.rad2deg(quat.geodesic_angle(got[:, sel], want[:, sel])).max())


CASES = {
    "mixamo": Layout(profiles.PROFILES["mixamo"], prefix="mixamorig:", units=100.0, orders=("ZXY", "XYZ")),
    "mobu-lafan-6ch": Layout(profiles.PROFILES["mobu"], units=100.0, six_channels=True, orders=("ZYX",)),
    "game-extra-root-zup": Layout(profiles.PROFILES["game"], axes=Z_UP, extra_root="joint_Root",
                                  orders=("XYZ", "YZX")),
    "unreal-zup-cm": Layout(profiles.PROFILES["unreal"], axes=Z_UP, units=100.0, orders=("YXZ",)),
    "cgspeed-mb": Layout(profiles.PROFILES["mb"], units=1 / 0.0564, orders=("ZYX",)),
    "cgspeed-max": Layout(profiles.PROFILES["max"], units=1 / 0.0564, orders=("ZXY",)),
    "cmu-names": Layout(profiles.PROFILES["cmu"], units=1 / 0.0254, orders=("ZXY", "ZYX", "XZY")),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("rest", ["tpose", "apose"])
def test_profile_retargets_known_pose(tmp_path, case, rest):
    lay = CASES[case]
    if rest == "apose":
        lay = Layout(**{**lay.__dict__, "rest_swing": A_POSE})
    root, local = bvh_gen.random_pose(12, seed=len(case))
    path = bvh_gen.write(tmp_path / "take.bvh", lay, root, local)
    res, prof, src = _retarget(path)
    assert prof.name == lay.profile.name and not src.dropped_tpose
    assert _max_error_deg(res, root, local) < 0.05, case
    # the root follows the pelvis (leg-length scaling onto the same SMPL body is exact here)
    assert np.allclose(res.root - res.root[0], root - root[0], atol=1e-4)
    assert ("not a T-pose" in " ".join(src.notes)) == (rest == "apose")


def test_rest_pose_facing_another_axis(tmp_path):
    lay = Layout(profiles.PROFILES["mobu"], axes=FACING_X, rest_swing=A_POSE)
    root, local = bvh_gen.random_pose(8, seed=3)
    res, _, _ = _retarget(bvh_gen.write(tmp_path / "turned.bvh", lay, root, local))
    assert _max_error_deg(res, root, local) < 0.05


def test_units_detected_from_height(tmp_path):
    root, local = bvh_gen.random_pose(4, seed=1)
    heights = {}
    for units, scale in (("m", 1.0), ("cm", 100.0), ("in", 1 / 0.0254)):
        d = tmp_path / units
        d.mkdir()
        bvh_gen.write(d / "a.bvh", Layout(units=scale), root, local)
        (m,) = loader.load_all(d, target_fps=30.0)
        heights[units] = m.height_m
    assert all(h is not None and abs(h - heights["m"]) < 1e-6 for h in heights.values()), heights
    assert 1.3 < heights["m"] < 1.8
    (m,) = loader.load_all(tmp_path / "cm", target_fps=30.0, options=loader.ImportOptions(units="mm"))
    assert abs(m.height_m - heights["m"] / 10) < 1e-6       # --units overrides the detection


def test_frame_rate_resampled(tmp_path):
    root, local = bvh_gen.random_pose(49, seed=2)
    bvh_gen.write(tmp_path / "a.bvh", Layout(fps=24.0), root, local)
    (m,) = loader.load_all(tmp_path, target_fps=30.0)
    assert m.source_fps == pytest.approx(24.0) and m.data.local.shape[0] == 61     # 2 s at 30 fps


def test_skeleton_map(tmp_path):
    names = {j: f"bone{k:02d}" for k, j in enumerate(smpl.JOINT_NAMES)}
    prof = profiles.Profile("custom", {j: (n,) for j, n in names.items()}, frozenset())
    root, local = bvh_gen.random_pose(6, seed=4)
    path = bvh_gen.write(tmp_path / "custom.bvh", Layout(prof, rest_swing=A_POSE), root, local)
    with pytest.raises(MocapError, match="unknown skeleton"):
        profiles.detect(load_bvh(path).names, str(path))
    toml = tmp_path / "map.toml"
    toml.write_text("name = \"studio\"\n[joints]\n" + "".join(f'{j} = "{n}"\n' for j, n in names.items()))
    res, p, _ = _retarget(path, profiles.load_skeleton_map(toml))
    assert p.name == "map:studio" and _max_error_deg(res, root, local) < 0.05
    got = list(loader.load_all(tmp_path, target_fps=30.0,
                               options=loader.ImportOptions(skeleton_map=profiles.load_skeleton_map(toml))))
    assert len(got) == 1 and got[0].ref.cmu is False and got[0].ref.motion_id == "custom"


def test_bad_skeleton_maps_are_named(tmp_path):
    f = tmp_path / "m.toml"
    f.write_text('pelvis = "Hips"\nelbow = "x"\n')
    with pytest.raises(MocapError, match="'elbow' is not an SMPL joint"):
        profiles.load_skeleton_map(f)
    f.write_text('pelvis = "Hips"\n')
    with pytest.raises(MocapError, match="does not name SMPL joints .*head"):
        profiles.load_skeleton_map(f)
    f.write_text("pelvis = [")
    with pytest.raises(MocapError, match="cannot read skeleton map"):
        profiles.load_skeleton_map(f)


def test_unmappable_file_names_missing_joints_and_is_skipped(tmp_path):
    root, local = bvh_gen.random_pose(6, seed=5)
    bvh_gen.write(tmp_path / "good.bvh", Layout(), root, local)
    text = bvh_gen.write(tmp_path / "bad.bvh", Layout(), root, local).read_text()
    (tmp_path / "bad.bvh").write_text(text.replace("LeftForeArm", "LeftElbowBone"))
    rep = loader.LoadReport()
    got = list(loader.load_all(tmp_path, target_fps=30.0, report=rep))
    assert [g.ref.motion_id for g in got] == ["good"]
    assert len(rep.skipped) == 1 and rep.skipped[0][0].endswith("bad.bvh")
    assert "left_elbow (LeftForeArm)" in rep.skipped[0][1]


def test_generic_folders_get_one_pseudo_subject_per_folder(tmp_path):
    root, local = bvh_gen.random_pose(4, seed=6)
    for d in ("actorA", "actorB"):
        (tmp_path / d).mkdir()
        for k in range(2):
            bvh_gen.write(tmp_path / d / f"take{k}.bvh", Layout(), root, local)
    refs = loader.discover(tmp_path)
    assert not loader.has_cmu_layout(refs)
    assert [r.motion_id for r in refs] == ["actorA/take0", "actorA/take1", "actorB/take0", "actorB/take1"]
    subj = [r.subject for r in refs]
    assert subj[0] == subj[1] != subj[2] == subj[3] and min(subj) >= loader.GENERIC_SUBJECT_BASE


def test_rest_pose_with_legs_along_the_spine(tmp_path):
    """Legs pointing straight up in the rest pose (a pike): 180° from SMPL's, where the
    shortest arc has no axis; they fold back about the lateral axis."""
    fold = {"left_hip": ((1, 0, 0), 180.0), "right_hip": ((1, 0, 0), 180.0)}
    root, local = bvh_gen.random_pose(8, seed=9)
    res, _, src = _retarget(bvh_gen.write(tmp_path / "pike.bvh", Layout(rest_swing=fold), root, local))
    assert "not a T-pose" in " ".join(src.notes)
    assert _max_error_deg(res, root, local) < 0.05


# Rigs with joint orients, as Maya / MotionBuilder export them: every bone along its joint's
# local x axis (the zero pose is a line), position channels on every joint, an extra root
# above the hips, centimetres.
ORIENTED = {
    "zxy": Layout(profiles.PROFILES["mobu"], units=100.0, extra_root="Reference", six_channels=True,
                  joint_orient=True, orders=("ZXY",)),
    "xyz-zup": Layout(profiles.PROFILES["game"], axes=Z_UP, units=100.0, extra_root="joint_Root",
                      six_channels=True, joint_orient=True, orders=("XYZ",)),
    "mixed": Layout(profiles.PROFILES["mixamo"], prefix="mixamorig:", units=100.0, extra_root="Armature",
                    six_channels=True, joint_orient=True, orders=("ZXY", "XYZ")),
}


def _with_rest_frame(lay, root, local, at):
    """The motion with the rig's bind pose (its rest pose, T or A) inserted as frame ``at``."""
    bind = bvh_gen.rest_local(lay)[None]
    return (np.concatenate((root[:at], root[at:at + 1], root[at:])),
            np.concatenate((local[:at], bind, local[at:])))


@pytest.mark.parametrize("case", sorted(ORIENTED))
@pytest.mark.parametrize("rest", ["tpose", "apose"])
def test_joint_orient_rig_from_its_first_frame(tmp_path, case, rest):
    lay = ORIENTED[case]
    if rest == "apose":
        lay = Layout(**{**lay.__dict__, "rest_swing": A_POSE})
    root, local = _with_rest_frame(lay, *bvh_gen.random_pose(12, seed=len(case)), at=0)
    path = bvh_gen.write(tmp_path / "take.bvh", lay, root, local)
    raw = load_bvh(path)
    prof = profiles.detect(raw.names, str(path))
    assert retarget_mod.is_line_pose(raw.ref_positions, retarget_mod.source_indices(raw, prof))
    res, _, src = _retarget(path)
    # a leading T-pose is the reference and dropped; a leading A-pose is the reference and kept
    assert src.dropped_tpose == (rest == "tpose")
    if src.dropped_tpose:
        root, local = root[1:], local[1:]
    assert _max_error_deg(res, root, local) < 0.05, case
    assert np.allclose(res.root - res.root[0], root - root[0], atol=1e-4)
    assert res.rest_align_error_deg < 1e-3


@pytest.mark.parametrize("case", sorted(ORIENTED))
def test_joint_orient_rig_with_a_given_tpose_frame(tmp_path, case):
    lay = ORIENTED[case]
    root, local = _with_rest_frame(lay, *bvh_gen.random_pose(10, seed=7), at=6)
    bvh_gen.write(tmp_path / "take.bvh", lay, root, local)
    (m,) = loader.load_all(tmp_path, target_fps=30.0, options=loader.ImportOptions(tpose_frame=6))
    assert not m.dropped_tpose and m.data.local.shape[0] == 11
    assert _max_error_deg(m.data, root, local) < 0.05, case
    assert m.height_m is not None and 1.3 < m.height_m < 1.8          # centimetres detected
    # without the frame the first (random) pose is taken for the rest pose: far off, and said so
    (m0,) = loader.load_all(tmp_path, target_fps=30.0)
    assert any("zero pose is no body" in n for n in m0.notes)
    assert _max_error_deg(m0.data, root, local) > 5.0


def test_tpose_frame_outside_the_file_is_named(tmp_path):
    root, local = bvh_gen.random_pose(5, seed=8)
    bvh_gen.write(tmp_path / "short.bvh", ORIENTED["zxy"], root, local)
    rep = loader.LoadReport()
    assert list(loader.load_all(tmp_path, target_fps=30.0, report=rep,
                                options=loader.ImportOptions(tpose_frame=5))) == []
    assert "T-pose frame 5 is outside the file's 5 frames" in rep.skipped[0][1]


def test_tpose_frame_zero_is_dropped_and_keys_the_cache(tmp_path):
    lay = ORIENTED["zxy"]
    root, local = _with_rest_frame(lay, *bvh_gen.random_pose(6, seed=9), at=0)
    res, _, src = _retarget(bvh_gen.write(tmp_path / "a.bvh", Layout(**{**lay.__dict__, "rest_swing": A_POSE}),
                                          root, local), tpose_frame=0)
    assert src.dropped_tpose and res.local.shape[0] == 6
    assert loader.ImportOptions().key() == "map= units=None"        # imports without one keep their keys
    assert loader.ImportOptions(tpose_frame=0).key() != loader.ImportOptions().key()


def test_zero_pose_line_test():
    """A standing rest pose with hanging arms is a line but a body; a T-pose is no line."""
    si = list(range(24))
    assert not retarget_mod.is_line_pose(fk.rest_positions(), si)
    hang = quat.identity((24,))
    for side, sgn in (("left", -1.0), ("right", 1.0)):
        hang[smpl.J[f"{side}_shoulder"]] = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), sgn * np.pi / 2)
    pos, _ = fk.forward_kinematics(np.zeros(3), hang)
    assert not retarget_mod.is_line_pose(pos, si)


def test_tpose_frame_on_the_command_line():
    import argparse

    from virtooair.commands.train import add_import_options, import_options
    p = argparse.ArgumentParser()
    add_import_options(p)
    opts, _ = import_options(p.parse_args(["--tpose-frame", "3", "--units", "cm"]))
    assert opts.tpose_frame == 3 and opts.units == "cm"
    assert import_options(p.parse_args([]))[0].tpose_frame is None
    for bad in ("-1", "x", "1.5"):
        with pytest.raises(SystemExit):
            p.parse_args(["--tpose-frame", bad])
