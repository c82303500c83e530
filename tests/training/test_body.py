"""Scaled bodies (other people's proportions) and the scaled-skeleton evaluation."""
import numpy as np

from virtooair.core import smpl
from virtooair.evaluation import ik as evik
from virtooair.training import body, export, ik
from virtooair.upper_body.features import default_arm_span

from ik.helpers import random_poses


def test_scaled_bodies_are_symmetric_within_the_spread_and_calibrate():
    assert np.array_equal(body.scaled(np.ones(len(body.LIMB_GROUPS))), smpl.DEFAULT_OFFSETS)
    b = body.random_bodies(200, np.random.default_rng(1), spread=0.15)
    ratio = np.linalg.norm(b, axis=-1)[:, 1:] / np.linalg.norm(smpl.DEFAULT_OFFSETS, axis=-1)[1:]
    assert ratio.min() >= 0.85 - 1e-12 and ratio.max() <= 1.15 + 1e-12 and ratio.std() > 0.05
    left = [smpl.J[n] for n in smpl.JOINT_NAMES if n.startswith("left_")]
    right = [smpl.J[n.replace("left_", "right_")] for n in smpl.JOINT_NAMES if n.startswith("left_")]
    assert np.allclose(np.linalg.norm(b[:, left], axis=-1), np.linalg.norm(b[:, right], axis=-1))
    assert abs(body.arm_span(smpl.DEFAULT_OFFSETS) - default_arm_span()) < 1e-12
    big = body.scaled(np.full(len(body.LIMB_GROUPS), 1.15))
    assert body.arm_span(big) > default_arm_span() * 1.1
    assert body.head_height(big) > body.head_height(smpl.DEFAULT_OFFSETS)
    spans = body.arm_span(b)
    assert spans.shape == (200,) and spans.min() < default_arm_span() < spans.max()


def test_scaled_evaluation(tmp_path):
    fit = random_poses(400, seed=5)
    x, y = fit.arrays("world")
    net, _ = ik.train(ik.Variant("tiny", (8,), "world", epochs=1, batch=64), x, y, x[:50], y[:50], progress=False)
    paths = {"tiny": export.save(net, tmp_path / "tiny.onnx", {"variant": "tiny", "input_frame": "world"})}
    test = random_poses(20, seed=6, motions=2, subject=3)
    plain = evik.evaluate(test, paths, best="tiny", paper="tiny")
    same = evik.evaluate_scaled(test, paths, best="tiny", paper="tiny", spread=0.0)
    n = len(plain["table1"])
    assert [r["mpjre_deg"] for r in same["table1"][:n]] == [r["mpjre_deg"] for r in plain["table1"]]
    # the default body's own span: the span-scaled reach changes nothing
    assert same["table1"][n]["method"].endswith("reach ÷ span")
    assert abs(same["table1"][n]["mpjre_deg"] - plain["table1"][n - 1]["mpjre_deg"]) < 1e-9
    assert [r["scale"] for r in same["uniform"]] == [0.85, 0.85, 1.15, 1.15]
    sc = evik.evaluate_scaled(test, paths, best="tiny", paper="tiny", spread=0.15)
    lo, _, hi = sc["arm_span_m"]
    assert lo < hi and sc["frames"] == 20
    rows = {r["method"]: r for r in sc["table1"]}
    before = {r["method"]: r for r in plain["table1"]}
    # other bodies move the devices: the solvers' answers and errors change
    assert np.isfinite(rows["learned (tiny) + CCD"]["mpjre_deg"])
    assert rows["learned (tiny) + CCD"]["mpjpe_mm"] != before["learned (tiny) + CCD"]["mpjpe_mm"]
    plain["scaled"] = sc
    assert "scaled ±15 % per limb" in evik.markdown(plain) and "bodies scaled ±15 %" in evik.terminal(plain)
