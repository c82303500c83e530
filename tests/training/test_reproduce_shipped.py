"""`make train` reproduces the shipped files: retraining the paper IK network (8 s) on the
CMU data gives models/ik_upper_paper.onnx's weights to the bit.

The whole-file bytes differ only where the metadata names the data: ``data_key`` hashes
the data files' names, sizes and modification times (the dataset cache's key), so a copy
of the data with other mtimes gives another key and the same weights.
"""
import json

import numpy as np
import onnx
import pytest
from onnx import numpy_helper

from virtooair.training import dataset, ik

from conftest import ROOT, SHARED_CMU


def _weights(model: onnx.ModelProto) -> dict[str, np.ndarray]:
    return {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}


@pytest.mark.skipif(not (SHARED_CMU / "MANIFEST.json").is_file(), reason=f"CMU data not at {SHARED_CMU}")
def test_retraining_the_paper_network_gives_the_shipped_weights_bit_for_bit(tmp_path):
    shipped = onnx.load(str(ROOT / "models" / "ik_upper_paper.onnx"))
    meta = {p.key: p.value for p in shipped.metadata_props}
    assert meta["producer"].endswith("(jax)"), "the shipped paper model was not made by this trainer"
    data = dataset.load_cached(SHARED_CMU, ROOT / ".cache" / "ik", fps=float(meta["data_fps"]))
    res = ik.run(data, ["paper"], tmp_path, seed=int(meta["seed"]), progress=False)
    mine = onnx.load(res["variants"]["paper"]["path"])
    a, b = _weights(mine), _weights(shipped)
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].tobytes() == b[k].tobytes(), f"initializer {k} differs"
    got = {p.key: p.value for p in mine.metadata_props}
    # run alone, paper is this run's best and carries the swivel fitted to it (training.swivel);
    # the shipped paper file is not the best of `make train` and has none
    assert "arm_swivel" in got and "arm_swivel" not in meta
    drop = {"data_key", "arm_swivel"}
    assert {k: v for k, v in got.items() if k not in drop} == {k: v for k, v in meta.items() if k not in drop}
    assert json.loads(got["val_mean_angle_deg"]) == json.loads(meta["val_mean_angle_deg"])
