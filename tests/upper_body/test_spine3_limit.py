"""spine3 within what the legs allow (``assemble.limit_spine3``): a lean that would lift the
pelvis hung below spine3 above the standing legs' reach is taken back toward upright just
far enough, the head staying exactly on the headset and the heading kept."""
import numpy as np
import pytest

from virtooair.core import fk, quat, smpl
from virtooair.core import scalar as s
from virtooair.fusion.pelvis import spine3_world, split_spine
from virtooair.upper_body import assemble

J = smpl.J
UP = np.array([0.0, 1.0, 0.0])


def _lean(deg: float, yaw_deg: float, axis=(1.0, 0.0, 0.0)) -> np.ndarray:
    yaw = quat.from_axis_angle(UP, np.deg2rad(yaw_deg))
    a = np.asarray(axis, float)
    return quat.mul(quat.from_axis_angle(a / np.linalg.norm(a), np.deg2rad(deg)), yaw)


def _tilt_deg(q) -> float:
    return float(np.rad2deg(np.arccos(np.clip(quat.rotate(q, UP) @ UP, -1, 1))))


def _pelvis_y(head, rot, neck) -> float:
    return assemble.hung_pelvis_y(s.vec(head), s.quat(rot), s.quat(neck))


def test_limits_are_the_default_bodys():
    rest = fk.rest_positions()
    assert smpl.PELVIS_HEIGHT < assemble.PELVIS_MAX_HEIGHT < smpl.PELVIS_HEIGHT + 0.01   # rest pose ≈ standing
    assert assemble.SPINE_LENGTH == pytest.approx(rest[J["spine3"], 1], abs=1e-3)
    assert assemble.pelvis_max_y(0.5) == pytest.approx(0.5 + assemble.PELVIS_MAX_HEIGHT)
    tall = assemble.pelvis_max_y(0.0, assemble.DEFAULT_HEAD_HEIGHT * 1.1)
    assert tall + assemble.SPINE_LENGTH == pytest.approx((assemble.PELVIS_MAX_HEIGHT + assemble.SPINE_LENGTH) * 1.1)
    # a shorter user never lowers the default body's limit; unknown / bad heights are ignored
    for hh in (assemble.DEFAULT_HEAD_HEIGHT * 0.8, 0.0, float("nan"), -1.0):
        assert assemble.pelvis_max_y(0.0, hh) == pytest.approx(assemble.PELVIS_MAX_HEIGHT)


def test_hung_pelvis_is_the_fusions():
    """The pelvis the fusion hangs from spine3 (upright, spine bent in thirds) is the one measured."""
    rot, neck = _lean(35, 50), quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), 0.2)
    head = np.array([0.2, 1.5, 0.1])
    s3 = assemble.spine3_from_head(head, rot, neck)
    pelvis = s.canonical(s.twist_y(s.quat(rot)))
    p3, r3 = spine3_world((0.0, 0.0, 0.0), pelvis, *split_spine(pelvis, s.quat(rot)))
    assert quat.geodesic_angle(np.array(r3), rot) < 1e-9
    assert _pelvis_y(head, rot, neck) == pytest.approx(s3[1] - p3[1], abs=1e-12)


@pytest.mark.parametrize("lean,yaw,axis", [(50, 0, (1, 0, 0)), (-45, 120, (1, 0, 0)), (60, -70, (0, 0, 1)),
                                           (40, 30, (1, 0, 1))])
def test_lean_taken_back_just_to_the_limit(lean, yaw, axis):
    neck = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.deg2rad(10.0))
    rot = _lean(lean, yaw, axis)
    head = np.array([0.3, 1.55, -0.2])
    y0 = _pelvis_y(head, rot, neck)
    upright = _pelvis_y(head, _lean(0, yaw), neck)
    assert upright < y0
    max_y = 0.5 * (y0 + upright)                                  # between upright and the lean
    r = assemble.lowered_spine3(s.vec(head), s.quat(rot), s.quat(neck), max_y)
    assert r is not None
    r = np.array(r)
    assert _pelvis_y(head, r, neck) == pytest.approx(max_y, abs=1.5e-6)
    assert _pelvis_y(head, r, neck) <= max_y
    # the head stays where it was, the heading is the network's, the lean only smaller
    local = quat.identity((24,))
    local[J["neck"]] = neck
    g = assemble.upper_fk(assemble.spine3_from_head(head, r, neck), r, local)
    assert np.allclose(g[J["head"]], head, atol=1e-12)
    assert quat.geodesic_angle(quat.canonical(s.twist_y(s.quat(r))), quat.canonical(s.twist_y(s.quat(rot)))) < 1e-9
    assert 0.0 < _tilt_deg(r) < _tilt_deg(rot) - 1.0
    # no smaller correction would do: a slightly larger lean is above the limit again
    assert _pelvis_y(head, quat.slerp(r, rot, 0.02), neck) > max_y


def test_nothing_to_do_when_low_enough_or_upright():
    neck = quat.identity()
    head = np.array([0.0, 1.55, 0.0])
    rot = _lean(30, 0)
    y0 = _pelvis_y(head, rot, neck)
    assert assemble.lowered_spine3(s.vec(head), s.quat(rot), s.quat(neck), y0 + 0.01) is None
    assert assemble.lowered_spine3(s.vec(head), s.quat(_lean(0, 40)), s.quat(neck), 0.0) is None


def test_head_too_high_for_any_lean_gives_the_lowest_pelvis():
    """The headset wins (a jump, tiptoes): the pelvis as low as a turn toward upright puts it."""
    neck = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.deg2rad(-25.0))     # head leans back
    rot = _lean(70, 10)
    head = np.array([0.0, 2.2, 0.0])
    r = assemble.lowered_spine3(s.vec(head), s.quat(rot), s.quat(neck), 1.0)
    assert r is not None
    got = _pelvis_y(head, np.array(r), neck)
    ys = [_pelvis_y(head, quat.slerp(_lean(0, 10), rot, f), neck) for f in np.linspace(0, 1, 2001)]
    assert min(ys) <= got <= min(ys) + 2e-3 and got > 1.0


def test_limit_spine3_moves_spine3_and_keeps_the_head():
    rot = _lean(55, -20)
    t = assemble.Targets(np.array([0.1, 1.56, 0.0]), quat.identity(), {}, {}, quat.identity())
    local = quat.identity((24,))
    ub = assemble.UpperBody(assemble.spine3_from_head(t.head_pos, rot, local[J["neck"]]), rot, local)
    y0 = _pelvis_y(t.head_pos, rot, local[J["neck"]])
    assert not assemble.limit_spine3(ub, t, y0 + 1e-3)
    assert assemble.limit_spine3(ub, t, y0 - 0.05)
    assert _pelvis_y(t.head_pos, ub.spine3_rot, local[J["neck"]]) == pytest.approx(y0 - 0.05, abs=1.5e-6)
    assert np.allclose(ub.spine3_pos, assemble.spine3_from_head(t.head_pos, ub.spine3_rot, local[J["neck"]]))
    assert np.allclose(assemble.upper_fk(ub.spine3_pos, ub.spine3_rot, ub.local)[J["head"]], t.head_pos, atol=1e-12)
