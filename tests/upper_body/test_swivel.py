"""``upper_body.swivel``: the arm turned about its shoulder → wrist line toward the swivel the
hand's rotation says, after CCD."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from virtooair.core import quat, smpl
from virtooair.core import scalar as S
from virtooair.ik import chain as ch
from virtooair.upper_body import swivel

J = smpl.J
CMU = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "cmu"


def arm_case(rng: np.random.Generator, side: str = "left"):
    """A random bent arm on a random spine3 and a random hand rotation."""
    c = ch.arm(side)
    sc = ch.scalar_chain(c)
    bp = tuple(rng.normal(0, 0.3, 3))
    br = S.quat(quat.from_rotvec(rng.normal(0, 0.4, 3)))
    local = [S.quat(q) for q in quat.from_rotvec(rng.normal(0, [0.2, 0.8, 0.1], (3, 3)))]
    local[2] = S.quat(quat.from_axis_angle(c.hinge[2], rng.uniform(0.3, 2.0)))
    hand = S.quat(quat.from_rotvec(rng.normal(0, 1.0, 3)))
    return sc, bp, br, local, hand


def wrist_local(sc, bp, br, local, hand) -> np.ndarray:
    _, rot = ch.forward_scalar(sc, bp, br, local)
    return np.array(S.mul(S.conj(rot[2]), hand))


def test_the_wrist_stays_and_the_elbow_keeps_its_bend():
    rng = np.random.default_rng(0)
    for _ in range(200):
        sc, bp, br, local, hand = arm_case(rng)
        new = [local[0], swivel.turn(sc, bp, br, local, hand, swivel.PRIOR["left"], 1.0), local[2]]
        p0, _ = ch.forward_scalar(sc, bp, br, local)
        p1, _ = ch.forward_scalar(sc, bp, br, new)
        assert np.allclose(p0[3], p1[3], atol=1e-12)                         # wrist on the controller
        assert np.allclose(p0[1], p1[1], atol=1e-12)                         # shoulder where it was
        assert math.isclose(S.dist(p0[2], p0[3]), S.dist(p1[2], p1[3]), abs_tol=1e-12)
        assert math.isclose(S.dist(p1[1], p1[2]), S.dist(p0[1], p0[2]), abs_tol=1e-12)


def test_all_the_way_is_the_swivel_nearest_the_mean_wrist():
    """Shrink 1: no swivel (a grid of turns about the same line) brings the wrist nearer its mean."""
    rng = np.random.default_rng(1)
    prior = np.array(swivel.PRIOR["right"])
    checked = 0
    for _ in range(100):
        sc, bp, br, local, hand = arm_case(rng, "right")
        now = quat.geodesic_angle(wrist_local(sc, bp, br, local, hand), prior)
        if now > np.deg2rad(swivel.FADE_DEG):
            continue                          # faded: not the optimum by design
        checked += 1
        best = [local[0], swivel.turn(sc, bp, br, local, hand, tuple(prior), 1.0), local[2]]
        got = quat.geodesic_angle(wrist_local(sc, bp, br, best, hand), prior)
        pos, rot = ch.forward_scalar(sc, bp, br, local)
        a = np.array(S.unit(S.sub(pos[3], pos[1])))
        for psi in np.deg2rad(np.arange(-180, 180, 2.0)):
            r = S.quat(quat.from_axis_angle(a, psi))
            turned = [local[0], S.mul(S.conj(rot[0]), S.mul(r, rot[1])), local[2]]
            assert got <= quat.geodesic_angle(wrist_local(sc, bp, br, turned, hand), prior) + 1e-9
        assert got <= now + 1e-12
    assert checked > 50


def test_off_leaves_the_arm_and_shrink_scales_the_turn():
    rng = np.random.default_rng(2)
    sc, bp, br, local, hand = arm_case(rng)
    assert swivel.turn(sc, bp, br, local, hand, swivel.PRIOR["left"], 0.0) == local[1]
    _, rot = ch.forward_scalar(sc, bp, br, local)
    angles = []
    for k in (0.25, 0.5, 1.0):
        q = swivel.turn(sc, bp, br, local, hand, swivel.PRIOR["left"], k)
        g_new = S.mul(rot[0], q)
        angles.append(float(quat.geodesic_angle(np.array(g_new), np.array(rot[1]))))
    assert angles[0] > 0.0
    assert angles[1] == pytest.approx(2 * angles[0], rel=1e-9) and angles[2] == pytest.approx(4 * angles[0], rel=1e-9)


def test_a_hand_turning_through_the_far_side_moves_the_arm_continuously():
    """Where the wrist would have to turn half a turn to reach its mean the closed form flips between
    its two solutions; the fade makes the arm's turn go through zero there instead of jumping."""
    rng = np.random.default_rng(3)
    sc, bp, br, local, _ = arm_case(rng)
    pos, rot = ch.forward_scalar(sc, bp, br, local)
    prior = swivel.PRIOR["left"]
    a = np.array(S.unit(S.sub(pos[3], pos[1])))
    # hands whose wrist, turned about the swivel axis, sweeps through the mean's far side
    base = S.mul(rot[2], prior)
    prev = None
    for psi in np.deg2rad(np.linspace(0, 360, 3601)):
        hand = S.mul(S.quat(quat.from_axis_angle(a, psi)), base)
        q = np.array(swivel.turn(sc, bp, br, local, hand, prior, 1.0))
        if prev is not None:
            assert quat.geodesic_angle(q, prev) < np.deg2rad(2.0)
        prev = q


def test_the_prior_is_the_training_peoples_mean_wrist():
    """``PRIOR`` = ``fit_prior`` over the CMU training subjects (31–144 but the validation people)."""
    if not CMU.is_dir():
        pytest.skip(f"CMU mocap not at {CMU} (../shared/data/cmu)")
    from virtooair.evaluation.ik import DEFAULT_IMPORT
    from virtooair.training import dataset
    full = dataset.load_cached(CMU, Path(".cache/ik"), options=DEFAULT_IMPORT)
    sub = np.array([int(full.meta["motions"][m]["subject"]) for m in full.motion])
    train = (sub > 30) & ~np.isin(sub, [38, 60, 90, 120, 138])
    fit = swivel.fit_prior(full.local[train])
    for side in ("left", "right"):
        assert np.allclose(fit[side], swivel.PRIOR[side], atol=1e-6), side


def test_the_solver_refuses_a_swivel_outside_0_to_1():
    from virtooair import model_files as paths
    from virtooair.upper_body.onnx_model import IKModel
    from virtooair.upper_body.solver import UpperBodySolver
    m = IKModel(paths.model_path("ik_upper.onnx"))
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError):
            UpperBodySolver(m, arm_swivel=bad)


def test_the_config_reaches_the_solver_and_refuses_a_bad_share():
    """``[upper_body] arm_swivel`` is what the stage's solver (``stages.upper_body.new_solver``) turns by;
    a share outside 0..1 is a configuration error."""
    from virtooair import config
    from virtooair import model_files as paths
    from virtooair.stages.upper_body import new_solver
    from virtooair.upper_body.onnx_model import IKModel
    m = IKModel(paths.model_path("ik_upper.onnx"))
    assert new_solver(config.from_dict({}), m, None).arm_swivel == 1.0
    assert new_solver(config.from_dict({"upper_body": {"arm_swivel": 0.0}}), m, None).arm_swivel == 0.0
    with pytest.raises(Exception, match="arm_swivel"):
        config.from_dict({"upper_body": {"arm_swivel": 1.5}})


# ---- the learned swivel ---------------------------------------------------------------------

def _turn_angle(sc, bp, br, local, new_shoulder) -> float:
    """The signed turn (rad) about the shoulder → wrist line between two shoulders' arms."""
    pos, rot = ch.forward_scalar(sc, bp, br, local)
    a = np.array(S.unit(S.sub(pos[3], pos[1])))
    g_old, g_new = np.array(rot[1]), np.array(S.mul(rot[0], new_shoulder))
    d = quat.mul(g_new, quat.conj(g_old))
    d = d if d[3] >= 0 else -d
    assert np.allclose(np.cross(d[:3], a), 0.0, atol=1e-9)           # a turn about that line only
    return float(2.0 * math.atan2(float(d[:3] @ a), float(d[3])))


def test_expand_is_the_features_and_their_products():
    rng = np.random.default_rng(4)
    x = tuple(rng.normal(size=swivel.N_FEATURES - 1)) + (1.0,)
    e = swivel.expand(x)
    assert len(e) == swivel.N_WEIGHTS == 136
    assert e[:swivel.N_FEATURES] == x
    assert e[swivel.N_FEATURES] == x[0] * x[0] and e[swivel.N_FEATURES + 1] == x[0] * x[1]
    assert e[-1] == x[14] * x[14]
    batch = swivel.expand_batch(np.array([x, x]))
    assert np.array_equal(batch[0], np.array(e)) and np.array_equal(batch[1], np.array(e))


def test_the_hand_vote_weights_are_the_quarter_turn():
    rng = np.random.default_rng(5)
    for side in ("left", "right"):
        for _ in range(50):
            sc, bp, br, local, hand = arm_case(rng, side)
            heading = S.quat(quat.from_axis_angle([0, 1, 0], rng.uniform(-3, 3)))
            a = swivel.turn(sc, bp, br, local, hand, swivel.PRIOR[side], swivel.SHRINK)
            b = swivel.turn(sc, bp, br, local, hand, swivel.PRIOR[side], 1.0, heading, swivel.HAND_VOTE[side])
            assert np.allclose(a, b, atol=1e-14)


def test_a_learned_turn_is_its_weights_times_the_features_shared_and_clipped():
    """Weights of a bias alone turn every arm by that many radians (× the share), never past
    ``MAX_TURN``; the first weight alone is the hand's vote."""
    rng = np.random.default_rng(6)
    bias = swivel.N_FEATURES - 1
    for _ in range(50):
        sc, bp, br, local, hand = arm_case(rng)
        prior = swivel.PRIOR["left"]
        for c, share, want in ((0.3, 1.0, 0.3), (-0.5, 0.5, -0.25), (2.5, 1.0, swivel.MAX_TURN),
                               (-4.0, 0.5, -0.5 * swivel.MAX_TURN)):
            w = [0.0] * swivel.N_WEIGHTS
            w[bias] = c
            q = swivel.turn(sc, bp, br, local, hand, prior, share, S.IDENTITY, tuple(w))
            assert math.isclose(_turn_angle(sc, bp, br, local, q), want, abs_tol=1e-9)
        x = swivel.features(sc, bp, br, local, hand, S.IDENTITY, prior)
        w = [0.0] * swivel.N_WEIGHTS
        w[0] = 1.0
        q = swivel.turn(sc, bp, br, local, hand, prior, 1.0, S.IDENTITY, tuple(w))
        assert math.isclose(_turn_angle(sc, bp, br, local, q), max(-swivel.MAX_TURN, min(swivel.MAX_TURN, x[0])),
                            abs_tol=1e-9)


def test_the_features_do_not_depend_on_where_the_user_faces():
    """Turning the whole scene about the vertical (spine3, hand and headset alike) leaves every
    feature as it was: the hand and the arm's line are seen in the headset's heading frame."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        sc, bp, br, local, hand = arm_case(rng, "right")
        heading = S.quat(quat.from_axis_angle([0, 1, 0], rng.uniform(-3, 3)))
        x = swivel.features(sc, bp, br, local, hand, heading, swivel.PRIOR["right"])
        yaw = S.quat(quat.from_axis_angle([0, 1, 0], rng.uniform(-3, 3)))
        y = swivel.features(sc, S.rotate(yaw, bp), S.mul(yaw, br), local, S.mul(yaw, hand), S.mul(yaw, heading),
                            swivel.PRIOR["right"])
        assert x is not None and y is not None
        assert np.allclose(x, y, atol=1e-9)
        assert 0.0 < x[11] <= 1.0 + 1e-12                   # the reach: shoulder → wrist ÷ the arm's length
        assert x[-1] == 1.0


def test_the_shipped_network_carries_its_swivel_and_the_paper_one_none():
    from virtooair import model_files as paths
    from virtooair.upper_body.onnx_model import IKModel
    m = IKModel(paths.model_path("ik_upper.onnx"), warmup=0)
    assert m.swivel is not None
    assert set(m.swivel) == {"left", "right"} and all(len(w) == swivel.N_WEIGHTS for w in m.swivel.values())
    assert all(np.all(np.isfinite(w)) for w in m.swivel.values())
    assert IKModel(paths.model_path("ik_upper_paper.onnx"), warmup=0).swivel is None


@pytest.mark.parametrize("value, why", [
    ("{", "bad arm_swivel"),
    ('{"features": ["vote"], "left": [], "right": []}', "features"),
    ('{"features": %s, "left": [0.0], "right": [0.0]}' % list(swivel.FEATURES), "136 finite"),
    ('{"features": %s, "left": %s, "right": %s}' % (list(swivel.FEATURES), [float("nan")] * 136, [0.0] * 136),
     "finite"),
])
def test_a_network_with_a_broken_swivel_is_refused(tmp_path, value, why):
    import onnx
    from virtooair import model_files as paths
    from virtooair.upper_body.onnx_model import IKModel, IKModelError
    proto = onnx.load(str(paths.model_path("ik_upper_paper.onnx")))
    proto.metadata_props.add(key="arm_swivel", value=value.replace("'", '"').replace("nan", "NaN"))
    f = tmp_path / "broken.onnx"
    onnx.save(proto, str(f))
    with pytest.raises(IKModelError, match=why):
        IKModel(f, warmup=0)
