"""The camera joints' alpha-beta predictor (fusion.predict)."""
import numpy as np

from virtooair.core import quat
from virtooair.fusion.predict import RotationPredictor, variance_ratio

X = np.array([1.0, 0.0, 0.0])


def _about_x(angle):
    return quat.from_axis_angle(np.tile(X, (np.size(angle), 1)), np.atleast_1d(angle))


def test_follows_constant_velocity_without_lag_and_extrapolates_to_the_query_time():
    p = RotationPredictor(alpha=0.5, beta=0.1, horizon_s=0.1)
    rate = 4.0  # rad/s, a fast knee
    for i in range(60):
        p.add(int(i / 30 * 1e9), _about_x(rate * i / 30))
    t_last = 59 / 30
    for ahead in (0.0, 0.04, 0.1):
        got = p.at(int((t_last + ahead) * 1e9))
        assert quat.geodesic_angle(got, _about_x(rate * (t_last + ahead)))[0] < 1e-3
    # never further than the horizon
    far = p.at(int((t_last + 5.0) * 1e9))
    assert quat.geodesic_angle(far, _about_x(rate * (t_last + 0.1)))[0] < 1e-3


def test_still_joint_noise_falls_as_the_formula_says():
    rng = np.random.default_rng(0)
    p = RotationPredictor(alpha=0.5, beta=0.1)
    sigma = 0.02
    out = []
    for i in range(4000):
        p.add(int(i / 30 * 1e9), quat.from_rotvec(rng.normal(0, sigma, (1, 3))))
        out.append(quat.to_rotvec(p.at(int(i / 30 * 1e9)))[0])
    measured = np.var(np.array(out[100:]), axis=0).mean() / sigma**2
    assert abs(measured - variance_ratio(0.5, 0.1)) < 0.05
    assert variance_ratio(0.5, 0.1) < 0.4


def test_gap_restarts_without_velocity_and_old_samples_are_ignored():
    p = RotationPredictor(max_gap_s=0.3)
    assert p.at(0) is None
    p.add(0, _about_x(0.0))
    p.add(int(0.033e9), _about_x(0.2))
    p.add(int(0.010e9), _about_x(1.0))  # out of order: ignored
    p.add(int(2.0e9), _about_x(0.5))    # after a loss: starts again at the estimate
    assert quat.geodesic_angle(p.at(int(2.05e9)), _about_x(0.5))[0] < 1e-9
    p.reset()
    assert p.at(int(3e9)) is None
