"""SolvedInput: the merged topology's input (the upper body solved in the fusion process)."""
from __future__ import annotations

import uuid

import numpy as np
import pytest

import committed

from virtooair.core import smpl
from virtooair.fusion.inputs import SolvedInput
from virtooair.model_files import model_path
from virtooair.protocol.v1 import Flag, JointSource
from virtooair.shm import layouts
from virtooair.shm.ring import Ring
from virtooair.sources.driver_synthetic import SyntheticSource
from virtooair.upper_body.onnx_model import IKModel
from virtooair.upper_body.solver import UpperBodySolver

MODEL = model_path("ik_upper.onnx")
J = smpl.J


@pytest.fixture(autouse=True)
def _committed_model():
    """A missing committed model fails every test here (tests/committed.py)."""
    committed.model("ik_upper.onnx")


@pytest.fixture
def tracker():
    r = Ring.create(f"vt_t{uuid.uuid4().hex[:8]}_tracker", layouts.TRACKER_SAMPLE, 16)
    yield r
    r.unlink()
    r.close()


@pytest.fixture(scope="module")
def model():
    return IKModel(MODEL, warmup=5, threads=1)


def _write(ring: Ring, src: SyntheticSource, k: int) -> np.ndarray:
    rec = ring.claim()
    src.read(rec, 10**9 + k * 11_111_111)
    src.idle()
    rec["has_gt"] = 0
    ring.commit()
    return rec.copy()


def test_each_sample_is_solved_here_as_the_upper_stage_would(tracker, model):
    live, ref = UpperBodySolver(model), UpperBodySolver(model)
    errors: list[list[str]] = []
    inp = SolvedInput(tracker, live, UpperBodySolver(model), errors.append)
    src = SyntheticSource(seed=3)
    expect = np.zeros((), layouts.POSE)
    for k in range(20):
        sample = _write(tracker, src, k)
        missed, pose = inp.next(0.0)
        ref.solve(sample, expect)
        assert missed == 0 and int(inp.upper["input_seq"]) == k + 1
        assert np.array_equal(inp.upper["quats"], expect["quats"]) and np.array_equal(inp.upper["root"], expect["root"])
        assert pose.src[J["spine3"]] in (JointSource.LEARNED_IK, JointSource.CCD)
        assert pose.flags & Flag.LEGS_FALLBACK       # devices only: a stance under the learned torso
        if k % 5 == 4:
            inp.prewarm()                            # the pre-warm solver: the live state stays as it was
    assert inp.next(0.0) is None and errors == []


def test_behind_takes_the_newest_sample(tracker, model):
    inp = SolvedInput(tracker, UpperBodySolver(model))
    src = SyntheticSource(seed=4)
    for k in range(5):
        _write(tracker, src, k)
    missed, pose = inp.next(0.0)
    assert missed == 4 and inp.skipped == 4 and int(inp.upper["input_seq"]) == 5
    assert inp.next(0.0) is None


class _Broken(UpperBodySolver):
    def __init__(self, model, exc: Exception) -> None:
        super().__init__(model)
        self.exc = exc

    def solve(self, sample, out):
        raise self.exc


@pytest.mark.parametrize("exc, degraded", [(ValueError("bad sample"), False), (KeyError("a bug"), True)])
def test_a_failing_solve_holds_and_the_stream_goes_on(tracker, model, exc, degraded):
    errors: list[list[str]] = []
    inp = SolvedInput(tracker, _Broken(model, exc), None, errors.append)
    src = SyntheticSource(seed=5)
    for k in range(3):
        _write(tracker, src, k)
        got = inp.next(0.0)
        assert got is not None
        _, pose = got
        assert pose.flags & Flag.DEGRADED              # nothing learned yet: a flagged fallback body
        if degraded:                                   # a bug, not bad input: says so in the flags
            assert int(inp.upper["flags"]) & Flag.DEGRADED
    want = "solver raised KeyError" if degraded else "solver failed: bad sample"
    assert len(errors) == 3 and all(e[0].startswith(want) for e in errors), errors
