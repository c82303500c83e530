import numpy as np

from virtooair.camera_legs.vision.frame_quality import FrameQuality, FrameState


def _noisy(rng, level=120):
    return np.clip(rng.normal(level, 20, (480, 640, 3)), 0, 255).astype(np.uint8)


def test_states():
    rng = np.random.default_rng(0)
    q = FrameQuality()
    assert q.check(_noisy(rng)).state is FrameState.OK
    assert q.check(np.zeros((480, 640, 3), np.uint8)).state is FrameState.BLACK
    dark = np.full((480, 640, 3), 5, np.uint8)
    dark[100:400, 300:360] = 90                           # a lit person in a dark room is not "black"
    assert q.check(dark).state is FrameState.OK
    assert q.check(np.full((480, 640, 3), 255, np.uint8)).state is FrameState.OVEREXPOSED


def test_frozen_after_repeated_identical_frames_and_recovers():
    rng = np.random.default_rng(1)
    q = FrameQuality()
    f = _noisy(rng)
    states = [q.check(f.copy()).state for _ in range(8)]
    assert states[:5] == [FrameState.OK] * 5 and states[-1] is FrameState.FROZEN
    assert q.check(_noisy(rng)).state is FrameState.OK


def test_invalid_inputs_do_not_raise():
    q = FrameQuality()
    for bad in (None, np.zeros((0, 0, 3), np.uint8), np.zeros((480, 640, 3), np.float32),
                np.zeros((480, 640, 2), np.uint8), np.zeros((4, 4, 3), np.uint8), "frame"):
        assert q.check(bad).state is FrameState.INVALID
    assert q.check(np.full((480, 640), 128, np.uint8)).state is FrameState.OK   # grey frames are fine
