"""Vive trackers driving joints (fusion.trackers through fusion.lower_body)."""
import numpy as np
import pytest
from virtooair.config import FusionConfig
from virtooair.core import fk, quat, rig, smpl
from virtooair.fusion import trackers as T
from virtooair.fusion.compose import ComposedPose
from virtooair.fusion.lower_body import LowerBodyFuser
from virtooair.protocol.v1 import JointSource

J = smpl.J
DT = int(1e9 / 90)


def body(t: float = 0.0):
    """A true body: turned, pelvis tilted, the left knee bent (root (3,), local (24, 4))."""
    q = quat.identity((24,))
    q[0] = quat.mul(quat.from_axis_angle([0, 1, 0], np.pi + 0.3), quat.from_axis_angle([1, 0, 0], 0.15))
    q[J["left_hip"]] = quat.from_axis_angle([1, 0, 0], -0.5 - 0.2 * np.sin(t))
    q[J["left_knee"]] = quat.from_axis_angle([1, 0, 0], 0.8)
    q[J["right_knee"]] = quat.from_axis_angle([1, 0, 0], 0.2)
    q[J["spine3"]] = quat.from_axis_angle([1, 0, 0], 0.2)
    return np.array([0.2, smpl.PELVIS_HEIGHT - 0.05, -0.1]), q


def tracker_poses(root, local, roles=("hip", "left_foot", "right_foot")):
    gpos, grot = fk.forward_kinematics(root, local)
    out = {}
    for r in roles:
        off = T.DEFAULT_OFFSETS[r]
        p, q = rig.attach(gpos[T.ROLE_JOINT[r]], grot[T.ROLE_JOINT[r]], np.array(off.pos), np.array(off.rot))
        out[r] = np.concatenate((p, q))
    return out


def upper_only(t_ns: int, root, local, trackers, shift=(0.05, 0.03, 0.0)) -> ComposedPose:
    """The body's upper half as the upper-body stage gives it (the root ``shift`` off the
    truth, as from a stand-in torso); legs unknown (fallback)."""
    q = local.copy()
    q[list(smpl.LOWER_BODY)] = quat.identity((len(smpl.LOWER_BODY),))
    src = np.full(24, JointSource.LEARNED_IK, np.uint8)
    src[list(smpl.LOWER_BODY)] = JointSource.FALLBACK
    return ComposedPose(t_sample=t_ns, root=np.asarray(root, float) + shift, quats=q.astype(np.float32),
                        src=src, conf=np.ones(24), flags=0, trackers=trackers)


def fuser() -> LowerBodyFuser:
    return LowerBodyFuser(FusionConfig(ground_feet=False), None, always=True, trackers=T.TrackerFusion())


def run(f, frames, root, local, trackers_at, shift=(0.05, 0.03, 0.0)):
    out = []
    for i in range(frames):
        out.append(f(upper_only(10**9 + i * DT, root, local, trackers_at(i), shift)))
    return out


UPPER_DEVICES = [J[n] for n in ("spine3", "neck", "head", "left_wrist", "right_wrist")]


def test_hip_tracker_places_and_orients_the_pelvis_exactly():
    root, local = body()
    trk = tracker_poses(root, local, ("hip",))
    f = fuser()
    p = run(f, 40, root, local, lambda i: trk, shift=(0.0, 0.0, 0.0))[-1]
    np.testing.assert_allclose(p.root, root, atol=1e-6)
    assert quat.geodesic_angle(p.quats[0], local[0]) < 1e-3
    assert p.src[0] == JointSource.TRACKER and p.conf[0] == 1.0
    # the spine between the tracked pelvis and spine3, whose world pose is kept
    g_in, r_in = fk.forward_kinematics(root, local)
    g_out, r_out = fk.forward_kinematics(p.root, p.quats.astype(np.float64))
    assert quat.geodesic_angle(r_out[J["spine3"]], r_in[J["spine3"]]) < 1e-3
    np.testing.assert_allclose(g_out[UPPER_DEVICES], g_in[UPPER_DEVICES], atol=1e-6)


@pytest.mark.parametrize("shift", [(0.05, 0.03, 0.0), (0.0, -0.04, 0.03), (-0.02, 0.0, -0.06)])
def test_hip_tracker_keeps_head_and_hands_on_the_devices(shift):
    """The upper body put spine3 (so head and hands) a few cm from where the tracked pelvis
    and the default spine put it: the spine bends, the head and wrists stay exactly where
    they were, the pelvis stays on the tracker as far as the spine reaches (issue 27)."""
    root, local = body()
    trk = tracker_poses(root, local, ("hip",))
    f = fuser()
    outs = run(f, 40, root, local, lambda i: trk, shift=shift)
    p = outs[-1]
    composed = upper_only(0, root, local, {}, shift)
    g_in, r_in = fk.forward_kinematics(composed.root, composed.quats.astype(np.float64))
    for o in outs:                                  # blending in too
        g_out, r_out = fk.forward_kinematics(o.root, o.quats.astype(np.float64))
        np.testing.assert_allclose(g_out[UPPER_DEVICES], g_in[UPPER_DEVICES], atol=1e-6)
        assert quat.geodesic_angle(r_out[J["head"]], r_in[J["head"]]) < 1e-4
    assert quat.geodesic_angle(p.quats[0], local[0]) < 1e-3          # the tracker's rotation
    assert np.linalg.norm(p.root - root) < 0.6 * np.linalg.norm(shift)   # toward the tracker
    plain = LowerBodyFuser(FusionConfig(ground_feet=False), None, always=True)
    ref = plain(upper_only(10**9, root, local, {}, shift))
    assert np.linalg.norm(p.root - root) < np.linalg.norm(ref.root - root) - 0.01


def test_foot_trackers_put_the_ankles_on_target_with_their_rotation():
    root, local = body()
    trk = tracker_poses(root, local)
    f = fuser()
    # the upper body where the trackers have the body (else the spine may not reach the
    # hip tracker, and the legs the foot trackers from where the pelvis then is)
    p = run(f, 40, root, local, lambda i: trk, shift=(0.0, 0.0, 0.0))[-1]
    g, r = fk.forward_kinematics(p.root, p.quats.astype(np.float64))
    g0, r0 = fk.forward_kinematics(root, local)
    for s in ("left", "right"):
        a = J[f"{s}_ankle"]
        assert np.linalg.norm(g[a] - g0[a]) < 1e-4
        assert quat.geodesic_angle(r[a], r0[a]) < 1e-3
        assert np.linalg.norm(g[J[f"{s}_foot"]] - g0[J[f"{s}_foot"]]) < 1e-3
        assert all(p.src[J[f"{s}_{n}"]] == JointSource.TRACKER for n in ("knee", "ankle", "foot"))
    # the knee comes from a straight stance leg, and bends forward as the true one does
    fwd = quat.rotate(local[0], np.array([0.0, 0.0, 1.0]))
    mid = 0.5 * (g[J["left_hip"]] + g[J["left_ankle"]])
    assert np.dot(g[J["left_knee"]] - mid, fwd) > 0.05
    assert np.linalg.norm(g[J["left_knee"]] - g0[J["left_knee"]]) < 0.04


def test_lost_tracker_falls_back_smoothly_within_blend_time():
    root, local = body()
    trk = tracker_poses(root, local)
    far = {k: v.copy() for k, v in trk.items()}
    far["hip"][:3] += [0.0, 0.0, 0.10]             # tracked pelvis 10 cm ahead (as far as the spine reaches)
    far["left_foot"][:3] += [0.0, 0.0, 0.10]       # and a foot 10 cm ahead of the truth
    lose = 60
    bad = {k: np.full(7, np.nan) for k in trk}     # NaN poses: tracking lost
    f = fuser()
    outs = run(f, 120, root, local, lambda i: far if i < lose else (bad if i % 2 else {}), shift=(0.0, 0.0, 0.0))
    pos = np.array([fk.forward_kinematics(o.root, o.quats.astype(np.float64))[0] for o in outs])
    steps = np.linalg.norm(np.diff(pos, axis=0), axis=-1)[lose - 1:]
    gap = np.linalg.norm(pos[-1] - pos[lose - 1], axis=-1).max()      # the farthest a joint has to go
    assert gap > 0.2
    assert steps.max() <= 3.0 * gap / (T.BLEND_S * 90) + 0.003        # no snap: spread over the blend time
    settle = lose + int(np.ceil(T.BLEND_S * 90)) + 1
    assert all(o.src[0] != JointSource.TRACKER for o in outs[settle:])
    assert f.trackers.weight("hip") == 0.0 and f.trackers.weight("left_foot") == 0.0
    plain = LowerBodyFuser(FusionConfig(ground_feet=False), None, always=True)
    ref = plain(upper_only(10**9 + 119 * DT, root, local, {}, (0.0, 0.0, 0.0)))
    np.testing.assert_allclose(outs[-1].root, ref.root, atol=1e-6)


def test_state_is_part_of_the_fusion_state_copy():
    root, local = body()
    trk = tracker_poses(root, local)
    f = fuser()
    run(f, 5, root, local, lambda i: trk)
    st = f.state.copy()
    w = f.trackers.weight("hip")
    f.prewarm(upper_only(10**9 + 5 * DT, root, local, trk))
    assert f.trackers.weight("hip") == w and st.trackers.roles["hip"].weight == w
    assert st.trackers.roles["hip"] is not f.trackers.state.roles["hip"]


@pytest.mark.parametrize("bad", [np.full(7, np.inf), np.array([0, 1, 0, 0, 0, 0, 3.0]), np.zeros(3)])
def test_unusable_tracker_pose_is_ignored(bad):
    assert T.joint_from_tracker(bad, T.DEFAULT_OFFSETS["hip"]) is None


def test_tpose_offsets_recover_the_mounting():
    hmd_rot = quat.from_axis_angle([0, 1, 0], 0.7)
    gpos, grot = T.tpose_body(np.array([0.4, 1.6, -0.2]), hmd_rot, floor_y=0.1)
    mount = {"hip": T.Offset((0.02, 0.05, -0.14), tuple(quat.from_axis_angle([0, 1, 0], 2.9))),
             "left_foot": T.Offset((0.01, 0.0, 0.09), tuple(quat.from_axis_angle([1, 0, 0], 0.4)))}
    trk = {}
    for r, o in mount.items():
        j = T.ROLE_JOINT[r]
        p, q = rig.attach(gpos[j], grot[j], np.array(o.pos), np.array(o.rot))
        trk[r] = np.concatenate((p, q))
    hmd_pos, _ = rig.attach(gpos[J["head"]], grot[J["head"]], rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT)
    got = T.tpose_offsets(hmd_pos, quat.mul(grot[J["head"]], rig.HEAD_TO_HMD_ROT), trk, floor_y=0.1)
    for r, o in mount.items():
        np.testing.assert_allclose(got[r].pos, o.pos, atol=1e-6)
        assert quat.geodesic_angle(np.array(got[r].rot), np.array(o.rot)) < 1e-5
    assert abs(gpos[J["left_ankle"], 1] - (0.1 + smpl.PELVIS_HEIGHT + smpl.DEFAULT_OFFSETS[J["left_hip"], 1]
                                           + smpl.DEFAULT_OFFSETS[J["left_knee"], 1]
                                           + smpl.DEFAULT_OFFSETS[J["left_ankle"], 1])) < 1e-6


def standing_trackers(swap: bool = False, hip_low: bool = False, foot_high: bool = False):
    """Trackers of a user standing facing SteamVR forward (-z), headset at 1.65 m."""
    hmd = np.array([0.0, 1.65, 0.0])
    hmd_rot = quat.identity()                       # HMD looks along -z: the user's left is -x
    l, r = np.array([-0.1, 0.1, 0.0]), np.array([0.1, 0.1, 0.0])
    if swap:
        l, r = r, l
    hip = np.array([0.0, 0.1 if hip_low else 0.95, 0.1])
    if foot_high:
        l = np.array([-0.1, 0.95, 0.1])
    q = [0, 0, 0, 1.0]
    return hmd, hmd_rot, {"hip": np.r_[hip, q], "left_foot": np.r_[l, q], "right_foot": np.r_[r, q]}


def test_plausible_roles_have_no_problems():
    assert T.role_problems(*standing_trackers()) == []


@pytest.mark.parametrize("kw,words", [({"swap": True}, "swapped"), ({"hip_low": True}, "'hip' tracker"),
                                      ({"foot_high": True}, "'left_foot' tracker")])
def test_implausible_roles_are_named(kw, words):
    probs = T.role_problems(*standing_trackers(**kw))
    assert len(probs) == 1 and words in probs[0] and "source.openvr.trackers" in probs[0]


def test_one_foot_tracker_on_the_wrong_side():
    hmd, rot, trk = standing_trackers(swap=True)
    del trk["right_foot"]
    assert any("swapped" in p for p in T.role_problems(hmd, rot, trk))
