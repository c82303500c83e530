"""Lower-body fusion: camera legs, loss blending, spine/pelvis placement, grounding."""
import uuid

import numpy as np
import pytest
from virtooair.config import FusionConfig
from virtooair.core import fk, quat, smpl
from virtooair.fusion.compose import ComposedPose
from virtooair.fusion.grounding import ANKLE_REST_HEIGHT
from virtooair.fusion.lower_body import LEG, LowerBodyFuser
from virtooair.fusion.stance import stance_legs
from virtooair.camera_legs import record
from virtooair.camera_legs.from_camera import LegsEstimate
from virtooair.protocol.v1 import Flag, JointSource
from virtooair.shm import layouts
from virtooair.shm.layouts import LegsState
from virtooair.shm.ring import Ring

J = smpl.J


@pytest.fixture
def legs_ring():
    r = Ring.create(f"vt_t{uuid.uuid4().hex[:8]}_legs", layouts.LEGS, 16)
    yield r
    r.unlink()
    r.close()


def upper_pose(t_ns: int, lean: float = 0.3) -> ComposedPose:
    """An upper-body-only pose (as compose_upper makes without ground truth)."""
    q = quat.identity((24,))
    q[0] = quat.from_axis_angle([0, 1, 0], np.pi)
    q[J["spine3"]] = quat.from_axis_angle([1, 0, 0], lean)  # leaning forward
    q[J["left_shoulder"]] = quat.from_axis_angle([0, 0, 1], -1.2)
    src = np.full(24, JointSource.LEARNED_IK, np.uint8)
    src[LEG] = JointSource.FALLBACK
    return ComposedPose(t_sample=t_ns, root=np.array([0.1, smpl.PELVIS_HEIGHT - 0.02, 0.3]),
                        quats=q.astype(np.float32), src=src, conf=np.ones(24), flags=int(Flag.HMD_TRACKED))


def write_legs(r: Ring, t_ns: int, legs: np.ndarray, visible: bool = True, conf: float = 0.9,
               hip: np.ndarray | None = None) -> None:
    """One legs-stage record: the legs (and the hip centre it located, camera_legs.extrinsics)
    when the person is in view, else a no-person frame."""
    e = LegsEstimate(LegsState.OK if visible else LegsState.NO_PERSON, legs if visible else None,
                     np.full(len(LEG), conf if visible else 0.0), hip_world=hip, hip_confidence=conf)
    record.write_legs(r.claim(), e, t_ns, 0)
    r.commit()


def test_ground_truth_without_camera_is_untouched():
    f = LowerBodyFuser(FusionConfig(), None)
    p = upper_pose(0)
    p.src[:] = JointSource.GROUND_TRUTH
    assert f(p) is p


def test_spine3_head_and_hands_stay_put_and_feet_on_floor():
    f = LowerBodyFuser(FusionConfig(), None)
    p = upper_pose(10**9)
    g0, r0 = fk.forward_kinematics(p.root, p.quats)
    out = f(p)
    g1, r1 = fk.forward_kinematics(out.root, out.quats)
    for j in ("spine3", "head", "left_wrist", "right_wrist"):
        assert np.allclose(g0[J[j]], g1[J[j]], atol=1e-5), j
    assert quat.geodesic_angle(r0[J["spine3"]], r1[J["spine3"]]) < 1e-5
    # the pelvis is upright with spine3's heading; the spine shares the lean
    up = quat.rotate(r1[0], [0, 1, 0])
    assert up[1] > 0.9999
    assert quat.geodesic_angle(out.quats[J["spine1"]], quat.identity()) > 0.05
    assert g1[[J["left_ankle"], J["right_ankle"]], 1].min() >= ANKLE_REST_HEIGHT - 1e-4
    assert out.flags & Flag.LEGS_FALLBACK and (out.src[LEG] == JointSource.FALLBACK).all()


def test_camera_legs_used_then_blend_to_stance_when_lost(legs_ring):
    cfg = FusionConfig(ground_feet=False)
    f = LowerBodyFuser(cfg, legs_ring)
    legs = stance_legs()
    legs[smpl.LOWER_BODY.index(J["left_knee"])] = quat.from_axis_angle([1, 0, 0], 0.8)
    legs[smpl.LOWER_BODY.index(J["left_hip"])] = quat.from_axis_angle([1, 0, 0], -0.5)
    t = 10**9
    for i in range(30):  # 1 s of camera at 30 fps, 3 pose frames per camera frame
        write_legs(legs_ring, t - 40_000_000, legs)
        for _ in range(3):
            out = f(upper_pose(t))
            t += 11_111_111
    assert (out.src[LEG] == JointSource.CAMERA).all() and out.flags & Flag.PERSON_VISIBLE
    assert not out.flags & Flag.LEGS_FALLBACK
    assert np.all(quat.geodesic_angle(out.quats[LEG], legs) < np.deg2rad(2))
    # the camera loses the person: within 0.5 s the legs are the stance
    write_legs(legs_ring, t, legs, visible=False)
    t_lost = t
    while t - t_lost < 0.55e9:
        out = f(upper_pose(t))
        t += 11_111_111
    assert out.flags & Flag.LEGS_FALLBACK and (out.src[LEG] == JointSource.FALLBACK).all()
    assert np.all(quat.geodesic_angle(out.quats[LEG], stance_legs()) < 1e-5)


def test_stale_legs_count_as_lost(legs_ring):
    f = LowerBodyFuser(FusionConfig(ground_feet=False, legs_max_age_s=0.1), legs_ring)
    write_legs(legs_ring, 0, stance_legs())
    out = f(upper_pose(int(0.5e9)))
    assert (out.src[LEG] == JointSource.FALLBACK).all()


def test_prewarm_leaves_no_trace(legs_ring):
    """The pre-warm run before the next input must not change what that input gives."""
    a = LowerBodyFuser(FusionConfig(), legs_ring)
    b = LowerBodyFuser(FusionConfig(), legs_ring)
    prev = None
    for i in range(1, 60):
        if i % 3 == 0:  # camera legs at 30 Hz, moving
            legs = stance_legs()
            legs[0] = quat.from_axis_angle([1, 0, 0], 0.4 * np.sin(i / 10))
            write_legs(legs_ring, int((i - 3) / 90 * 1e9), legs)
        p = upper_pose(int(i / 90 * 1e9), lean=0.3 + 0.1 * np.sin(i / 7))
        if prev is not None:
            b.prewarm(prev)  # as the fusion stage does before each frame, on the last input
        x, y = a(p), b(p)
        prev = p
        assert np.array_equal(x.quats, y.quats) and np.array_equal(x.root, y.root) and x.flags == y.flags
        assert np.array_equal(x.src, y.src) and np.allclose(x.conf, y.conf)



def test_camera_hip_centre_in_the_legs_ring_places_the_pelvis(legs_ring):
    """The legs ring's hip centre tilts the published pelvis so its hips are there, while
    spine3 (so head and hands) stays exactly where the upper body put it."""
    cfg = FusionConfig(ground_feet=False)
    plain = LowerBodyFuser(cfg, None, always=True)
    f = LowerBodyFuser(cfg, legs_ring)
    dt = int(1e9 / 90)
    first = f(upper_pose(0))
    g0, r0 = fk.forward_kinematics(first.root, first.quats)
    mid0 = 0.5 * (g0[J["left_hip"]] + g0[J["right_hip"]])
    fwd = quat.rotate(r0[J["spine3"]], np.array([0.0, 0.0, 1.0]))
    fwd[1] = 0
    seen = mid0 - 0.06 * fwd / np.linalg.norm(fwd)     # the camera sees the hips 6 cm further back
    for i in range(1, 60):
        if i % 3 == 0:
            write_legs(legs_ring, (i - 4) * dt, stance_legs(), hip=seen)
        out = f(upper_pose(i * dt))
    base = plain(upper_pose(59 * dt))
    g, r = fk.forward_kinematics(out.root, out.quats)
    gb, rb = fk.forward_kinematics(base.root, base.quats)
    mid = 0.5 * (g[J["left_hip"]] + g[J["right_hip"]])
    assert out.src[0] == JointSource.CAMERA and base.src[0] != JointSource.CAMERA
    assert np.linalg.norm(mid - seen) < 0.02 < np.linalg.norm(0.5 * (gb[J["left_hip"]] + gb[J["right_hip"]]) - seen)
    assert np.allclose(g[J["spine3"]], gb[J["spine3"]], atol=1e-6)
    assert quat.geodesic_angle(r[J["spine3"]], rb[J["spine3"]]) < 1e-5


def test_every_part_with_state_is_in_the_fusion_state():
    """Pre-warm copies FusionState whole: a part whose state is not in it would be changed
    by every pre-warm run."""
    import dataclasses

    from virtooair.fusion.lower_body import FusionState
    f = LowerBodyFuser(FusionConfig(pelvis_from_camera=True), None)
    with_state = {name for name, part in vars(f).items() if hasattr(part, "state")}
    assert with_state and with_state <= {fl.name for fl in dataclasses.fields(FusionState)}
    live, copy = f.state, f.state.copy()
    for fl in dataclasses.fields(FusionState):
        if getattr(live, fl.name) is not None:  # optional parts (learned legs) absent here
            assert getattr(copy, fl.name) is not getattr(live, fl.name)
