"""spine3 within what the legs allow (``assemble.limit_spine3``): a lean that would lift
spine3 above the standing legs' reach is taken back toward upright just far enough, the
head staying exactly on the headset and the heading kept."""
import math

import numpy as np
import pytest

from virtooair.core import fk, quat, smpl
from virtooair.core import scalar as s
from virtooair.fusion.grounding import ANKLE_REST_HEIGHT
from virtooair.upper_body import assemble

J = smpl.J
UP = np.array([0.0, 1.0, 0.0])


def _lean(deg: float, yaw_deg: float, axis=(1.0, 0.0, 0.0)) -> np.ndarray:
    yaw = quat.from_axis_angle(UP, np.deg2rad(yaw_deg))
    a = np.asarray(axis, float)
    return quat.mul(quat.from_axis_angle(a / np.linalg.norm(a), np.deg2rad(deg)), yaw)


def _tilt_deg(q) -> float:
    return float(np.rad2deg(np.arccos(np.clip(quat.rotate(q, UP) @ UP, -1, 1))))


def _spine3_y(head, rot, neck) -> float:
    return float(assemble.spine3_from_head(head, rot, neck)[1])


def test_standing_height_is_the_default_bodys():
    rest = fk.rest_positions()
    standing = smpl.PELVIS_HEIGHT + rest[J["spine3"], 1]           # the rest pose, feet on the floor
    assert standing < assemble.SPINE3_MAX_HEIGHT < standing + 0.01
    assert ANKLE_REST_HEIGHT > 0
    assert assemble.spine3_max_y(0.5) == pytest.approx(0.5 + assemble.SPINE3_MAX_HEIGHT)
    tall = assemble.spine3_max_y(0.0, assemble.DEFAULT_HEAD_HEIGHT * 1.1)
    assert tall == pytest.approx(assemble.SPINE3_MAX_HEIGHT * 1.1)
    # a shorter user never lowers the default body's limit; unknown / bad heights are ignored
    for hh in (assemble.DEFAULT_HEAD_HEIGHT * 0.8, 0.0, float("nan"), -1.0):
        assert assemble.spine3_max_y(0.0, hh) == pytest.approx(assemble.SPINE3_MAX_HEIGHT)


@pytest.mark.parametrize("lean,yaw,axis", [(50, 0, (1, 0, 0)), (-45, 120, (1, 0, 0)), (60, -70, (0, 0, 1)),
                                           (40, 30, (1, 0, 1))])
def test_lean_taken_back_just_to_the_limit(lean, yaw, axis):
    neck = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.deg2rad(10.0))
    rot = _lean(lean, yaw, axis)
    head = np.array([0.3, 1.55, -0.2])
    y0 = _spine3_y(head, rot, neck)
    upright = _spine3_y(head, _lean(0, yaw), neck)
    max_y = 0.5 * (y0 + max(upright, y0 - 0.2))                   # between upright and the lean
    r = assemble.lowered_spine3(s.vec(head), s.quat(rot), s.quat(neck), max_y)
    assert r is not None
    r = np.array(r)
    assert _spine3_y(head, r, neck) == pytest.approx(max_y, abs=1e-9)
    # the head stays where it was, the heading is the network's, the lean only smaller
    ub = assemble.UpperBody(assemble.spine3_from_head(head, r, neck), r, quat.identity((24,)))
    ub.local[J["neck"]] = neck
    g = assemble.upper_fk(ub.spine3_pos, ub.spine3_rot, ub.local)
    assert np.allclose(g[J["head"]], head, atol=1e-12)
    assert quat.geodesic_angle(quat.canonical(s.twist_y(s.quat(r))), quat.canonical(s.twist_y(s.quat(rot)))) < 1e-9
    assert 0.0 < _tilt_deg(r) < _tilt_deg(rot) - 1.0
    # no smaller correction would do: a slightly larger lean is above the limit again
    back = quat.slerp(r, rot, 0.02)
    assert _spine3_y(head, back, neck) > max_y


def test_nothing_to_do_when_low_enough_or_upright():
    neck = quat.identity()
    head = np.array([0.0, 1.55, 0.0])
    rot = _lean(30, 0)
    y0 = _spine3_y(head, rot, neck)
    assert assemble.lowered_spine3(s.vec(head), s.quat(rot), s.quat(neck), y0 + 0.01) is None
    assert assemble.lowered_spine3(s.vec(head), s.quat(_lean(0, 40)), s.quat(neck), 0.0) is None


def test_head_too_high_for_any_lean_gives_the_lowest_spine3():
    """The headset wins (a jump, tiptoes): spine3 as low as any turn toward upright puts it."""
    neck = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.deg2rad(-25.0))     # head leans back
    rot = _lean(70, 10)
    head = np.array([0.0, 2.2, 0.0])
    r = assemble.lowered_spine3(s.vec(head), s.quat(rot), s.quat(neck), 1.0)
    assert r is not None
    got = _spine3_y(head, np.array(r), neck)
    ys = [_spine3_y(head, quat.slerp(_lean(0, 10), rot, f), neck) for f in np.linspace(0, 1, 2001)]
    assert got == pytest.approx(min(ys), abs=1e-6) and got > 1.0


def test_limit_spine3_moves_spine3_and_keeps_the_head():
    rot = _lean(55, -20)
    t = assemble.Targets(np.array([0.1, 1.56, 0.0]), quat.identity(), {}, {})
    local = quat.identity((24,))
    ub = assemble.UpperBody(assemble.spine3_from_head(t.head_pos, rot, local[J["neck"]]), rot, local)
    assert not assemble.limit_spine3(ub, t, ub.spine3_pos[1] + 1e-3)
    max_y = float(ub.spine3_pos[1]) - 0.05
    assert assemble.limit_spine3(ub, t, max_y)
    assert ub.spine3_pos[1] == pytest.approx(max_y, abs=1e-9)
    assert np.allclose(assemble.upper_fk(ub.spine3_pos, ub.spine3_rot, ub.local)[J["head"]], t.head_pos, atol=1e-12)
    assert math.isfinite(float(ub.spine3_rot.sum()))
