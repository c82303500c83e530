"""The legs ring record: what the legs stage writes is what the fusion reads, and a bad
record reads as a flagged frame without legs, never as garbage legs."""
import numpy as np
import pytest
from virtooair.core import quat
from virtooair.camera_legs.from_camera import LegsEstimate
from virtooair.camera_legs.record import read_legs, write_legs
from virtooair.protocol.v1 import Flag
from virtooair.shm import layouts
from virtooair.shm.layouts import LEGS, LegsState
from virtooair.shm.telemetry import STATUS_NAMES


def _estimate(state=LegsState.OK, hip=(0.1, 0.9, -0.2), hip_conf=0.7) -> LegsEstimate:
    rng = np.random.default_rng(0)
    local = quat.normalize(rng.standard_normal((8, 4))).astype(np.float32)
    ok = state is LegsState.OK
    return LegsEstimate(state, local if ok else None, np.linspace(0.2, 0.9, 8) if ok else np.zeros(8),
                        hip_world=None if hip is None else np.array(hip), hip_confidence=hip_conf)


def _written(e: LegsEstimate, t: int = 123_456_789, seq: int = 42) -> np.ndarray:
    v = np.zeros((), LEGS)
    t_out = write_legs(v, e, t, seq)
    assert int(v["t_out"]) == t_out >= 0
    return v


def test_round_trip_keeps_every_field():
    e = _estimate()
    o = read_legs(_written(e))
    assert o.t_capture == 123_456_789 and o.frame_seq == 42 and o.state is LegsState.OK
    assert o.flags == int(Flag.CAMERA_OK | Flag.PERSON_VISIBLE)
    assert o.local is not None and np.array_equal(o.local, e.local)
    assert np.allclose(o.confidence, e.confidence, atol=1e-7)
    assert o.hip_world is not None and np.array_equal(o.hip_world, e.hip_world)
    assert o.hip_confidence == pytest.approx(0.7, abs=1e-7)


def test_without_a_located_hip_there_is_no_hip():
    o = read_legs(_written(_estimate(hip=None)))
    assert o.local is not None and o.hip_world is None and o.hip_confidence == 0.0


@pytest.mark.parametrize("state", [s for s in LegsState if s not in (LegsState.OK, LegsState.NO_FRAMES)])
def test_states_without_legs(state):
    o = read_legs(_written(_estimate(state)))
    assert o.state is state and o.local is None and o.hip_world is None
    assert not o.confidence.any()
    # a bad frame is not "camera ok"; no person in a good frame is
    assert bool(o.flags & Flag.CAMERA_OK) == (not state.bad_frame)
    assert not o.flags & Flag.PERSON_VISIBLE


def test_nan_hip_is_dropped_and_the_legs_kept():
    o = read_legs(_written(_estimate(hip=(np.nan, 0.9, 0.0))))
    assert o.hip_world is None and o.local is not None and o.flags & Flag.PERSON_VISIBLE
    v = _written(_estimate())
    v["hip_world"][1] = np.inf                              # corrupted after writing
    assert read_legs(v).hip_world is None


def test_non_finite_legs_read_as_an_invalid_frame():
    v = _written(_estimate())
    v["local"][3, 0] = np.nan
    o = read_legs(v)
    assert o.state is LegsState.INVALID and o.local is None and o.hip_world is None
    assert not o.flags & Flag.PERSON_VISIBLE and not o.confidence.any()


def test_bad_confidences_and_state_bytes():
    v = _written(_estimate())
    v["confidence"][:3] = (np.nan, -1.0, 7.0)
    v["hip_confidence"] = np.nan
    o = read_legs(v)
    assert list(o.confidence[:3]) == [0.0, 0.0, 1.0] and o.hip_confidence == 0.0
    v["state"] = 200                                        # not a LegsState
    o = read_legs(v)
    assert o.state is LegsState.INVALID and o.local is None


def test_write_refuses_another_record():
    with pytest.raises(TypeError):
        write_legs(np.zeros((), layouts.POSE), _estimate(), 0, 0)


def test_states_are_the_telemetry_status_names():
    assert STATUS_NAMES["legs"] == ("ok", "no_person", "lost", "black", "overexposed", "frozen", "invalid",
                                    "no_frames", "mismatch")
    assert all(STATUS_NAMES["legs"][s] == s.label for s in LegsState)


def test_the_record_holds_the_lower_body_joints():
    from virtooair.core import smpl
    assert LEGS["local"].shape == (len(smpl.LOWER_BODY), 4) and LEGS["confidence"].shape == (len(smpl.LOWER_BODY),)


def test_the_views_trust_travels_and_is_clipped():
    import dataclasses
    e = dataclasses.replace(_estimate(), trust=0.25)
    assert read_legs(_written(e)).trust == pytest.approx(0.25)
    v = _written(e)
    v["trust"] = np.nan
    assert read_legs(v).trust == 0.0
    v["trust"] = 7.0
    assert read_legs(v).trust == 1.0
    assert read_legs(_written(_estimate())).trust == 1.0     # a camera with nothing to compare to
