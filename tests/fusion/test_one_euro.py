"""The One-Euro pose filter (fusion.one_euro) and the Vive trackers' use of it (fusion.trackers):
deterministic inputs on the sample clock, so nothing here can flake."""
import math

import numpy as np
import pytest
from virtooair.config import Config, FusionConfig
from virtooair.core import quat
from virtooair.fusion import one_euro as E
from virtooair.fusion import trackers as T

DT = round(1e9 / 90)
STILL = (0.1, 0.9, -0.2)
UP = (0.0, 0.0, 0.0, 1.0)


def run(poses, p: E.Params = E.Params(), t0: int = 10**9, dt: int = DT):
    f, out = None, []
    for i, (pos, rot) in enumerate(poses):
        f = E.step(f, t0 + i * dt, pos, rot, p)
        out.append(f)
    return out


def test_the_first_pose_and_a_still_pose_pass_exactly():
    out = run([(STILL, UP)] * 50)
    assert all(o.pos == STILL and o.rot == UP for o in out)
    assert out[-1].speed == 0.0 and out[-1].ang_speed == 0.0


def test_a_still_trackers_jitter_is_smoothed():
    """2 mm of white jitter per axis on a still tracker: the filtered position scatters a small
    fraction of that, and so does its rotation under 0.5° of jitter."""
    rng = np.random.default_rng(0)
    n = 900
    pos = np.array(STILL) + rng.normal(0.0, 0.002, (n, 3))
    rot = quat.mul(np.array(UP), quat.from_rotvec(np.deg2rad(rng.normal(0.0, 0.5, (n, 3)))))
    out = run([(tuple(p), tuple(q)) for p, q in zip(pos.tolist(), rot.tolist(), strict=True)])
    fp = np.array([o.pos for o in out[90:]])
    assert np.std(fp - STILL, axis=0).max() < 0.25 * 0.002
    ang = [math.degrees(quat.geodesic_angle(np.array(o.rot), np.array(UP))) for o in out[90:]]
    raw = [math.degrees(quat.geodesic_angle(q, np.array(UP))) for q in rot[90:]]
    assert np.mean(ang) < 0.3 * np.mean(raw)


@pytest.mark.parametrize("speed", [0.5, 1.3, 3.0])
def test_a_moving_tracker_lags_as_the_cutoff_says(speed):
    """At constant speed the filter settles to the lag of an exponential low-pass at the
    raised cutoff (``lag_s``), within a few per cent (the discrete step), and well under the
    30 ms issue 27 allows the pelvis and feet at walking speed."""
    p = E.Params()
    n = 180
    out = run([((speed * i / 90, 0.9, 0.0), UP) for i in range(n)], p)
    lag = (speed * (n - 1) / 90 - out[-1].pos[0]) / speed
    assert out[-1].speed == pytest.approx(speed, rel=0.02)
    assert lag == pytest.approx(E.lag_s(p, speed), rel=0.1)
    if speed >= 1.3:
        assert lag < 0.030


def test_a_turning_tracker_follows():
    w = 3.0                                  # rad/s about y
    out = run([((0.0, 0.9, 0.0), tuple(quat.from_axis_angle([0, 1, 0], w * i / 90))) for i in range(180)])
    shown = 2.0 * math.atan2(out[-1].rot[1], out[-1].rot[3])
    assert out[-1].ang_speed == pytest.approx(w, rel=0.02)
    assert 0 < (w * 179 / 90 - shown) / w < 1.0 / (2 * math.pi * (1.0 + 2.0 * w)) * 1.1
    assert abs(sum(x * x for x in out[-1].rot) - 1.0) < 1e-12


@pytest.mark.parametrize("dt_ns", [int(E.MAX_GAP_S * 1e9) + 1, 0, -DT])
def test_a_gap_or_time_going_back_restarts_at_the_new_pose(dt_ns):
    f = E.step(None, 10**9, STILL, UP, E.Params())
    f = E.step(f, 10**9 + DT, (0.2, 0.9, -0.2), UP, E.Params())
    moved = (1.0, 0.5, 0.0)
    g = E.step(f, f.t_ns + dt_ns, moved, UP, E.Params())
    assert g.pos == moved and g.speed == 0.0 and g.t_ns == f.t_ns + dt_ns


@pytest.mark.parametrize("kw", [{"min_cutoff_hz": 0.0}, {"beta": -1.0}, {"d_cutoff_hz": -2.0},
                                {"beta_rot": -0.1}])
def test_bad_parameters_are_refused(kw):
    with pytest.raises(ValueError, match="one-euro"):
        E.Params(**kw)


def _tracker(pos) -> dict:
    off = T.DEFAULT_OFFSETS["left_foot"]
    rot = np.array(off.rot)                                   # the joint turned as the identity
    return {"left_foot": np.concatenate((np.add(pos, off.pos), rot))}


def test_tracker_joints_are_filtered_and_a_dropout_restarts_the_filter():
    rng = np.random.default_rng(1)
    f = T.TrackerFusion()
    raw = T.TrackerFusion(smoothing=None)
    shown, meas = [], []
    for i in range(270):
        p = np.array(STILL) + rng.normal(0.0, 0.002, 3)
        for x in (f, raw):
            x.update(10**9 + i * DT, _tracker(p))
        shown.append(f.state.roles["left_foot"].pos)
        meas.append(raw.state.roles["left_foot"].pos)
        np.testing.assert_allclose(meas[-1], p, atol=1e-12)        # unfiltered: the measured joint
    assert np.std(np.array(shown[90:]), axis=0).max() < 0.3 * np.std(np.array(meas[90:]), axis=0).min()
    f.update(10**9 + 270 * DT, {})                              # lost for a sample
    assert f.state.roles["left_foot"].filt is None
    back = (0.5, 0.1, 0.4)
    f.update(10**9 + 271 * DT, _tracker(back))
    np.testing.assert_allclose(f.state.roles["left_foot"].pos, back, atol=1e-12)   # the measured pose, at once


def test_the_config_sets_the_trackers_filter():
    cfg = Config()
    assert T.from_config(cfg).smoothing == E.Params(cfg.fusion.tracker_smoothing_hz, cfg.fusion.tracker_smoothing_beta)
    assert T.from_config(cfg).smoothing == T.SMOOTHING
    off = Config(fusion=FusionConfig(tracker_smoothing_hz=0.0))
    assert T.from_config(off).smoothing is None
