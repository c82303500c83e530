"""What the fusion's filters add to the latency (issue 27, item 3), computed on constant-
velocity inputs at walking speed: deterministic, so these cannot flake (the timing of the
code itself is `make bench`'s)."""
import math

import numpy as np
from virtooair.config import FusionConfig
from virtooair.core import quat, smpl
from virtooair.fusion import learned_legs as LL
from virtooair.fusion.compose import ComposedPose
from virtooair.fusion.lower_body import LowerBodyFuser
from virtooair.learned_legs import features as F
from virtooair.protocol.v1 import JointSource

DT_NS = round(1e9 / 90)
MAX_LAG_S = 0.030          # the pelvis and feet may lag the head by at most this at walking speed


def _angle_x(q) -> float:
    return 2.0 * math.atan2(q[0], q[3])


def smoothing_lag_s(omega: float = 3.0) -> float:
    """Steady-state lag (s) of the learned legs' smoothing (``LearnedLegs.attach``) on a
    thigh swinging at ``omega`` rad/s (a walk's peak thigh speed is about 3 rad/s)."""
    legs = LL.LearnedLegs(None, model=object())            # attach needs no model
    out = None
    for i in range(90):
        t_ns = 10**9 + i * DT_NS
        a = omega * i / 90
        rot = np.array(quat.from_axis_angle([1, 0, 0], a))
        d = F.Decoded(np.array([0.0, 0.0, 0.0, 1.0]), np.tile(rot, (F.N_LEG, 1)), 0.0)
        _, out = legs.attach(d, None, t_ns)
    assert out is not None
    return (omega * 89 / 90 - _angle_x(out[0])) / omega


def test_learned_smoothing_adds_less_than_30_ms_at_walking_speed():
    lag = smoothing_lag_s()
    # the exponential smoother's ramp lag at 90 Hz: dt (1 - a) / a, a = 1 - exp(-dt / SMOOTH_S)
    dt = 1 / 90
    a = 1 - math.exp(-dt / LL.SMOOTH_S)
    assert abs(lag - dt * (1 - a) / a) < 1e-4
    assert 0 < lag <= MAX_LAG_S
    assert abs(smoothing_lag_s(1.0) - lag) < 1e-3            # linear: the same at any speed


def test_the_pelvis_follows_the_head_without_lag():
    """Devices only: the root hangs from spine3 (the upper body's, on the headset) with no
    filter in between: walking at 1.4 m/s, it moves exactly as spine3 does."""
    f = LowerBodyFuser(FusionConfig(ground_feet=False), None, always=True)
    q = quat.identity((24,)).astype(np.float32)
    src = np.full(24, JointSource.LEARNED_IK, np.uint8)
    src[list(smpl.LOWER_BODY)] = JointSource.FALLBACK
    roots = []
    for i in range(60):
        root = np.array([0.0, smpl.PELVIS_HEIGHT, 1.4 * i / 90])
        out = f(ComposedPose(t_sample=10**9 + i * DT_NS, root=root, quats=q, src=src, conf=np.ones(24), flags=0))
        roots.append(out.root - root)
    np.testing.assert_allclose(np.array(roots), np.array(roots)[:1].repeat(60, 0), atol=1e-9)


def test_the_trackers_smoothing_adds_less_than_30_ms_at_walking_speed():
    """A hip tracker carried at walking speed (1.3 m/s): the filtered pelvis (``fusion.one_euro``
    with the default parameters) settles to a lag under 30 ms, as ``one_euro.lag_s`` says."""
    from virtooair.fusion import one_euro
    from virtooair.fusion import trackers as T
    f = T.TrackerFusion()
    off = T.DEFAULT_OFFSETS["hip"]
    v = 1.3
    for i in range(180):
        x = v * i / 90
        joint = np.array([x, smpl.PELVIS_HEIGHT, 0.0])
        rot = np.array(off.rot)                   # the pelvis turned as the identity
        f.update(10**9 + i * DT_NS, {"hip": np.concatenate((joint + np.array(off.pos), rot))})
    shown = f.state.roles["hip"].pos
    assert shown is not None
    lag = (v * 179 / 90 - shown[0]) / v
    assert 0 < lag <= MAX_LAG_S
    assert abs(lag - one_euro.lag_s(T.SMOOTHING, v)) < 0.1 * lag
