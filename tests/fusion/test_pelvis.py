"""The camera-placed pelvis (fusion.pelvis)."""
import math

import numpy as np

from virtooair.core import fk, quat, smpl
from virtooair.core import scalar as S
from virtooair.fusion import pelvis as pv

J = smpl.J


def _hips_and_spine3(pelvis, spine3):
    """Hip centre and spine3 position of a body with this pelvis (thirds split), root at 0."""
    local = quat.identity((24,))
    local[0] = pelvis
    local[[J["spine1"], J["spine2"], J["spine3"]]] = pv.split_spine(tuple(pelvis), tuple(spine3))
    gpos, grot = fk.forward_kinematics(np.zeros(3), local)
    assert quat.geodesic_angle(grot[J["spine3"]], spine3) < 1e-9
    return 0.5 * (gpos[J["left_hip"]] + gpos[J["right_hip"]]), gpos[J["spine3"]]


def test_hips_to_spine3_matches_forward_kinematics():
    rng = np.random.default_rng(0)
    for _ in range(20):
        p, s3 = quat.normalize(rng.normal(size=4)), quat.normalize(rng.normal(size=4))
        hip, top = _hips_and_spine3(p, s3)
        assert np.allclose(pv.hips_to_spine3(S.quat(p), S.quat(s3)), top - hip, atol=1e-12)


def test_pelvis_tilts_until_the_hips_are_where_the_camera_sees_them():
    heading = S.from_axis_angle((0.0, 1.0, 0.0), 0.7)
    spine3 = S.mul(heading, S.from_axis_angle((1.0, 0.0, 0.0), 0.5))   # leaning forward
    truth = S.mul(heading, S.from_axis_angle((1.0, 0.0, 0.0), 0.3))    # the pelvis tilts too
    hip, top = _hips_and_spine3(np.array(truth), np.array(spine3))
    got = pv.pelvis_toward(heading, spine3, tuple(top - hip))
    assert abs(pv.tilt_of(got, heading) - 0.3) < 0.01
    g_hip, g_top = _hips_and_spine3(np.array(got), np.array(spine3))
    assert np.linalg.norm((g_top - g_hip) - (top - hip)) < 0.002
    # the heading (twist about y) is the chest's, whatever the observation
    tw = S.twist_y(S.mul(S.conj(heading), got))
    assert abs(S.twist_angle(tw, (0.0, 1.0, 0.0))) < 1e-9


def test_observations_follow_the_user_and_lapse_back_to_upright():
    cp = pv.CameraPelvis(blend_s=0.5, max_age_s=0.25)
    heading = S.IDENTITY
    spine3 = S.from_axis_angle((1.0, 0.0, 0.0), 0.4)
    truth = S.from_axis_angle((1.0, 0.0, 0.0), 0.25)
    hip, top = _hips_and_spine3(np.array(truth), np.array(spine3))
    dt = int(1e9 / 90)
    for i in range(90):                          # 1 s: the camera sees the hips every 3rd frame
        t = i * dt
        p, from_cam = cp.pelvis(t, heading, spine3)
        cp.remember(t, tuple(top), heading)
        if i % 3 == 0 and i >= 3:
            cp.observe(t - 4 * dt, tuple(hip))  # captured ~44 ms before it arrives
    assert from_cam and abs(pv.tilt_of(p, heading) - 0.25) < 0.01
    angles = []
    for i in range(90, 180):                     # the camera loses the person
        p, from_cam = cp.pelvis(i * dt, heading, spine3)
        angles.append(pv.tilt_of(p, heading))
    assert not from_cam and angles[-1] < 1e-9
    assert angles[int(0.25 * 90) + int(0.5 * 90) + 1] < 1e-9  # stale after 0.25 s, upright 0.5 s later
    assert all(np.diff(angles) <= 1e-12)


def test_implausible_observation_is_ignored():
    cp = pv.CameraPelvis()
    cp.remember(0, (0.0, 1.3, 0.0), S.IDENTITY)
    cp.observe(0, (0.0, 1.6, 0.0))               # "hips" above the chest: not believed
    p, from_cam = cp.pelvis(1, S.IDENTITY, S.IDENTITY)
    assert not from_cam and pv.tilt_of(p, S.IDENTITY) < 1e-9
    cp.observe(0, (math.nan, 1.0, 0.0))           # non-finite: ignored
    assert cp.pelvis(2, S.IDENTITY, S.IDENTITY)[1] is False


def test_spine_split_reaches_spine3_in_equal_parts_under_an_upright_pelvis():
    rng = np.random.default_rng(0)
    for _ in range(20):
        s3 = S.quat(quat.normalize(rng.normal(size=4)))
        pelvis = S.canonical(S.twist_y(s3))
        assert abs(pelvis[0]) < 1e-12 and abs(pelvis[2]) < 1e-12          # a pure rotation about y
        s1, s2, s3l = pv.split_spine(pelvis, s3)
        got = S.mul(S.mul(S.mul(pelvis, s1), s2), s3l)
        assert quat.geodesic_angle(got, s3) < 1e-9
        assert abs(quat.geodesic_angle(s1, quat.identity()) - quat.geodesic_angle(s3l, quat.identity())) < 1e-9
        # the float version is the array one
        ref = quat.slerp(quat.identity(), quat.mul(quat.conj(pelvis), s3), 1 / 3)
        assert quat.geodesic_angle(s1, ref) < 1e-9


def test_a_new_hip_observation_is_handed_over_not_stepped():
    """The hips seen at a new tilt: the shown pelvis turns there by a smoothstep over
    ``handover_s`` (no frame takes more than smoothstep's steepest share of the step) and
    then stays exactly on it; with no handover it steps in one frame."""
    spine3 = S.from_axis_angle((1.0, 0.0, 0.0), 0.4)
    dt = int(1e9 / 90)

    def tilts(handover_s: float) -> list[float]:
        cp = pv.CameraPelvis(blend_s=0.0, max_age_s=0.25, alpha=1.0, handover_s=handover_s)
        out = []
        for i in range(60):
            t = i * dt
            truth = S.from_axis_angle((1.0, 0.0, 0.0), 0.1 if i < 30 else 0.3)
            hip, top = _hips_and_spine3(np.array(truth), np.array(spine3))
            cp.remember(t, tuple(top), S.IDENTITY)
            if i % 3 == 0 and i >= 3:                      # the camera every 3rd frame
                cp.observe(t, tuple(hip))
            p, _ = cp.pelvis(t, S.IDENTITY, spine3)
            out.append(pv.tilt_of(p, S.IDENTITY))
        return out

    bare, spread = tilts(0.0), tilts(0.05)
    step = bare[30] - bare[29]
    assert abs(step - 0.2) < 0.01                          # the bare pelvis steps at the new observation
    n = math.ceil(0.05 * 90)
    assert max(np.diff(spread[29:30 + n + 1])) <= 1.5 * step / (0.05 * 90) + 1e-3
    assert abs(spread[30 + n] - bare[30 + n]) < 1e-9       # handed over within handover_s
    assert spread[3] == bare[3]                            # the first observation: nothing shown before
    assert np.allclose(spread[10:30], bare[10:30], atol=1e-12)   # the same hips again: nothing to hand over
