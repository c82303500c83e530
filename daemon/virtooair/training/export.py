"""Export a trained MLP to ONNX (opset 17) with the per-quaternion normalisation in
the graph, and check onnxruntime against the numpy forward pass."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from ..upper_body.features import N_OUTPUTS, TARGET_JOINTS
from . import network

OPSET = 17
INPUT_NAME = "inputs"
OUTPUT_NAME = "rotations"


def mlp_nodes(net: network.MLP, input_name: str) -> tuple[list, list, str]:
    """(nodes, initialisers, name of the raw output) of the MLP's Gemm/Relu layers."""
    nodes, inits = [], []
    h = input_name
    for k, (w, b) in enumerate(zip(net.W, net.b, strict=True)):
        inits += [numpy_helper.from_array(w.astype(np.float32), f"W{k}"),
                  numpy_helper.from_array(b.astype(np.float32), f"b{k}")]
        nodes.append(helper.make_node("Gemm", [h, f"W{k}", f"b{k}"], [f"z{k}"]))
        h = f"z{k}"
        if k < len(net.W) - 1:
            nodes.append(helper.make_node("Relu", [h], [f"a{k}"]))
            h = f"a{k}"
    return nodes, inits, h


def to_onnx(net: network.MLP, metadata: dict[str, object] | None = None) -> onnx.ModelProto:
    """inputs (N, 10·window) float32 → rotations (N, 32) float32, 8 unit quaternions (x, y, z, w)."""
    nodes, inits, h = mlp_nodes(net, INPUT_NAME)
    inits += [numpy_helper.from_array(np.array([-1, len(TARGET_JOINTS), 4], np.int64), "shape_q"),
              numpy_helper.from_array(np.array([-1, N_OUTPUTS], np.int64), "shape_flat"),
              numpy_helper.from_array(np.array([-1], np.int64), "axis_last"),
              numpy_helper.from_array(np.array(1e-9, np.float32), "eps")]
    nodes += [
        helper.make_node("Reshape", [h, "shape_q"], ["q"]),
        helper.make_node("Mul", ["q", "q"], ["q2"]),
        helper.make_node("ReduceSum", ["q2", "axis_last"], ["n2"], keepdims=1),
        helper.make_node("Sqrt", ["n2"], ["n"]),
        helper.make_node("Max", ["n", "eps"], ["nsafe"]),
        helper.make_node("Div", ["q", "nsafe"], ["qn"]),
        helper.make_node("Reshape", ["qn", "shape_flat"], [OUTPUT_NAME]),
    ]
    return checked_model(nodes, inits, "virtooair_ik_upper", int(net.W[0].shape[0]), (OUTPUT_NAME, N_OUTPUTS),
                         "virtooair.training.export",
                         {"joints": ",".join(TARGET_JOINTS), "layout": "xyzw", **(metadata or {})})


def checked_model(nodes: list, inits: list, graph_name: str, n_inputs: int, output: tuple[str, int],
                  producer: str, meta: dict[str, object]) -> onnx.ModelProto:
    """The opset-``OPSET`` model of a graph from ``INPUT_NAME`` (batch, n_inputs) float32 to
    ``output`` = (name, width) float32, with ``meta`` as its metadata (non-strings as JSON),
    checked by the ONNX checker."""
    out_name, n_outputs = output
    graph = helper.make_graph(
        nodes, graph_name,
        [helper.make_tensor_value_info(INPUT_NAME, TensorProto.FLOAT, ["batch", n_inputs])],
        [helper.make_tensor_value_info(out_name, TensorProto.FLOAT, ["batch", n_outputs])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name=producer)
    model.ir_version = 8
    for k, v in sorted(meta.items()):
        p = model.metadata_props.add()
        p.key, p.value = k, v if isinstance(v, str) else json.dumps(v)
    onnx.checker.check_model(model)
    return model


def write(model: onnx.ModelProto, path: Path) -> Path:
    """Write ``model`` to ``path``, making its folder; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(model.SerializeToString())
    return path


def save(net: network.MLP, path: Path, metadata: dict[str, object] | None = None) -> Path:
    return write(to_onnx(net, metadata), path)


def max_difference(net: network.MLP, path: Path, x: np.ndarray) -> float:
    """Largest |onnxruntime − numpy| over the normalised outputs for inputs x, both in
    float32 (the graph's precision: what is left is summation order; a float64 reference
    would mostly measure float32 rounding, which grows with the layer width)."""
    from ..upper_body.onnx_model import IKModel
    model = IKModel(path, warmup=0)
    ort_out = model.run(np.asarray(x, np.float32))
    ref = network.normalise(network.forward(net, np.asarray(x, np.float32), dtype=np.float32))
    return float(np.max(np.abs(ort_out - ref.reshape(ref.shape[0], -1))))
