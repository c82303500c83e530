import numpy as np

from virtooair.core import fk, quat, smpl
from virtooair.fusion import grounding, stance

J = smpl.J


def _standing(root_y=smpl.PELVIS_HEIGHT):
    local = quat.identity((24,))
    local[0] = quat.from_axis_angle([0, 1, 0], np.pi)
    return np.array([0.0, root_y, 0.0]), local


def test_two_bone_reaches_and_keeps_knee_side():
    hip, knee, ankle = np.zeros(3), np.array([0, -0.4, 0.05]), np.array([0, -0.8, 0.0])
    for target in ([0, -0.6, 0.1], [0.1, -0.7, 0.0], [0.0, -0.5, -0.2]):
        k, a, ok = grounding.two_bone(hip, knee, ankle, np.array(target), np.array([0, 0, 1.0]))
        assert ok and np.allclose(a, target, atol=1e-6)
        assert np.isclose(np.linalg.norm(k - hip), np.linalg.norm(knee - hip))
        assert np.isclose(np.linalg.norm(a - k), np.linalg.norm(ankle - knee))
    k, a, ok = grounding.two_bone(hip, knee, ankle, np.array([0, -2.0, 0]), np.array([0, 0, 1.0]))
    assert not ok and np.linalg.norm(a - hip) < 0.81  # out of reach: as far as the leg goes


def test_low_pelvis_bends_knees_instead_of_penetrating_floor():
    g = grounding.Grounding()
    root, local = _standing(smpl.PELVIS_HEIGHT - 0.15)  # crouch: the root is 15 cm lower
    out, planted = g(root, local, 0.0)
    gpos, _ = fk.forward_kinematics(root, out)
    ankles = gpos[[J["left_ankle"], J["right_ankle"]], 1]
    assert np.allclose(ankles, grounding.ANKLE_REST_HEIGHT, atol=1e-4)
    knee_flex = [np.degrees(quat.geodesic_angle(out[J[f"{s}_knee"]], quat.identity())) for s in ("left", "right")]
    assert min(knee_flex) > 20  # the knees bend
    assert all(planted.values())
    # knees bend forward (toward the facing direction, -z for this pelvis)
    assert gpos[J["left_knee"], 2] < gpos[J["left_ankle"], 2]


def test_planted_foot_does_not_slide_while_body_sways():
    g = grounding.Grounding()
    root, local = _standing()
    locks = []
    for i in range(90):
        r = root + np.array([0.06 * np.sin(i / 10), -0.04 - 0.03 * abs(np.sin(i / 7)), 0.04 * np.cos(i / 13) - 0.04])
        out, planted = g(r, local, i / 90)
        assert planted["left"] and planted["right"]
        gpos, _ = fk.forward_kinematics(r, out)
        locks.append(gpos[J["left_ankle"]])
    locks = np.array(locks)
    assert np.ptp(locks, axis=0).max() < 1e-3  # the foot stayed put (sub-mm)


def test_lifted_foot_is_released_and_stepping_replants():
    g = grounding.Grounding()
    root, local = _standing()
    g(root, local, 0.0)
    lifted = local.copy()
    lifted[J["left_hip"]] = quat.from_axis_angle([1, 0, 0], -0.6)
    lifted[J["left_knee"]] = quat.from_axis_angle([1, 0, 0], 1.0)
    out, planted = g(root, lifted, 0.1)
    assert not planted["left"] and planted["right"]
    gpos, _ = fk.forward_kinematics(root, out)
    assert gpos[J["left_ankle"], 1] > grounding.ANKLE_REST_HEIGHT + 0.05  # stays lifted


def test_loss_blend_reaches_stance_within_half_a_second():
    b = stance.LossBlend(0.5)
    legs = quat.normalize(np.random.default_rng(1).normal(size=(8, 4)))
    for i in range(-10, 10):  # camera legs fade in over 0.5 s too
        out, w = b(legs, i / 30)
    assert w.max() == 0 and np.allclose(np.abs(quat.dot(out, legs)), 1)
    ts = np.arange(10, 30) / 30
    weights = [b(None, t)[1].min() for t in ts]
    assert weights[0] < 0.2 and all(np.diff(weights) >= 0)
    t_full = ts[np.argmax(np.array(weights) >= 1.0)] - 9 / 30
    assert t_full <= 0.5 + 1e-9
    out, w = b(None, 2.0)
    assert w.min() == 1 and np.allclose(np.abs(quat.dot(out, stance.stance_legs())), 1)


def test_loss_blend_is_per_joint():
    b = stance.LossBlend(0.5)
    legs = quat.normalize(np.random.default_rng(3).normal(size=(8, 4)))
    for i in range(30):
        b(legs, i / 30)
    ok = np.ones(8, bool)
    ok[3] = False  # one ankle leaves the frame for a second
    for i in range(30, 60):
        out, w = b(legs, i / 30, ok)
    assert w[3] == 1 and np.all(w[ok] == 0)
    assert np.allclose(np.abs(quat.dot(out[ok], legs[ok])), 1)
    assert np.isclose(abs(quat.dot(out[3], stance.stance_legs()[3])), 1)


def _foot_heading(root, out):
    _, grot = fk.forward_kinematics(root, out)
    fwd = quat.rotate(grot[J["left_ankle"]], np.array([0.0, 0.0, 1.0]))
    return np.degrees(np.arctan2(fwd[0], fwd[2]))


def test_planted_sole_keeps_its_heading_until_a_pivot():
    g = grounding.Grounding()
    root, local = _standing()
    g(root, local, 0.0)
    g(root, local, 1 / 90)
    headings = []
    for i in range(2, 40):      # the estimated leg twists by a few degrees each frame
        wobble = local.copy()
        wobble[J["left_hip"]] = quat.from_axis_angle([0, 1, 0], np.radians(8.0 * np.sin(i / 3)))
        out, planted = g(root, wobble, i / 90)
        assert planted["left"]
        headings.append(_foot_heading(root, out))
    assert np.ptp(headings) < 1e-3                    # the toe does not swing round the ankle
    turned = local.copy()
    turned[J["left_hip"]] = quat.from_axis_angle([0, 1, 0], np.radians(45.0))
    out, planted = g(root, turned, 41 / 90)
    assert planted["left"] and abs(headings[-1] - _foot_heading(root, out)) > 30.0   # a pivot re-locks
