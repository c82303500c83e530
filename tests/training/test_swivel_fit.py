"""``training.swivel``: the learned arm swivel's targets and fit against known answers, and the
shipped network's weights are what the fit gives on the CMU training people."""
from __future__ import annotations

import json

import numpy as np
import onnx
import pytest

from virtooair.core import quat
from virtooair.training import swivel as T
from virtooair.upper_body import swivel

from conftest import ROOT, SHARED_CMU


def synthetic_arm(rng: np.random.Generator, n: int, psi_true: np.ndarray) -> T.Arm:
    """Random solved arms whose truth is the same arm turned by ``psi_true``."""
    rot = lambda: quat.from_rotvec(rng.normal(0, 1.0, (n, 3)))       # noqa: E731
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    arm = T.Arm(rng.normal(size=(n, swivel.N_FEATURES)), axis, rot(), rot(), rot(), rot(),
                np.zeros((n, 4)), np.zeros((n, 4)))
    arm.true_shoulder, arm.true_wrist = T.turned(arm, psi_true)
    return arm


def test_the_best_turn_is_the_turn_the_truth_was_made_with():
    rng = np.random.default_rng(0)
    psi = np.deg2rad(rng.choice(T.GRID_DEG, 300))
    arm = synthetic_arm(rng, 300, psi)
    assert np.allclose(T.best_turn(arm), psi, atol=1e-12)
    assert np.allclose(T.error_deg(arm, psi), 0.0, atol=1e-6)
    assert np.all(T.error_deg(arm, np.zeros(300))[np.abs(psi) > 0.01] > 0.5)
    # between grid points: the nearest one
    off = np.deg2rad(T.GRID_DEG[1:-1] + 1.0)
    arm = synthetic_arm(rng, len(off), off)
    assert np.allclose(T.best_turn(arm), off - np.deg2rad(1.0), atol=1e-12)


def test_ridge_recovers_known_weights_and_shrinks_with_lambda():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(2000, 20))
    w = rng.normal(size=20)
    assert np.allclose(T.ridge(x, x @ w, 0.0), w, atol=1e-10)
    assert np.allclose(T.ridge(x, x @ w, 1e-6), w, atol=1e-6)
    assert np.linalg.norm(T.ridge(x, x @ w, 1e5)) < 0.5 * np.linalg.norm(w)


def test_fit_learns_a_turn_that_is_quadratic_in_the_features():
    """A truth turned by a known quadratic of the features: the fit finds it (to the grid's 3°)."""
    rng = np.random.default_rng(2)
    n = 4000
    x = np.column_stack([rng.uniform(-1, 1, (n, swivel.N_FEATURES - 1)), np.ones(n)])
    w_true = np.zeros(swivel.N_WEIGHTS)
    w_true[[0, 3, swivel.N_FEATURES - 1]] = (0.4, -0.3, 0.1)
    w_true[swivel.N_FEATURES + 1] = 0.2                        # x0 · x1
    psi = np.clip(swivel.expand_batch(x) @ w_true, -swivel.MAX_TURN, swivel.MAX_TURN)
    arm = synthetic_arm(rng, n, psi)
    arm.x = x
    w = T.fit({"left": arm, "right": arm}, lam=1e-3)["left"]
    assert np.abs(T.predict(arm, np.array(w)) - psi).max() < np.deg2rad(3.0)
    assert np.allclose(w, w_true, atol=0.02)
    meta = json.loads(T.to_metadata({"left": w, "right": w}, n))
    assert meta["features"] == list(swivel.FEATURES) and len(meta["left"]) == swivel.N_WEIGHTS


@pytest.mark.skipif(not (SHARED_CMU / "MANIFEST.json").is_file(), reason=f"CMU data not at {SHARED_CMU}")
def test_the_shipped_swivel_is_the_fit_on_the_training_people_and_beats_the_hand_vote(tmp_path):
    """``train ik``'s fit on the shipped network's training frames gives the weights it carries;
    on the validation people it turns the arms better than the quarter hand vote did."""
    from virtooair.evaluation.ik import DEFAULT_IMPORT
    from virtooair.training import dataset, ik
    from virtooair.upper_body.onnx_model import IKModel
    path = ROOT / "models" / "ik_upper.onnx"
    meta = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    data = dataset.load_cached(SHARED_CMU, ROOT / ".cache" / "ik", fps=float(meta["data_fps"]), options=DEFAULT_IMPORT)
    fit_d, va, _ = ik.split_parts(data)
    solve = ik._compiled_ccd()
    weights, frames = T.fit_network(path, fit_d, solve)
    shipped = json.loads(meta[T.META_KEY])
    assert shipped["frames"] == frames
    for side in T.SIDES:
        assert np.allclose(weights[side], shipped[side], rtol=1e-7, atol=1e-9), side
    arms = T.solve_arms(IKModel(path, warmup=0), va.subset(np.arange(len(va)) % T.STRIDE == 0), solve)
    for side in T.SIDES:
        a = arms[side]
        vote = T.error_deg(a, swivel.SHRINK * a.x[:, 0]).mean()
        learned = T.error_deg(a, T.predict(a, np.array(weights[side]))).mean()
        assert learned < vote - 2.0, (side, learned, vote)
