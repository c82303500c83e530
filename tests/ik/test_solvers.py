import numpy as np
import pytest

from virtooair.core import quat
from virtooair.ik import ccd
from virtooair.ik.baselines import fabrik, limb
from virtooair.ik import chain as ch


def _random_case(rng, c, collar_from_start=True):
    base_rot = quat.from_rotvec(rng.normal(size=3) * 0.3)
    loc = ch.rest_bent(c, rng.uniform(0.2, 2.2))
    loc[1] = quat.from_rotvec(rng.normal(size=3) * 0.8)
    if not collar_from_start:
        loc[0] = quat.from_rotvec(rng.normal(size=3) * 0.1)
    pos, _ = ch.forward(c, np.zeros(3), base_rot, loc)
    return base_rot, loc, pos[-1]


@pytest.mark.parametrize("side", ["left", "right"])
def test_ccd_reaches_random_reachable_targets_within_1mm_near_the_start(side):
    rng = np.random.default_rng(1)
    c = ch.arm(side)
    for _ in range(40):
        base_rot, truth, target = _random_case(rng, c, collar_from_start=False)
        # Start near the true pose (as from the network): 10° perturbations.
        start = quat.normalize(quat.mul(truth, quat.from_rotvec(rng.normal(size=(3, 3)) * 0.1)))
        r = ccd.solve(c, np.zeros(3), base_rot, start, target)
        assert r.reachable and r.residual <= 1e-3 and r.iterations <= ccd.DEFAULT_MAX_ITER
        assert ch.flexion(r.local[2], c.hinge[2]) >= -1e-9          # no hyperextension / flip
        # stays close: the solution is within ~the perturbation of the start pose
        assert np.max(np.rad2deg(quat.geodesic_angle(r.local, start))) < 45


def test_ccd_out_of_reach_goes_straight_and_is_flagged():
    c = ch.arm("left")
    target = np.array([3.0, 0.5, 0.2])
    r = ccd.solve(c, np.zeros(3), quat.identity(), ch.rest_bent(c), target)
    assert not r.reachable
    assert abs(ch.flexion(r.local[2], c.hinge[2])) < 1e-6
    pos, _ = ch.forward(c, np.zeros(3), quat.identity(), r.local)
    d = (pos[-1] - pos[1]) / np.linalg.norm(pos[-1] - pos[1])
    t = (target - pos[1]) / np.linalg.norm(target - pos[1])
    assert np.rad2deg(np.arccos(np.clip(d @ t, -1, 1))) < 3.0    # arm points at the target


def test_ccd_rejects_nan_target():
    c = ch.arm("left")
    with pytest.raises(ValueError):
        ccd.solve(c, np.zeros(3), quat.identity(), ch.rest_bent(c), np.array([np.nan, 0, 0]))


@pytest.mark.parametrize("side", ["left", "right"])
def test_limb_is_exact_and_bends_naturally(side):
    rng = np.random.default_rng(2)
    c = ch.arm(side)
    for _ in range(40):
        base_rot, _, target = _random_case(rng, c)
        r = limb.solve(c, side, np.zeros(3), base_rot, ch.rest_bent(c), target)
        assert r.reachable and r.residual < 1e-6
        pos, _ = ch.forward(c, np.zeros(3), base_rot, r.local)
        # elbow below the shoulder–wrist line in the torso frame (pole is downward)
        mid = 0.5 * (pos[1] + pos[3])
        assert quat.rotate(quat.conj(base_rot), pos[2] - mid)[1] < 0.02


def test_fabrik_reaches_targets():
    rng = np.random.default_rng(3)
    c = ch.arm("right")
    for _ in range(40):
        base_rot, _, target = _random_case(rng, c)
        r = fabrik.solve(c, np.zeros(3), base_rot, ch.rest_bent(c), target)
        assert r.reachable and r.residual <= 1e-3
