import numpy as np
import pytest

from virtooair.core import quat
from virtooair.training import export, network, train
from virtooair.upper_body import features
from virtooair.upper_body.onnx_model import IKModel, IKModelError

from ik.helpers import random_poses


def test_gradients_match_finite_differences():
    rng = np.random.default_rng(0)
    net = network.init_mlp((7, 5), seed=1)
    # Non-zero biases: with zero biases a sample whose ReLUs are all off sits exactly on a kink.
    net.b = [b + rng.normal(0, 0.3, size=b.shape) for b in net.b]
    x = rng.normal(size=(6, 10))
    t = quat.normalize(rng.normal(size=(6, 8, 4)))

    def loss(n):
        return network.geodesic_loss(network.forward(n, x), t)[0].mean()

    out, acts = network.forward(net, x, keep=True)
    _, g = network.geodesic_loss(out, t)
    gW, gb = network.backward(net, acts, g)
    for k in range(len(net.W)):
        for arr, grad in ((net.W[k], gW[k]), (net.b[k], gb[k])):
            for idx in list(np.ndindex(arr.shape))[:12]:
                old = arr[idx]
                arr[idx] = old + 1e-6
                lp = loss(net)
                arr[idx] = old - 1e-6
                lm = loss(net)
                arr[idx] = old
                assert abs((lp - lm) / 2e-6 - grad[idx]) < 1e-5 * max(1, abs(grad[idx]))


def test_loss_is_the_geodesic_angle_and_finite_at_zero_error():
    rng = np.random.default_rng(1)
    a = quat.normalize(rng.normal(size=(50, 8, 4)))
    b = quat.normalize(rng.normal(size=(50, 8, 4)))
    ang, _ = network.geodesic_loss(a.reshape(50, 32), b)
    assert np.allclose(ang, quat.geodesic_angle(a, b), atol=1e-9)
    ang, g = network.geodesic_loss(a.reshape(50, 32) * 3.0, -a)
    assert np.allclose(ang, 0, atol=1e-6) and np.all(np.isfinite(g))


def test_training_smoke_loss_decreases_and_onnx_matches(tmp_path):
    data = random_poses(1200, seed=3)
    x, y = data.arrays("heading")
    v = train.Variant("smoke", (16, 16), "heading", epochs=6, lr=3e-3, batch=64)
    net, hist = train.train(v, x[:1000], y[:1000], x[1000:], y[1000:], seed=0, progress=False)
    assert hist.train_deg[-1] < hist.train_deg[0] - 2.0
    path = export.save(net, tmp_path / "m.onnx", {"variant": "smoke", "input_frame": "heading"})
    assert export.max_difference(net, path, x[1000:]) <= 1e-5
    m = IKModel(path)
    assert m.input_frame == "heading" and m.variant == "smoke"
    q = m.predict(x[0])
    assert q.shape == (8, 4) and np.allclose(np.linalg.norm(q, axis=-1), 1, atol=1e-5)
    # Same seed, same data → the same file (reproducible to the bit on one machine).
    net2, _ = train.train(v, x[:1000], y[:1000], x[1000:], y[1000:], seed=0, progress=False)
    p2 = export.save(net2, tmp_path / "m2.onnx", {"variant": "smoke", "input_frame": "heading"})
    assert p2.read_bytes() == path.read_bytes()
    with pytest.raises(ValueError):
        m.predict(np.full(10, np.nan))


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


def test_ensemble_as_one_mlp_is_the_mean_of_scaled_members():
    rng = np.random.default_rng(5)
    nets = [network.init_mlp((6, 5), seed=s) for s in range(3)]
    for n in nets:
        n.W[-1] = n.W[-1] + rng.normal(0, 0.3, size=n.W[-1].shape)
    x = rng.normal(size=(40, 10))
    ens = network.combine(nets, x)
    assert ens.hidden == (18, 15)
    want = 0.0
    for n in nets:
        raw = network.forward(n, x).reshape(40, 8, 4)
        want = want + raw / np.linalg.norm(raw, axis=-1).mean(axis=0)[None, :, None]
    assert np.allclose(network.forward(ens, x).reshape(40, 8, 4), want / 3, atol=1e-10)


def test_training_an_ensemble_variant_gives_one_exportable_network(tmp_path):
    data = random_poses(300, seed=7)
    x, y = data.arrays("heading")
    v = train.Variant("ens", (8,), "heading", epochs=2, batch=64, members=2)
    net, hist = train.train(v, x[:250], y[:250], x[250:], y[250:], progress=False)
    assert net.hidden == (16,) and np.isfinite(hist.best_val_deg) and len(hist.val_deg) == 2
    assert abs(train.evaluate_deg(net, x[250:], y[250:]) - hist.best_val_deg) < 1e-9
    path = export.save(net, tmp_path / "e.onnx", {"variant": "ens", "input_frame": "heading"})
    assert export.max_difference(net, path, x[250:]) <= 1e-5
