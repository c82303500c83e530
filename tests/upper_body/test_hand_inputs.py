"""The network's hand inputs (issue 28): each controller's rotation as two matrix columns after
the paper's 10 inputs, in the network's input frame; models that take them say so in their
metadata, and the trainer's yaw augmentation turns them with the rest."""
from __future__ import annotations

import numpy as np
import onnx
import pytest
from virtooair import model_files as paths
from virtooair.core import quat
from virtooair.training import ik
from virtooair.upper_body import features as F
from virtooair.upper_body.onnx_model import IKModel, IKModelError


def devices(rng: np.random.Generator, n: int):
    hp = rng.normal(0, 0.5, (n, 3)) + [0, 1.6, 0]
    hr = quat.from_rotvec(rng.normal(0, 0.6, (n, 3)))
    cp = hp[:, None, :] + rng.normal(0, 0.3, (n, 2, 3))
    cr = quat.from_rotvec(rng.normal(0, 1.5, (n, 2, 3)))
    return hp, hr, cp, cr


def test_the_hand_inputs_are_the_controllers_matrix_columns():
    rng = np.random.default_rng(0)
    hp, hr, cp, cr = devices(rng, 50)
    plain, _ = F.build_inputs(hp, hr, cp[:, 0], cp[:, 1], 1.6, "world")
    x, h = F.build_inputs(hp, hr, cp[:, 0], cp[:, 1], 1.6, "world", cr)
    assert x.shape == (50, F.N_INPUTS + F.N_HAND_INPUTS) and np.array_equal(x[:, :F.N_INPUTS], plain)
    m = quat.to_matrix(cr)
    for k in range(2):
        assert np.allclose(x[:, 10 + 6 * k:13 + 6 * k], m[:, k, :, 0], atol=1e-6)     # the controller's x axis
        assert np.allclose(x[:, 13 + 6 * k:16 + 6 * k], m[:, k, :, 1], atol=1e-6)     # its y axis
    # a non-unit rotation is the same rotation
    x2, _ = F.build_inputs(hp, hr, cp[:, 0], cp[:, 1], 1.6, "world", 3.0 * cr)
    assert np.allclose(x2, x, atol=1e-6)
    # one frame alone is the same row
    x1, _ = F.build_inputs(hp[7], hr[7], cp[7, 0], cp[7, 1], 1.6, "world", cr[7])
    assert np.allclose(x1, x[7], atol=1e-7)


def test_in_the_heading_frame_turning_on_the_spot_changes_nothing():
    rng = np.random.default_rng(1)
    hp, hr, cp, cr = devices(rng, 40)
    x, _ = F.build_inputs(hp, hr, cp[:, 0], cp[:, 1], 1.6, "heading", cr)
    yaw = quat.from_axis_angle([0.0, 1.0, 0.0], rng.uniform(-3, 3, 40))
    turn = lambda v: quat.rotate(yaw[:, None, :], v)                        # noqa: E731
    y, _ = F.build_inputs(quat.rotate(yaw, hp), quat.mul(yaw, hr), turn(cp[:, 0:1])[:, 0], turn(cp[:, 1:2])[:, 0],
                          1.6, "heading", quat.mul(yaw[:, None, :], cr))
    assert np.allclose(x, y, atol=2e-5)


def test_the_trainers_yaw_turns_the_hands_with_the_rest():
    """``yaw_augment`` on 22 inputs: the first 10 as for the paper's inputs (same random draws),
    the hands' columns turned by the same yaw as the headset."""
    rng = np.random.default_rng(2)
    hp, hr, cp, cr = devices(rng, 30)
    x, _ = F.build_inputs(hp, hr, cp[:, 0], cp[:, 1], 1.6, "world", cr)
    y = quat.from_rotvec(rng.normal(0, 0.5, (30, 8, 3))).astype(np.float32)
    x10, y10 = ik.yaw_augment(x[:, :10], y, np.random.default_rng(5))
    x22, y22 = ik.yaw_augment(x, y, np.random.default_rng(5))
    assert np.array_equal(x22[:, :10], x10) and np.array_equal(y22, y10)
    # the yaw the augmentation drew, read back from the headset's rotation
    yaw = quat.mul(x10[:, 0:4].astype(np.float64), quat.conj(quat.canonical(hr)))
    want, _ = F.build_inputs(hp, hr, cp[:, 0], cp[:, 1], 1.6, "world", quat.mul(yaw[:, None, :], cr))
    assert np.allclose(x22[:, 10:], want[:, 10:], atol=1e-5)


def test_the_hands_variant_records_its_inputs():
    v = ik.VARIANTS["ensemble4rh"]
    assert v.hands and not ik.VARIANTS["paper"].hands
    with pytest.raises(ValueError, match="paper's inputs"):
        ik.Variant("w", (8,), "heading", window=3, hands=True)


def _with_meta(tmp_path, **kv) -> str:
    proto = onnx.load(str(paths.model_path("ik_upper_paper.onnx")))
    for k, v in kv.items():
        proto.metadata_props.add(key=k, value=v)
    f = tmp_path / "m.onnx"
    onnx.save(proto, str(f))
    return str(f)


def test_a_model_says_which_inputs_it_takes(tmp_path):
    paper = IKModel(paths.model_path("ik_upper_paper.onnx"), warmup=0)
    assert not paper.hands and paper.n_inputs == 10
    with pytest.raises(IKModelError, match="unknown inputs"):
        IKModel(_with_meta(tmp_path, inputs="feet"), warmup=0)
    with pytest.raises(IKModelError, match=r"expected \(N, 22\)"):        # a 10-input graph that claims the hands
        IKModel(_with_meta(tmp_path, inputs="hands"), warmup=0)
    shipped = IKModel(paths.model_path("ik_upper.onnx"), warmup=0)
    rng = np.random.default_rng(3)
    hp, hr, cp, cr = devices(rng, 5)
    x, h = shipped.build_inputs(hp, hr, cp, cr, 1.6)
    assert x.shape == (5, shipped.n_inputs)
    assert shipped.predict(x).shape == (5, 8, 4)
