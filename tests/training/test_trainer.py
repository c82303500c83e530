"""The JAX trainer: losses with known values, a real (small) training whose loss falls,
ONNX export equal to JAX, bit-reproducible runs, Ctrl-C keeping a resumable checkpoint,
the GRU's one-step export, and the ensemble as one MLP."""
import os

import numpy as np
import pytest

from virtooair.core import fk, quat, smpl
from virtooair.training import export, fit, ik, losses, mlp, models
from virtooair.training.jaxenv import jax, jnp
from virtooair.upper_body import features
from virtooair.upper_body.onnx_model import IKModel, IKModelError

from ik.helpers import random_poses


def test_jax_is_pinned_to_one_cpu_thread():
    assert "--xla_cpu_multi_thread_eigen=false" in os.environ["XLA_FLAGS"]
    assert jax.default_backend() == "cpu"


def test_geodesic_loss_is_the_rotation_angle_and_its_gradient_is_finite_at_zero_error():
    rng = np.random.default_rng(1)
    a = quat.normalize(rng.normal(size=(50, 8, 4)))
    b = quat.normalize(rng.normal(size=(50, 8, 4)))
    ang = np.asarray(losses.geodesic(jnp.asarray(a, jnp.float32), jnp.asarray(b, jnp.float32)))
    np.testing.assert_allclose(ang, quat.geodesic_angle(a, b), atol=2e-6)
    # known answer: 30° about an arbitrary axis (and the quaternion's sign does not matter)
    t = quat.from_axis_angle(np.array([0.0, 0.6, 0.8]), np.deg2rad(30.0))
    got = losses.geodesic(jnp.asarray(-t, jnp.float32), jnp.asarray([0.0, 0.0, 0.0, 1.0], jnp.float32))
    assert abs(float(np.rad2deg(got)) - 30.0) < 1e-4
    g = jax.grad(lambda q: jnp.sum(losses.geodesic(models.normalise_quats(q), jnp.asarray(a[:, 0], jnp.float32))))(
        jnp.asarray(3.0 * a[:, 0], jnp.float32))
    assert np.all(np.isfinite(np.asarray(g)))


def test_contact_cross_entropy_has_its_textbook_values():
    logits = jnp.asarray([0.0, 2.0, -3.0])
    want = np.mean([np.log(2.0), -np.log(1 / (1 + np.exp(-2.0))), -np.log(1 - 1 / (1 + np.exp(3.0)))])
    assert abs(float(losses.bce_with_logits(logits, jnp.asarray([1.0, 1.0, 0.0]))) - want) < 1e-6


def test_jax_forward_kinematics_equals_core_fk():
    rng = np.random.default_rng(2)
    local = quat.normalize(rng.normal(size=(5, 24, 4)))
    root = rng.normal(size=(5, 3))
    p_ref, r_ref = fk.forward_kinematics(root, local)
    p, r = losses.forward_kinematics(jnp.asarray(root, jnp.float32), jnp.asarray(local, jnp.float32))
    np.testing.assert_allclose(np.asarray(p), p_ref, atol=1e-5)
    np.testing.assert_allclose(np.abs(np.sum(np.asarray(r) * r_ref, axis=-1)), 1.0, atol=1e-5)
    # a position loss differentiates through the chain
    g = jax.grad(lambda q: losses.position_error(losses.forward_kinematics(jnp.asarray(root, jnp.float32), q)[0],
                                                 jnp.asarray(p_ref, jnp.float32)))(
        jnp.asarray(quat.normalize(local + 0.05), jnp.float32))
    assert np.all(np.isfinite(np.asarray(g))) and float(jnp.abs(g).sum()) > 0


def _small():
    data = random_poses(1200, seed=3)
    x, y = data.arrays("heading")
    return x, y, ik.Variant("smoke", (16, 16), "heading", epochs=6, lr=3e-3, batch=64)


def test_training_smoke_loss_decreases_onnx_matches_and_runs_are_bit_identical(tmp_path):
    x, y, v = _small()
    net, hist = ik.train(v, x[:1000], y[:1000], x[1000:], y[1000:], seed=0, progress=False)
    assert np.rad2deg(hist.train_loss[-1]) < np.rad2deg(hist.train_loss[0]) - 2.0
    assert hist.best_val_deg < hist.val_deg[0]
    path = export.save(net, tmp_path / "m.onnx", {"variant": "smoke", "input_frame": "heading"})
    assert export.max_difference(net, path, x[1000:]) <= 1e-5
    m = IKModel(path)
    assert m.input_frame == "heading" and m.variant == "smoke"
    q = m.predict(x[0])
    assert q.shape == (8, 4) and np.allclose(np.linalg.norm(q, axis=-1), 1, atol=1e-5)
    # Same seed, same data → the same file (one thread: reproducible to the bit on one machine).
    net2, _ = ik.train(v, x[:1000], y[:1000], x[1000:], y[1000:], seed=0, progress=False)
    p2 = export.save(net2, tmp_path / "m2.onnx", {"variant": "smoke", "input_frame": "heading"})
    assert p2.read_bytes() == path.read_bytes()
    net3, _ = ik.train(v, x[:1000], y[:1000], x[1000:], y[1000:], seed=1, progress=False)
    assert not np.array_equal(net3.W[0], net.W[0])
    with pytest.raises(ValueError):
        m.predict(np.full(10, np.nan))


def test_world_frame_training_redraws_the_yaw_and_stays_reproducible():
    data = random_poses(600, seed=8)
    x, y = data.arrays("world")
    v = ik.Variant("w", (8,), "world", epochs=2, batch=64)
    a, _ = ik.train(v, x, y, x[:100], y[:100], progress=False)
    b, _ = ik.train(v, x, y, x[:100], y[:100], progress=False)
    assert all(np.array_equal(p, q) for p, q in zip(a.W, b.W, strict=True))


def test_ctrl_c_keeps_the_last_checkpoint_and_resume_gives_the_uninterrupted_result(tmp_path):
    x, y, v = _small()
    xf, yf = np.asarray(x[:1000], np.float32), np.asarray(y[:1000], np.float32)
    cfg = fit.FitConfig(epochs=4, lr=3e-3, batch=64, seed=0)
    init = models.mlp_init(jax.random.PRNGKey(0), (10, 16, 32), quat_outputs=8)
    val = (lambda p: ik.evaluate_deg(p, x[1000:], y[1000:]))
    full, hist_full = fit.fit("c", init, ik.loss_fn(v), {"x": xf, "y": yf}, cfg, val, progress=False)

    def ctrl_c(epoch, params, hist):
        if epoch == 3:
            raise KeyboardInterrupt
    ck = tmp_path / "ck.npz"
    with pytest.raises(fit.Interrupted) as e:
        fit.fit("c", init, ik.loss_fn(v), {"x": xf, "y": yf}, cfg, val, checkpoint=ck, progress=False,
                after_epoch=ctrl_c)
    assert e.value.path == ck and e.value.epoch == 2 and "resume" in str(e.value)
    _, _, _, h, done = fit.load_checkpoint(ck, init, fit.optimizer(cfg, 1).init(init))
    assert done == 2 and h.epochs == [1, 2]
    resumed, hist = fit.fit("c", init, ik.loss_fn(v), {"x": xf, "y": yf}, cfg, val, checkpoint=ck, resume=True,
                            progress=False)
    assert hist.epochs == [1, 2, 3, 4] and hist.val_deg == hist_full.val_deg
    for a, b in zip(jax.tree_util.tree_leaves(full), jax.tree_util.tree_leaves(resumed), strict=True):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(ValueError, match="another run"):
        fit.fit("other", init, ik.loss_fn(v), {"x": xf, "y": yf}, cfg, val, checkpoint=ck, resume=True,
                progress=False)


def _sequence_task(rng: np.random.Generator, t: int, b: int) -> tuple[np.ndarray, np.ndarray]:
    """Inputs: a rotation angle increment per step; target: the accumulated rotation about
    y as a quaternion — it needs memory, a frame-by-frame model cannot do it."""
    d = rng.uniform(-0.2, 0.2, size=(t, b, 1)).astype(np.float32)
    ang = np.cumsum(d[..., 0], axis=0)
    q = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), ang).astype(np.float32)
    return d, q


def test_gru_trains_on_a_task_that_needs_memory_and_its_one_step_export_matches_jax(tmp_path):
    rng = np.random.default_rng(0)
    xs, ys = _sequence_task(rng, 20, 256)
    params = models.gru_init(jax.random.PRNGKey(0), 1, 16, (16,), 4, quat_outputs=1)

    def loss(p, batch, key):
        out, _ = models.gru_scan(p, jnp.swapaxes(batch["x"], 0, 1), jnp.zeros((batch["x"].shape[0], 16)))
        return jnp.mean(losses.geodesic(models.normalise_quats(out)[..., 0, :], jnp.swapaxes(batch["y"], 0, 1)))

    xv, yv = _sequence_task(np.random.default_rng(1), 20, 64)

    def val(p):
        out, _ = models.gru_scan(p, jnp.asarray(xv), jnp.zeros((64, 16)))
        return float(np.rad2deg(jnp.mean(losses.geodesic(models.normalise_quats(out)[..., 0, :], jnp.asarray(yv)))))
    data = {"x": np.swapaxes(xs, 0, 1), "y": np.swapaxes(ys, 0, 1)}
    best, hist = fit.fit("gru", params, loss, data, fit.FitConfig(epochs=30, lr=1e-2, batch=32), val, progress=False)
    assert hist.best_val_deg < 0.5 * hist.val_deg[0]
    model = export.gru_step_model(models.to_numpy(best), 1, "toy_gru", {"variant": "toy"})
    path = export.write(model, tmp_path / "gru.onnx")
    assert export.gru_step_difference(models.to_numpy(best), 1, path, xv[:, :8]) <= 1e-5


def test_model_load_errors_are_clear(tmp_path):
    with pytest.raises(IKModelError, match="not found"):
        IKModel(tmp_path / "missing.onnx")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(IKModelError, match="cannot be loaded"):
        IKModel(bad)


def test_heading_inputs_are_invariant_to_turning_the_scene():
    data = random_poses(50, seed=4)
    sig = data.signals()
    yaw = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), 1.1)
    args = (sig.hmd_pos, sig.hmd_rot, sig.ctrl_pos[:, 0], sig.ctrl_pos[:, 1])
    turned = [quat.rotate(yaw, a) if a.shape[-1] == 3 else quat.mul(yaw, a) for a in args]
    x1, _ = features.build_inputs(*args, 1.5, "heading")
    x2, _ = features.build_inputs(*turned, 1.5, "heading")
    assert np.allclose(x1, x2, atol=1e-5)
    xw, _ = features.build_inputs(*args, 1.5, "world")
    assert xw.shape == (50, 10) and xw.dtype == np.float32


def test_default_arm_span_is_the_tpose_controller_distance():
    assert 1.5 < features.default_arm_span() < 1.65


@pytest.mark.parametrize("name", ["ik_upper.onnx", "ik_upper_paper.onnx"])
def test_shipped_models_load_and_match_their_card(name):
    from conftest import ROOT
    import committed
    path = committed.model(name)
    m = IKModel(path)
    assert m.input_frame in features.INPUT_FRAMES
    assert m.variant in (ROOT / "models" / "ik_upper.md").read_text()


def _rand_mlp(sizes, seed):
    return mlp.MLP.from_params(models.mlp_init(jax.random.PRNGKey(seed), sizes, quat_outputs=8, out_scale=1.0))


def test_ensemble_as_one_mlp_is_the_mean_of_scaled_members():
    rng = np.random.default_rng(5)
    nets = [_rand_mlp((10, 6, 5, 32), s) for s in range(3)]
    for n in nets:
        n.b = [b + rng.normal(0, 0.3, size=b.shape).astype(np.float32) for b in n.b]
    x = rng.normal(size=(40, 10)).astype(np.float32)
    ens = mlp.combine(nets, x)
    assert ens.hidden == (18, 15)
    want = 0.0
    for n in nets:
        raw = mlp.forward(n, x).astype(np.float64).reshape(40, 8, 4)
        want = want + raw / np.linalg.norm(raw, axis=-1).mean(axis=0)[None, :, None]
    assert np.allclose(mlp.forward(ens, x).reshape(40, 8, 4), want / 3, atol=1e-5)


def test_training_an_ensemble_variant_gives_one_exportable_network(tmp_path):
    data = random_poses(300, seed=7)
    x, y = data.arrays("heading")
    v = ik.Variant("ens", (8,), "heading", epochs=2, batch=64, members=2)
    net, hist = ik.train(v, x[:250], y[:250], x[250:], y[250:], progress=False)
    assert net.hidden == (16,) and np.isfinite(hist.best_val_deg) and len(hist.val_deg) == 2
    assert abs(ik.evaluate_deg(net, x[250:], y[250:]) - hist.best_val_deg) < 1e-9
    path = export.save(net, tmp_path / "e.onnx", {"variant": "ens", "input_frame": "heading"})
    assert export.max_difference(net, path, x[250:]) <= 1e-5


def test_shipped_joint_count_matches_the_feature_code():
    assert len(features.TARGET_JOINTS) * 4 == features.N_OUTPUTS and smpl.NUM_JOINTS == 24


def test_ctrl_c_of_the_train_command_exits_130_naming_the_kept_checkpoint(tmp_path):
    """SIGINT to a real `virtooair train ik` while it trains: exit 130 (INTERRUPTED), the
    message names the checkpoint, the checkpoint loads, and `--resume` finishes the run."""
    import signal
    import subprocess
    import sys
    import time

    from mocap.synth import write_bvh
    data = tmp_path / "cmu"
    data.mkdir()
    for s in (35, 40, 45):
        write_bvh(data / f"{s:02d}_01.bvh", frames=60, seed=s)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "virtooair", "train", "ik", "--data", str(data), "--out", str(out),
           "--models", "", "--variants", "paper", "--cache", str(tmp_path / "cache")]
    proc = subprocess.Popen([*cmd, "--epochs", "100000"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ck = out / "ckpt_ik_paper.npz"
    deadline = time.monotonic() + 120
    while not ck.is_file() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert ck.is_file(), proc.communicate()[1][-2000:]
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    assert str(ck) in err and "--resume" in err
    z = np.load(ck)
    assert int(__import__("json").loads(str(z["meta"]))["epoch"]) >= 1
    done = subprocess.run([*cmd, "--epochs", "3"], capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-2000:]


def test_sequence_chunks_score_every_step_once_and_warm_up_the_rest():
    from virtooair.training import sequences
    seqs = [{"x": np.arange(10, dtype=np.float32)[:, None], "q": np.arange(10)}, {"x": np.ones((3, 1)), "q": np.arange(3)}]
    d = sequences.chunks(seqs, length=4, burn_in=1)
    # motion 1: [0-3] [3-6] [6-9] [9] → steps scored 0..3, 4..6, 7..9; motion 2: [0-2] padded
    assert d["x"].shape == (4, 4, 1) and d["q"].shape == (4, 4)
    assert d["q"].tolist() == [[0, 1, 2, 3], [3, 4, 5, 6], [6, 7, 8, 9], [0, 1, 2, 2]]
    assert d[sequences.MASK].tolist() == [[1, 1, 1, 1], [0, 1, 1, 1], [0, 1, 1, 1], [1, 1, 1, 0]]
    scored = np.concatenate([d["q"][k][d[sequences.MASK][k] > 0] for k in range(3)])
    assert scored.tolist() == list(range(10))
    with pytest.raises(ValueError):
        sequences.chunks(seqs, length=4, burn_in=4)


def _random_gru(seed: int, n_in: int, hid: int, n_quats: int, n_rest: int) -> dict:
    p = models.to_numpy(models.gru_init(jax.random.PRNGKey(seed), n_in, hid, (8,), 4 * n_quats + n_rest,
                                        quat_outputs=n_quats))
    for k in ("bx", "bh"):       # non-zero biases: a wrong slice of the state shows
        p[k] = np.random.default_rng(seed).normal(0.0, 0.3, p[k].shape).astype(np.float32)
    return p


def _steps(path, xs: np.ndarray, hid: int) -> tuple[np.ndarray, np.ndarray]:
    import onnxruntime as ort
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    h = np.zeros((1, hid), np.float32)
    ys, hs = [], []
    for x in xs:
        y, h = sess.run(None, {export.INPUT_NAME: x[None], export.STATE_IN: h})
        ys.append(y[0])
        hs.append(h[0])
    return np.array(ys, np.float64), np.array(hs)


def test_a_stateful_ensemble_is_its_members_mean_with_their_states_side_by_side(tmp_path):
    """Known answers: a member and its sign-flipped twin (every quaternion −q: the same rotations)
    average to the member itself, not to zero; two different members (state sizes 6 and 10)
    give the hemisphere-aligned, renormalised mean of their quaternions, the mean of the rest,
    and the concatenation of their states, step by step with the state fed back."""
    n_in, nq, n_rest = 5, 2, 3
    xs = np.random.default_rng(3).normal(size=(12, n_in)).astype(np.float32)
    pa, pb = _random_gru(0, n_in, 6, nq, n_rest), _random_gru(1, n_in, 10, nq, n_rest)
    flip = {**pa, "head": [dict(layer) for layer in pa["head"]]}
    last = flip["head"][-1]
    last["W"], last["b"] = last["W"].copy(), last["b"].copy()
    last["W"][:, :4 * nq] *= -1.0
    last["b"][:4 * nq] *= -1.0
    a, b, f = (export.gru_step_model(p, nq, "m") for p in (pa, pb, flip))
    ya, ha = _steps(export.write(a, tmp_path / "a.onnx"), xs, 6)
    yb, hb = _steps(export.write(b, tmp_path / "b.onnx"), xs, 10)
    yf, _ = _steps(export.write(f, tmp_path / "f.onnx"), xs, 6)
    np.testing.assert_allclose(yf[:, :4 * nq], -ya[:, :4 * nq], atol=1e-6)      # the twin: −q, same rest

    twin = export.write(export.stateful_ensemble([a, f], nq, "ens", {"variant": "twin"}), tmp_path / "twin.onnx")
    yt, _ = _steps(twin, xs, 12)
    np.testing.assert_allclose(yt, ya, atol=1e-6)

    ens = export.stateful_ensemble([a, b], nq, "ens", {"variant": "pair"})
    meta = {p.key: p.value for p in ens.metadata_props}
    assert meta["state_size"] == "16" and meta["members"] == "2" and meta["member_state_sizes"] == "[6, 10]"
    ye, he = _steps(export.write(ens, tmp_path / "ens.onnx"), xs, 16)
    qa, qb = ya[:, :4 * nq].reshape(-1, nq, 4), yb[:, :4 * nq].reshape(-1, nq, 4)
    qb = np.where(np.sum(qa * qb, axis=-1, keepdims=True) < 0, -qb, qb)
    want_q = quat.normalize(qa + qb).reshape(-1, 4 * nq)
    np.testing.assert_allclose(ye[:, :4 * nq], want_q, atol=1e-6)
    np.testing.assert_allclose(ye[:, 4 * nq:], (ya[:, 4 * nq:] + yb[:, 4 * nq:]) / 2, atol=1e-6)
    np.testing.assert_allclose(he, np.concatenate([ha, hb], axis=1), atol=1e-6)


def test_a_stateful_ensemble_refuses_members_that_do_not_fit_together():
    n_in = 4
    a = export.gru_step_model(_random_gru(0, n_in, 6, 1, 2), 1, "m")
    with pytest.raises(ValueError, match="two members"):
        export.stateful_ensemble([a], 1, "ens")
    wider = export.gru_step_model(_random_gru(1, n_in, 6, 1, 3), 1, "m")
    with pytest.raises(ValueError, match="width"):
        export.stateful_ensemble([a, wider], 1, "ens")
    stateless = export.to_onnx(mlp.MLP([np.zeros((n_in, 32), np.float32)], [np.zeros(32, np.float32)], {}))
    with pytest.raises(ValueError, match="one-step graph"):
        export.stateful_ensemble([a, stateless], 1, "ens")
