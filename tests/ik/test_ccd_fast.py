"""The scalar CCD / assembly paths against the numpy reference implementations."""
import numpy as np
import pytest

from virtooair.core import fk, quat
from virtooair.upper_body import assemble as asm
from virtooair.ik import ccd
from virtooair.ik.baselines import ccd_reference
from virtooair.ik import chain as ch
from virtooair.core import scalar as s

from .helpers import random_poses


def test_scalar_maths_equals_core_quat():
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b = quat.normalize(rng.normal(size=4)), quat.normalize(rng.normal(size=4))
        v, u = rng.normal(size=3), rng.normal(size=3)
        t = float(rng.uniform())
        assert np.allclose(s.mul(tuple(a), tuple(b)), quat.mul(a, b), atol=1e-14)
        assert np.allclose(s.rotate(tuple(a), tuple(v)), quat.rotate(a, v), atol=1e-14)
        assert np.allclose(s.normalize(tuple(3 * a)), quat.normalize(3 * a), atol=1e-14)
        assert np.allclose(s.from_two_vectors(tuple(v), tuple(u)), quat.from_two_vectors(v, u), atol=1e-12)
        assert np.allclose(s.slerp_from_identity(tuple(a), t), quat.slerp(quat.identity(), a, t), atol=1e-12)
        axis = v / np.linalg.norm(v)
        assert np.allclose(s.from_axis_angle(tuple(axis), t * 3), quat.from_axis_angle(axis, t * 3), atol=1e-14)
        assert abs(s.twist_angle(tuple(a), tuple(axis)) - ch.flexion(a, axis)) < 1e-12
    # degenerate inputs behave like core.quat: zero → identity, opposite vectors → 180°
    assert s.normalize((0.0, 0.0, 0.0, 0.0)) == s.IDENTITY
    assert np.allclose(s.from_two_vectors((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)),
                       quat.from_two_vectors([1.0, 0, 0], [-1.0, 0, 0]))


def _near_start_case(rng, c):
    """A reachable target from a pose with a bent elbow, and a start 10° off it."""
    base_rot = quat.from_rotvec(rng.normal(size=3) * 0.3)
    truth = ch.rest_bent(c, rng.uniform(0.3, 2.0))
    truth[1] = quat.from_rotvec(rng.normal(size=3) * 0.8)
    truth[0] = quat.from_rotvec(rng.normal(size=3) * 0.1)
    pos, _ = ch.forward(c, np.zeros(3), base_rot, truth)
    start = quat.normalize(quat.mul(truth, quat.from_rotvec(rng.normal(size=(3, 3)) * 0.1)))
    return base_rot, start, pos[-1]


@pytest.mark.parametrize("side", ["left", "right"])
def test_fast_ccd_equals_the_numpy_reference_where_the_elbow_alone_gives_the_reach(side):
    rng = np.random.default_rng(11)
    c = ch.arm(side)
    compared = 0
    for _ in range(60):
        base_rot, start, target = _near_start_case(rng, c)
        ref = ccd_reference.solve(c, np.zeros(3), base_rot, start, target)
        fast = ccd.solve(c, np.zeros(3), base_rot, start, target)
        assert fast.reachable and fast.converged and fast.residual <= 1e-3
        if ref.converged and ref.iterations == 1:       # no collar reach step involved
            compared += 1
            assert fast.iterations == 1
            assert np.max(quat.geodesic_angle(fast.local, ref.local)) < 1e-6
            assert abs(fast.residual - ref.residual) < 1e-6
    assert compared >= 40


@pytest.mark.parametrize("side", ["left", "right"])
def test_fast_ccd_uses_the_collar_when_the_straight_arm_is_a_little_short(side):
    """Targets 2–20 mm beyond the straight arm from the start collar: the reference
    crawls with the damped collar; the reach step meets them in one sweep."""
    rng = np.random.default_rng(12)
    c = ch.arm(side)
    tested = 0
    for _ in range(60):
        base_rot = quat.from_rotvec(rng.normal(size=3) * 0.3)
        start = ch.rest_bent(c, rng.uniform(0.0, 0.3))
        start[1] = quat.from_rotvec(rng.normal(size=3) * 0.8)
        pos, _ = ch.forward(c, np.zeros(3), base_rot, start)
        d = (pos[3] - pos[1]) / np.linalg.norm(pos[3] - pos[1])
        straight = np.linalg.norm(c.offsets[1] + c.offsets[2])
        target = pos[1] + d * (straight + rng.uniform(0.002, 0.02))
        if np.linalg.norm(target - pos[0]) > c.lengths[0] + straight - 1e-3:
            continue                                     # beyond even the collar's help
        tested += 1
        r = ccd.solve(c, np.zeros(3), base_rot, start, target)
        assert r.reachable and r.converged and r.iterations == 1 and r.residual < 1e-6
        f = ch.flexion(r.local[2], c.hinge[2])
        assert -1e-9 <= f <= ch.ELBOW_MAX_FLEX                          # no hyperextension / flip
        assert np.rad2deg(quat.geodesic_angle(r.local[0], start[0])) < 25   # a modest collar turn
        slow = ccd_reference.solve(c, np.zeros(3), base_rot, start, target)
        assert slow.iterations > 1                       # the reference needed the crawl
    assert tested >= 20


def test_fast_ccd_folded_target_is_handled():
    """Target nearer the shoulder than a 160° elbow allows: the collar moves the shoulder
    away (or the result is flagged not converged) — never an exception or NaN."""
    c = ch.arm("left")
    start = ch.rest_bent(c, 2.5)
    pos, _ = ch.forward(c, np.zeros(3), quat.identity(), start)
    target = pos[1] + np.array([0.0, -0.02, 0.03])
    r = ccd.solve(c, np.zeros(3), quat.identity(), start, target)
    assert np.all(np.isfinite(r.local)) and r.reachable
    assert r.converged or r.iterations == ccd.DEFAULT_MAX_ITER
    assert ch.flexion(r.local[2], c.hinge[2]) <= ch.ELBOW_MAX_FLEX + 1e-9


def test_single_frame_assembly_equals_the_batched_path():
    data = random_poses(12, seed=4)
    sig = data.signals()
    tb = asm.device_targets(sig.hmd_pos, sig.hmd_rot, sig.ctrl_pos, sig.ctrl_rot)
    for i in range(len(data)):
        t1 = asm.device_targets(sig.hmd_pos[i], sig.hmd_rot[i], sig.ctrl_pos[i], sig.ctrl_rot[i])
        assert np.allclose(t1.head_pos, tb.head_pos[i], atol=1e-12)
        assert np.allclose(t1.head_rot, tb.head_rot[i], atol=1e-12)
        for side in ("left", "right"):
            assert np.allclose(t1.wrist_pos[side], tb.wrist_pos[side][i], atol=1e-12)
            assert np.allclose(t1.wrist_rot[side], tb.wrist_rot[side][i], atol=1e-12)
        s3r, neck = quat.normalize(sig.grot[i, 9]), data.local[i, 12]
        p1 = asm.spine3_from_head(t1.head_pos, s3r, neck)
        pb = asm.spine3_from_head(tb.head_pos[i:i + 1], s3r[None], neck[None])[0]
        assert np.allclose(p1, pb, atol=1e-12)
        # finish(): FK of the result puts the head and wrists at the devices' rotations
        ub = asm.finish(asm.UpperBody(p1, s3r, data.local[i].copy()), t1)
        loc = ub.local.copy()
        loc[0] = s3r
        loc[[asm.J["spine1"], asm.J["spine2"], asm.J["spine3"]]] = quat.identity()
        _, grot = fk.forward_kinematics(np.zeros(3), loc)
        assert quat.geodesic_angle(grot[asm.J["head"]], t1.head_rot) < 1e-9
        for side in ("left", "right"):
            assert quat.geodesic_angle(grot[asm.J[f"{side}_wrist"]], t1.wrist_rot[side]) < 1e-9
