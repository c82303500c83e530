"""The shipped landmark models without their segmentation output (models/convert_blazepose.py,
step 6): ``drop_outputs`` removes an output and exactly the nodes only it needs, the other
outputs are computed as before, and the committed files are the pinned result."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from onnx import TensorProto, helper, numpy_helper

from virtooair.camera_legs.vision.blazepose import LANDMARK_MODELS, LANDMARK_OUTPUTS, landmark_file
from virtooair.model_files import models_dir


def _two_heads(path: Path) -> None:
    """x -> trunk (MatMul + Relu) -> head a (Add) and head b (MatMul, its own weight, then Sigmoid)."""
    rng = np.random.default_rng(0)
    w, wb = (numpy_helper.from_array(rng.normal(size=(4, 4)).astype(np.float32), n) for n in ("w", "wb"))
    one = numpy_helper.from_array(np.ones(4, np.float32), "one")
    nodes = [helper.make_node("MatMul", ["x", "w"], ["t0"]), helper.make_node("Relu", ["t0"], ["trunk"]),
             helper.make_node("Add", ["trunk", "one"], ["a"]),
             helper.make_node("MatMul", ["trunk", "wb"], ["b0"]), helper.make_node("Sigmoid", ["b0"], ["b"])]
    vec = [1, 4]
    g = helper.make_graph(nodes, "two_heads", [helper.make_tensor_value_info("x", TensorProto.FLOAT, vec)],
                          [helper.make_tensor_value_info(n, TensorProto.FLOAT, vec) for n in ("a", "b")],
                          [w, wb, one], value_info=[helper.make_tensor_value_info("b0", TensorProto.FLOAT, vec)])
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)], producer_name="test")
    helper.set_model_props(m, {"source": "unit test"})
    onnx.save(m, str(path))


def test_drop_outputs_removes_only_what_the_dropped_output_needs(convert, tmp_path):
    path = tmp_path / "m.onnx"
    _two_heads(path)
    x = np.arange(4, dtype=np.float32).reshape(1, 4) - 1.5
    before = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(["a"], {"x": x})[0]
    assert convert.drop_outputs(path, {"b"}) == 2                       # MatMul(wb) and Sigmoid
    m = onnx.load(str(path))
    assert [o.name for o in m.graph.output] == ["a"]
    assert [n.op_type for n in m.graph.node] == ["MatMul", "Relu", "Add"]
    assert sorted(i.name for i in m.graph.initializer) == ["one", "w"]   # b's weight is gone
    assert not m.graph.value_info                                        # b0's shape entry too
    assert m.producer_name == "test" and {p.key: p.value for p in m.metadata_props} == {"source": "unit test"}
    after = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"x": x})
    assert len(after) == 1 and np.array_equal(after[0], before)
    with pytest.raises(RuntimeError, match="no output"):
        convert.drop_outputs(path, {"b"})


@pytest.mark.parametrize("model", LANDMARK_MODELS)
def test_the_shipped_landmark_files_are_the_pinned_ones_without_segmentation(convert, model):
    path = models_dir() / landmark_file(model)
    assert convert.sha256(path) == convert.ONNX_SHA256[model]
    assert convert.CONVERTED_SHA256[model] != convert.ONNX_SHA256[model]
    outs = [o.name for o in ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).get_outputs()]
    assert convert.SEGMENTATION_OUTPUT not in outs and sorted(outs) == sorted(LANDMARK_OUTPUTS)


def test_a_landmark_file_that_still_has_its_segmentation_runs_too(convert, tmp_path, bus_photo):
    """A conversion of one's own (or the previous release's file): BlazePose asks for its four
    outputs by name.  Made here by appending a segmentation-like output to the shipped lite."""
    m = onnx.load(str(models_dir() / landmark_file("lite")))
    extra = helper.make_node("Identity", [m.graph.output[0].name], [convert.SEGMENTATION_OUTPUT])
    m.graph.node.append(extra)
    m.graph.output.append(helper.make_tensor_value_info(convert.SEGMENTATION_OUTPUT, TensorProto.FLOAT, None))
    d = tmp_path / "models"
    d.mkdir()
    onnx.save(m, str(d / landmark_file("lite")))
    (d / "pose_detection.onnx").symlink_to(models_dir() / "pose_detection.onnx")
    from virtooair.camera_legs.vision.blazepose import BlazePose
    mine, ours = BlazePose(d, intra_op_threads=1, model="lite"), BlazePose(intra_op_threads=1, model="lite")
    roi = ours.roi_from_detection(ours.detect(bus_photo)[0])
    a, b = mine.landmarks(bus_photo, roi), ours.landmarks(bus_photo, roi)
    assert a.present and np.array_equal(a.image_px, b.image_px) and np.array_equal(a.world, b.world)
