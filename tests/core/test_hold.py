"""The held pose (core.hold): one decay and one set of flags for every hold."""
import numpy as np
import pytest
from virtooair.core.hold import HELD_FLAGS, HeldPose, held_confidence, hold_record
from virtooair.fusion.compose import ComposedPose
from virtooair.protocol.v1 import Flag, JointSource
from virtooair.shm import layouts


def test_confidence_decays_from_one():
    assert held_confidence(0, 0.5) == 1.0 and held_confidence(-5, 0.5) == 1.0   # never above 1
    assert held_confidence(500_000_000, 0.5) == pytest.approx(np.exp(-1.0))


def test_held_pose_is_flagged_and_fades():
    h = HeldPose(0.5)
    with pytest.raises(RuntimeError):
        h.frame(0)
    h.last = ComposedPose(t_sample=10**9, root=np.zeros(3), quats=np.zeros((24, 4), np.float32),
                          src=np.full(24, JointSource.CAMERA, np.uint8), conf=np.full(24, 0.8),
                          flags=int(Flag.HMD_TRACKED))
    f = h.frame(10**9 + 250_000_000)
    assert (f.src == JointSource.HELD).all() and f.flags == int(Flag.HMD_TRACKED) | HELD_FLAGS
    assert np.allclose(f.conf, 0.8 * np.exp(-0.5)) and (h.last.conf == 0.8).all()   # the original is kept


def test_hold_record_holds_only_the_joints_set():
    last = np.zeros((), layouts.POSE)
    last["valid"][:5] = 1
    last["conf"][:5] = 1.0
    last["src"][:5] = JointSource.LEARNED_IK
    out = np.zeros((), layouts.POSE)
    hold_record(out, last, 2 * 10**9, int(Flag.HMD_TRACKED), 10**9, 1.0)
    assert int(out["t_sample"]) == 2 * 10**9 and int(out["flags"]) == int(Flag.HMD_TRACKED) | HELD_FLAGS
    assert (out["src"][:5] == JointSource.HELD).all() and (out["src"][5:] == 0).all()
    assert np.allclose(out["conf"][:5], np.exp(-1.0)) and (out["conf"][5:] == 0).all()
