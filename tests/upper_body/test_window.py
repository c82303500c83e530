"""Temporal-window inputs: training stacking, live history, export and runtime."""
import numpy as np
import pytest

from virtooair.training import export, ik
from virtooair.upper_body import features
from virtooair.upper_body.onnx_model import IKModel

from ik.helpers import random_poses


def test_stack_window_takes_earlier_frames_of_the_same_motion_only():
    x = np.arange(8, dtype=np.float32)[:, None] * np.ones((1, 10), np.float32)
    motion = np.array([0, 0, 0, 0, 0, 1, 1, 1])
    w = features.stack_window(x, motion, window=3, step=2)
    assert w.shape == (8, 30)
    assert w[4, ::10].tolist() == [4, 2, 0]
    assert w[3, ::10].tolist() == [3, 1, 0]            # clamped at the motion's first frame
    assert w[7, ::10].tolist() == [7, 5, 5]            # never reaches into motion 0
    with pytest.raises(ValueError):
        features.stack_window(x, motion, 0, 1)


def test_input_history_matches_stack_window_at_the_training_rate_and_at_90hz():
    rng = np.random.default_rng(0)
    x30 = rng.normal(size=(40, 10)).astype(np.float32)
    ref = features.stack_window(x30, np.zeros(40, int), window=3, step=3)
    h = features.InputHistory(window=3, dt_s=0.1)
    for i in range(40):                                 # 30 Hz samples
        assert np.array_equal(h.push(int(i * 1e9 / 30), x30[i]), ref[i])
    # 90 Hz: every third sample is a 30 Hz frame; the window picks those exactly
    h = features.InputHistory(window=3, dt_s=0.1)
    for i in range(120):
        out = h.push(int(i * 1e9 / 90), x30[i // 3] if i % 3 == 0 else np.zeros(10, np.float32))
        if i % 3 == 0 and i >= 18:
            assert np.array_equal(out, ref[i // 3])
    # time going backwards restarts the history instead of mixing sessions
    assert np.array_equal(h.push(0, x30[0]), np.tile(x30[0], 3))


def test_window_model_exports_and_runs(tmp_path):
    data = random_poses(400, seed=8)
    v = ik.Variant("win", (8,), "heading", epochs=1, batch=64, window=3, window_step=2)
    x, y = data.arrays("heading", window=v.window, step=v.window_step)
    assert x.shape == (400, 30)
    net, _ = ik.train(v, x, y, x[:50], y[:50], progress=False)
    path = export.save(net, tmp_path / "w.onnx", {"variant": "win", "input_frame": "heading", "window": 3,
                                                  "window_dt_s": 2 / 30})
    assert export.max_difference(net, path, x[:64]) <= 1e-5
    m = IKModel(path)
    assert (m.window, m.n_inputs) == (3, 30) and abs(m.window_dt_s - 2 / 30) < 1e-9
    assert m.predict(x[0]).shape == (8, 4)
    with pytest.raises(ValueError, match="30 values"):
        m.predict(x[0, :10])
    with pytest.raises(ValueError, match="heading"):
        ik.Variant("bad", (8,), "world", window=3)


def test_table1_evaluates_a_window_model_with_stride(tmp_path):
    from virtooair.evaluation import ik as evik
    fit = random_poses(300, seed=9)
    paths = {}
    for name, v in (("tiny", ik.Variant("tiny", (8,), "world", epochs=1, batch=64)),
                    ("win", ik.Variant("win", (8,), "heading", epochs=1, batch=64, window=3, window_step=2))):
        x, y = fit.arrays(v.frame, window=v.window, step=v.window_step)
        net, _ = ik.train(v, x, y, x[:50], y[:50], progress=False)
        paths[name] = export.save(net, tmp_path / f"{name}.onnx", {
            "variant": name, "input_frame": v.frame, "window": v.window, "window_dt_s": v.window_step / 30})
    test = random_poses(30, seed=10, motions=2, subject=3)
    res = evik.evaluate(test, paths, best="win", paper="tiny", stride=3)
    assert res["frames"] == 10 and len(res["table1"]) == 7 and res["stride"] == 3
    rows = {r["method"]: r for r in res["table1"]}
    assert rows["best (win) + CCD"]["per_joint_mpjpe_mm"]["left_wrist"] < 1.0
    assert "every 3-th frame" in evik.markdown(res)
