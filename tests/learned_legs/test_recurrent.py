"""The recurrent lower body (``training.learned_legs_gru``): its export, and the fusion keeping its
state — stepped once per sample, restarted after a gap, dropped when not finite, left alone by
pre-warm."""
import json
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


def test_the_position_loss_adds_exactly_the_legs_joint_distances(gru):
    """With ``position_weight`` the recurrent loss grows by that weight times the mean distance of
    the legs' joints (the window MLP's ``leg_positions`` on the same outputs, the camera base put
    back on both sides); without input noise the two losses differ by nothing else."""
    import dataclasses

    import jax
    import jax.numpy as jnp
    from virtooair.core import quat
    from virtooair.training import learned_legs as L
    from virtooair.training import models, sequences
    seqs, params, _ = gru
    v0 = L.Variant("tinygru", (16,), history=False, recurrent=tiny_gru.HIDDEN, input_noise=0.0)
    v1 = dataclasses.replace(v0, position_weight=7.0)
    mask = L.input_mask(v0)
    b = {k: jnp.asarray(a[:3]) for k, a in sequences.chunks(seqs, G.CHUNK, G.BURN_IN).items()}
    p = jax.tree_util.tree_map(jnp.asarray, params)
    key = jax.random.PRNGKey(0)
    extra = float(G.loss_fn(v1, mask)(p, b, key)) - float(G.loss_fn(v0, mask)(p, b, key))
    out, _ = models.gru_scan(p, jnp.swapaxes(b["x"] * jnp.asarray(mask), 0, 1),
                             jnp.zeros((3, tiny_gru.HIDDEN), jnp.float32))
    y = np.asarray(jnp.swapaxes(out, 0, 1))
    x, q, m = (np.asarray(b[k], np.float64) for k in ("x", "q", sequences.MASK))
    base = F.bases(x.reshape(-1, F.N_INPUTS)).reshape(x.shape[:2] + (F.N_QUATS, 4))
    pred = quat.mul(base, quat.normalize(y[..., :4 * F.N_QUATS].reshape(y.shape[:2] + (F.N_QUATS, 4))))
    true = quat.mul(base, q)
    d = np.linalg.norm(np.asarray(L.leg_positions(pred.astype(np.float32)))
                       - np.asarray(L.leg_positions(true.astype(np.float32))), axis=-1).mean(-1)
    want = 7.0 * float((d * m).sum() / m.sum())
    assert want > 0.01 and extra == pytest.approx(want, rel=1e-3)


def test_an_ensemble_variant_trains_each_member_on_its_own_seed_and_ships_their_mean(tmp_path):
    """``members`` = 2: member k is the single variant trained with seed + k on seed + k's
    sequences; the shipped graph keeps both states (2 × 16) and its validation angle is the
    one the card's reference test recomputes from the file (each motion run whole through
    onnxruntime)."""
    from virtooair.training import learned_legs as L

    from .motions import walks
    seqs = {s: G.motion_sequences(walks(), s, 1, residual=True) for s in (5, 6)}
    asked: list[int] = []

    def member_data(s: int):
        asked.append(s)
        return seqs[s], seqs[s]
    v = L.Variant("tinyens", (16,), epochs=1, lr=3e-3, batch=4, history=False, recurrent=tiny_gru.HIDDEN, members=2)
    res = L._run_ensemble(v, member_data, tmp_path, 5, None, False, False, "key")
    assert set(asked) == {5, 6}
    assert res["ort_max_diff"] < 1e-5 and len(res["members"]) == 2
    assert res["members"][0]["sha256"] != res["members"][1]["sha256"]
    m = LowerBodyModel(res["path"])
    assert m.stateful and m.state_size == 2 * tiny_gru.HIDDEN
    assert json.loads(m.metadata["member_seeds"]) == [5, 6] and m.metadata["seed"] == "5"
    # scored as the card's reference test scores the shipped file: the finished rotations against the
    # truth's (the training sequences hold a residual model's targets, conj(camera) ⊗ truth)
    truth = G.motion_sequences(walks(), 5, 1, residual=False)
    overall, with_cam, without, _ = L.ensemble_scores(res["path"], truth, residual=False)
    assert float(m.metadata["val_mean_angle_deg"]) == round(overall, 3) == round(res["history"]["best_val_deg"], 3)
    assert L.ensemble_scores(res["path"], seqs[5], residual=True)[0] == pytest.approx(overall, abs=1e-6)
    assert with_cam is not None and without is not None
    # the mean of two members is not either member
    y = m.run(seqs[5][0]["x"][:40])
    y0 = LowerBodyModel(res["members"][0]["path"]).run(seqs[5][0]["x"][:40])
    assert not np.allclose(y, y0, atol=1e-4)
