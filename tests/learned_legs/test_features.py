"""Learned lower body: input features (shapes, heading normalisation, camera masking,
the live device window = the training one)."""
import numpy as np
import pytest

from virtooair.core import quat, smpl
from virtooair.fusion.learned_legs import LearnedLegs, valid_camera_legs
from virtooair.learned_legs import features as F
from virtooair.training import dataset

from .motions import walk

UP = np.array([0.0, 1.0, 0.0])


def _devices(root, local):
    s = dataset.virtual_vive(root, local)
    return s.hmd_pos, s.hmd_rot, s.ctrl_pos


def test_shapes_and_layout():
    root, local = walk(200)
    hp, hr, cp = _devices(root, local)
    x = F.device_window(hp, hr, cp, 0.0, F.window_frames(200, 90.0), np.arange(200))
    assert x.shape == (200, F.WINDOW * F.DEVICE_FEATURES) and x.dtype == np.float32
    assert F.camera_features(None, None, None).shape == (1, F.CAMERA_FEATURES + F.BASE_FEATURES)
    assert F.N_INPUTS == F.CAMERA_OFFSET + F.CAMERA_FEATURES + F.BASE_FEATURES
    assert F.N_OUTPUTS == 4 * (1 + len(smpl.LOWER_BODY)) + 1 + F.N_CONTACTS == F.CONTACT_COLUMN + 2
    # the window reaches back ~0.6 s and never before the first sample
    w = F.window_frames(200, 90.0)
    assert w[150, 0] == 150 and 50 <= 150 - w[150, -1] <= 60 and w[0].max() == 0


def test_device_features_do_not_depend_on_where_the_user_stands_or_faces():
    root, local = walk(200)
    hp, hr, cp = _devices(root, local)
    yaw = quat.from_axis_angle(UP, 2.1)
    shift = np.array([3.0, 0.0, -1.5])
    local2 = local.copy()
    local2[:, 0] = quat.mul(yaw, local[:, 0])
    hp2, hr2, cp2 = _devices(quat.rotate(yaw, root) + shift, local2)
    idx, fr = np.arange(200), F.window_frames(200, 90.0)
    a = F.device_window(hp, hr, cp, 0.0, fr, idx)
    b = F.device_window(hp2, hr2, cp2, 0.0, fr, idx)
    np.testing.assert_allclose(a, b, atol=2e-5)
    # but a raised floor lowers every height
    c = F.device_window(hp, hr, cp, 0.2, fr, idx)
    np.testing.assert_allclose(c[:, 1] - a[:, 1], -0.2, atol=1e-5)


def test_camera_features_masked_when_absent_or_too_old():
    legs = quat.identity((3, F.N_LEG))
    conf = np.full((3, F.N_LEG), 0.8)
    x = F.camera_features(legs, conf, np.array([0.05, np.nan, F.MAX_AGE_S + 0.1]), quat.identity((3,)),
                          quat.identity((3,)))
    assert x[0, 0] == 1.0 and abs(x[0, 1] - 0.05) < 1e-6 and np.allclose(x[0, 2:2 + F.N_LEG], 0.8)
    assert not x[1, :F.CAMERA_FEATURES].any() and not x[2, :F.CAMERA_FEATURES].any()
    assert not F.camera_features(None, None, None)[:, :F.CAMERA_FEATURES].any()
    # the residual bases: the camera's rotation where it saw the joint, else the identity
    conf[0, 3] = 0.1
    x = F.camera_features(quat.from_axis_angle(UP, np.full((3, F.N_LEG), 0.4)), conf, np.array([0.05, np.nan, 1.0]),
                          quat.identity((3,)), quat.identity((3,)))
    b = x[:, F.CAMERA_FEATURES:].reshape(3, F.N_LEG, 4)
    assert np.allclose(b[0, 4:], quat.from_axis_angle(UP, 0.4), atol=1e-6)
    assert np.allclose(b[0, 3], [0, 0, 0, 1]) and np.allclose(b[1:], [0, 0, 0, 1])


@pytest.mark.parametrize("sink_m", [0.0, 2.0])
def test_live_window_equals_the_training_window(sink_m):
    """Also with the body sinking 2 m through the floor (a wrong floor): both keep the headset
    ``HEAD_MIN_M`` over the floor the window is measured from."""
    root, local = walk(300)
    root = root.copy()
    root[:, 1] -= np.linspace(0.0, sink_m, 300)
    hp, hr, cp = _devices(root, local)
    batch = F.device_window(hp, hr, cp, 0.05, F.window_frames(300, 90.0), np.arange(300))
    ll = LearnedLegs("/nonexistent/lower_body.onnx", floor_y=0.05)
    assert ll.degraded
    live = np.concatenate([ll.inputs(10**9 + int(round(i * 1e9 / 90)), root[i], local[i])[0] for i in range(300)])
    np.testing.assert_allclose(live[:, :F.WINDOW * F.DEVICE_FEATURES], batch, atol=1e-5)
    s = dataset.virtual_vive(root, local)
    np.testing.assert_allclose(live[:, F.WINDOW * F.DEVICE_FEATURES:F.CAMERA_OFFSET],
                               F.torso_features(s.grot[:, smpl.J["spine3"]], s.hmd_rot), atol=1e-5)
    assert not live[:, F.CAMERA_OFFSET:F.BASE_OFFSET].any()     # no camera seen ...
    np.testing.assert_array_equal(F.bases(live), np.broadcast_to([0, 0, 0, 1.0], (300, F.N_QUATS, 4)))


def test_camera_input_validation():
    good = quat.identity((F.N_LEG,))
    conf = np.full(F.N_LEG, 0.7)
    assert valid_camera_legs(good, conf)
    bad = good.copy()
    bad[2, 0] = np.nan
    assert not valid_camera_legs(bad, conf)
    assert not valid_camera_legs(good * 1.5, conf)              # not unit
    assert not valid_camera_legs(good, np.full(F.N_LEG, np.inf))
    assert not valid_camera_legs(good, np.full(F.N_LEG, 1.5))
    assert not valid_camera_legs(good[:4], conf[:4])


def test_decode_round_trips_the_targets():
    root, local = walk(50)
    s = dataset.virtual_vive(root, local)
    q, h = F.targets(s.grot[:, 0], local[:, list(smpl.LOWER_BODY)], root[:, 1], s.hmd_pos, s.hmd_rot)
    contact = np.tile([0.25, 0.75], (50, 1))
    y = np.concatenate((q.reshape(50, -1), h[:, None], contact), axis=1)
    assert y.shape[1] == F.N_OUTPUTS
    d = F.decode(y[7], s.hmd_rot[7])
    assert quat.geodesic_angle(d.pelvis, s.grot[7, 0]) < 1e-6
    assert np.max(quat.geodesic_angle(d.legs, local[7, list(smpl.LOWER_BODY)])) < 1e-6
    assert abs(d.root_height - (root[7, 1] - s.hmd_pos[7, 1])) < 1e-9
    assert d.contact == (0.25, 0.75)


def test_camera_thighs_do_not_depend_on_the_pelvis_they_were_solved_against():
    rng = np.random.default_rng(0)
    thigh = quat.normalize(rng.normal(size=(5, 2, 4)))             # world thigh rotations
    rest = quat.normalize(rng.normal(size=(5, F.N_LEG - 2, 4)))
    hmd = quat.normalize(rng.normal(size=(5, 4)))
    conf = np.full((5, F.N_LEG), 0.9)
    xs = []
    for _ in range(2):
        pelvis = quat.normalize(rng.normal(size=(5, 4)))
        local = np.concatenate((quat.mul(quat.conj(pelvis)[:, None], thigh), rest), axis=1)
        xs.append(F.camera_features(local, conf, np.full(5, 0.05), pelvis, hmd))
    np.testing.assert_allclose(xs[0], xs[1], atol=1e-5)


def test_live_camera_features_equal_the_training_ones():
    from virtooair.learned_legs import live
    rng = np.random.default_rng(4)
    legs = quat.normalize(rng.normal(size=(F.N_LEG, 4)))
    conf = rng.uniform(0.0, 1.0, F.N_LEG)
    pelvis = quat.normalize(rng.normal(size=4))
    hmd = quat.normalize(rng.normal(size=4))
    want = F.camera_features(legs[None], conf[None], np.array([0.07]), pelvis[None], hmd[None])
    cam = live.Camera(10**9, legs, conf, tuple(pelvis))
    got = np.array(cam.features(10**9 + 70_000_000, live.heading(tuple(hmd))), np.float32)
    np.testing.assert_allclose(got, want[0], atol=1e-5)
    np.testing.assert_allclose(live.absent(), F.camera_features(None, None, None)[0])
    assert cam.features(10**9 + int(1e9 * (F.MAX_AGE_S + 0.01)), (0.0, 0.0, 0.0, 1.0)) == live.absent()


def test_the_window_never_shows_the_headset_below_its_minimum_height():
    root, local = walk(120)
    hp, hr, cp = _devices(root, local)
    low = hp.copy()
    low[:, 1] = -0.5                                  # the headset half a metre under the floor
    x = F.device_window(low, hr, cp, 0.0, F.window_frames(120, 90.0), np.arange(120))
    head_y = x.reshape(120, F.WINDOW, F.DEVICE_FEATURES)[:, 0, 1]
    np.testing.assert_allclose(head_y, F.HEAD_MIN_M, atol=1e-6)
    x = F.device_window(hp, hr, cp, 0.0, F.window_frames(120, 90.0), np.arange(120))     # standing: untouched
    np.testing.assert_allclose(x.reshape(120, F.WINDOW, F.DEVICE_FEATURES)[:, 0, 1], hp[:, 1], atol=1e-6)
