"""The recurrent lower body (``training.learned_legs_gru``): its export, and the fusion keeping its
state — stepped once per sample, restarted after a gap, dropped when not finite, left alone by
pre-warm."""
import math

import numpy as np
import pytest
from virtooair.config import FusionConfig
from virtooair.fusion import learned_legs as LL
from virtooair.fusion.compose import ComposedPose
from virtooair.fusion.lower_body import LowerBodyFuser
from virtooair.learned_legs import features as F
from virtooair.learned_legs.model import LowerBodyModel, LowerBodyModelError
from virtooair.protocol.v1 import JointSource
from virtooair.training import learned_legs_gru as G

from . import tiny_gru
from .motions import walk

DT = 11_111_111


@pytest.fixture(scope="module")
def gru(tmp_path_factory):
    return tiny_gru.make(tmp_path_factory.mktemp("gru"))


def _pose(t_ns: int, root, local) -> ComposedPose:
    src = np.full(24, JointSource.LEARNED_IK, np.uint8)
    return ComposedPose(t_sample=t_ns, root=np.asarray(root), quats=np.asarray(local, np.float32), src=src,
                        conf=np.ones(24), flags=0)


def test_the_exported_step_equals_jax_with_its_state_fed_back(gru):
    seqs, params, path = gru
    assert G.max_difference(params, True, path, seqs[0]["x"][:200]) < 1e-5
    m = LowerBodyModel(path)
    assert m.stateful and m.state_size == tiny_gru.HIDDEN and m.initial_state().shape == (1, tiny_gru.HIDDEN)
    y = m.run(seqs[0]["x"][:50])            # a sequence from a zero state
    assert y.shape == (50, F.N_OUTPUTS) and np.isfinite(y).all()
    y1, h1 = m.step(seqs[0]["x"][:1], m.initial_state())
    np.testing.assert_allclose(y1[0], y[0], atol=1e-6)
    assert not np.allclose(h1, 0.0)
    with pytest.raises(LowerBodyModelError, match="stateful"):
        m.bound(np.zeros(F.N_INPUTS, np.float32), np.zeros(F.N_OUTPUTS, np.float32))


def test_the_state_is_kept_restarted_after_a_gap_and_dropped_when_not_finite(gru, caplog):
    _, _, path = gru
    root, local = walk(40)
    ll = LL.LearnedLegs(path, 0.0)
    st = ll.state
    assert st.recurrent is None
    d = ll.step(10**9, root[0], local[0].astype(np.float64))
    assert d is not None and st.recurrent is not None and st.recurrent[0] == 10**9
    first = st.recurrent[1]
    ll.step(10**9 + DT, root[1], local[1].astype(np.float64))
    assert st.recurrent[1] is not first                                  # replaced, not changed in place
    zero = ll.model.initial_state()
    assert st.state_before(10**9 + 2 * DT, zero) is st.recurrent[1]
    late = 10**9 + DT + int(LL.STATE_RESET_S * 1e9) + 1
    assert st.state_before(late, zero) is zero                           # a gap: start again
    assert not st.took_state(late, np.full((1, tiny_gru.HIDDEN), np.nan, np.float32))
    assert st.recurrent is None and st.resets == 1
    assert not st.took_state(late, np.full((1, tiny_gru.HIDDEN), np.inf, np.float32)) and st.resets == 2
    assert sum("non-finite" in r.getMessage() for r in caplog.records) == 1     # logged once


def test_prewarm_leaves_the_state_and_the_outputs_alone(gru):
    _, _, path = gru
    root, local = walk(60)
    a = LowerBodyFuser(FusionConfig(), None, always=True, learned=LL.LearnedLegs(path, 0.0))
    b = LowerBodyFuser(FusionConfig(), None, always=True, learned=LL.LearnedLegs(path, 0.0))
    for i in range(60):
        p = _pose(10**9 + i * DT, root[i], local[i])
        if i:
            b.prewarm(p)
        np.testing.assert_array_equal(a(p).quats, b(p).quats)
    assert a.learned.state.recurrent[0] == b.learned.state.recurrent[0]
    np.testing.assert_array_equal(a.learned.state.recurrent[1], b.learned.state.recurrent[1])


def test_a_recurrent_model_differs_from_running_each_sample_from_zero(gru):
    """The state carries the history: the same inputs from a warm state give other outputs."""
    seqs, _, path = gru
    m = LowerBodyModel(path)
    x = seqs[0]["x"][:30]
    warm = m.run(x)[-1]
    cold, _ = m.step(x[-1:], m.initial_state())
    assert not np.allclose(warm, cold[0], atol=1e-4)
    assert math.isfinite(float(warm.sum()))
