"""Export trained networks to ONNX (opset 17), built with ``onnx.helper`` from the trained
parameters, and check onnxruntime against the trainer's own (JAX) forward pass.

* ``to_onnx``: the IK MLP with the per-quaternion normalisation in the graph;
* ``mlp_nodes``: the Gemm/Relu layers any MLP graph starts with;
* ``gru_step_model``: one step of a GRU model (inputs + state in, outputs + state out),
  so the 90 Hz path runs one onnxruntime call per sample with no window to rebuild.
"""
from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from ..upper_body.features import N_OUTPUTS, TARGET_JOINTS
from .mlp import MLP, predict_quats

OPSET = 17
INPUT_NAME = "inputs"
OUTPUT_NAME = "rotations"


def mlp_nodes(net: MLP, input_name: str, prefix: str = "") -> tuple[list, list, str]:
    """(nodes, initialisers, name of the raw output) of the MLP's Gemm/Relu layers."""
    nodes, inits = [], []
    h = input_name
    for k, (w, b) in enumerate(zip(net.W, net.b, strict=True)):
        inits += [numpy_helper.from_array(w.astype(np.float32), f"{prefix}W{k}"),
                  numpy_helper.from_array(b.astype(np.float32), f"{prefix}b{k}")]
        nodes.append(helper.make_node("Gemm", [h, f"{prefix}W{k}", f"{prefix}b{k}"], [f"{prefix}z{k}"]))
        h = f"{prefix}z{k}"
        if k < len(net.W) - 1:
            nodes.append(helper.make_node("Relu", [h], [f"{prefix}a{k}"]))
            h = f"{prefix}a{k}"
    return nodes, inits, h


def to_onnx(net: MLP, metadata: dict[str, object] | None = None) -> onnx.ModelProto:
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


def save(net: MLP, path: Path, metadata: dict[str, object] | None = None) -> Path:
    return write(to_onnx(net, metadata), path)


def raw_outputs(path: Path, x: np.ndarray, raw_name: str) -> tuple[np.ndarray, np.ndarray]:
    """(the graph's output, its intermediate tensor ``raw_name``) for inputs x: the model
    file with that tensor added as a second output, run by onnxruntime."""
    import onnxruntime as ort
    model = onnx.load(str(path))
    model.graph.output.append(helper.make_tensor_value_info(raw_name, TensorProto.FLOAT, None))
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    sess = ort.InferenceSession(model.SerializeToString(), so, providers=["CPUExecutionProvider"])
    out, raw = sess.run(None, {INPUT_NAME: np.asarray(x, np.float32)})
    return np.asarray(out), np.asarray(raw)


def compare(ort_out: np.ndarray, ort_raw: np.ndarray, ref_out: np.ndarray, ref_raw: np.ndarray,
            n_quats: int) -> float:
    """Largest difference between onnxruntime and the trainer, in the raw outputs' units.

    Normalising a raw 4-vector of length r divides float32 rounding by r (validation inputs
    reach r = 0.01, i.e. ×90), so the normalised quaternions are compared after scaling each
    back by min(1, r): an exporter bug shows at full size, rounding does not."""
    nq = 4 * n_quats
    r = np.linalg.norm(np.asarray(ref_raw, np.float64)[:, :nq].reshape(-1, n_quats, 4), axis=-1)
    dq = np.abs(ort_out[:, :nq] - ref_out[:, :nq]).reshape(-1, n_quats, 4) * np.minimum(1.0, r)[..., None]
    rest = np.abs(ort_out[:, nq:] - ref_out[:, nq:])
    return float(max(np.max(np.abs(ort_raw - ref_raw)), np.max(dq), np.max(rest) if rest.size else 0.0))


def max_difference(net: MLP, path: Path, x: np.ndarray) -> float:
    """|onnxruntime − JAX| of an IK model on inputs x, both float32 (``compare``)."""
    out, raw = raw_outputs(path, x, f"z{len(net.W) - 1}")
    ref = predict_quats(net, x)
    from .mlp import forward
    return compare(out, raw, ref.reshape(ref.shape[0], -1), forward(net, x), len(TARGET_JOINTS))


# --- stateful models: one step --------------------------------------------------------------

STATE_IN = "state"
STATE_OUT = "state_out"


def quat_head_nodes(raw: str, n_quats: int, n_rest: int, out_name: str, prefix: str = "head_") -> tuple[list, list]:
    """Nodes turning ``raw`` (batch, 4·n_quats + n_rest) into ``out_name``: the first
    n_quats 4-vectors normalised to unit quaternions, the rest passed through."""
    nq = 4 * n_quats
    inits = [numpy_helper.from_array(np.array([0], np.int64), f"{prefix}s0"),
             numpy_helper.from_array(np.array([nq], np.int64), f"{prefix}s1"),
             numpy_helper.from_array(np.array([1], np.int64), f"{prefix}axis1"),
             numpy_helper.from_array(np.array([-1, n_quats, 4], np.int64), f"{prefix}shape_q"),
             numpy_helper.from_array(np.array([-1, nq], np.int64), f"{prefix}shape_flat"),
             numpy_helper.from_array(np.array([-1], np.int64), f"{prefix}axis_last"),
             numpy_helper.from_array(np.array(1e-9, np.float32), f"{prefix}eps")]
    p = prefix
    nodes = [helper.make_node("Slice", [raw, f"{p}s0", f"{p}s1", f"{p}axis1"], [f"{p}qraw"]),
             helper.make_node("Reshape", [f"{p}qraw", f"{p}shape_q"], [f"{p}q"]),
             helper.make_node("Mul", [f"{p}q", f"{p}q"], [f"{p}q2"]),
             helper.make_node("ReduceSum", [f"{p}q2", f"{p}axis_last"], [f"{p}n2"], keepdims=1),
             helper.make_node("Sqrt", [f"{p}n2"], [f"{p}n"]),
             helper.make_node("Max", [f"{p}n", f"{p}eps"], [f"{p}nsafe"]),
             helper.make_node("Div", [f"{p}q", f"{p}nsafe"], [f"{p}qn"]),
             helper.make_node("Reshape", [f"{p}qn", f"{p}shape_flat"], [f"{p}qflat"])]
    if n_rest:
        inits.append(numpy_helper.from_array(np.array([nq + n_rest], np.int64), f"{p}s2"))
        nodes += [helper.make_node("Slice", [raw, f"{p}s1", f"{p}s2", f"{p}axis1"], [f"{p}rest"]),
                  helper.make_node("Concat", [f"{p}qflat", f"{p}rest"], [out_name], axis=1)]
    else:
        nodes.append(helper.make_node("Identity", [f"{p}qflat"], [out_name]))
    return nodes, inits


def gru_step_model(params: dict, n_quats: int, graph_name: str, meta: dict[str, object] | None = None,
                   output: str = "outputs",
                   head_nodes: Callable[[str, str], tuple[list, list]] | None = None) -> onnx.ModelProto:
    """One step of ``models.gru_step``: ``inputs`` (batch, n_in) and ``state`` (batch, H)
    → ``output`` (batch, n_out; the first ``n_quats`` quaternions normalised) and
    ``state_out`` (batch, H).  Zero state = the start of a sequence.  ``head_nodes(raw,
    output)``: the nodes (and initialisers) from the head MLP's raw outputs to ``output``
    (default: ``quat_head_nodes``; a model with another head, e.g. a residual one, gives its own)."""
    p = {k: np.asarray(v, np.float32) for k, v in params.items() if k != "head"}
    n_in, h3 = p["Wx"].shape
    hid = h3 // 3
    inits = [numpy_helper.from_array(p["Wx"], "Wx"), numpy_helper.from_array(p["bx"], "bx"),
             numpy_helper.from_array(p["Wh"], "Wh"), numpy_helper.from_array(p["bh"], "bh"),
             numpy_helper.from_array(np.array([1], np.int64), "g_axis")]
    for k, (a, b) in enumerate(((0, hid), (hid, 2 * hid), (2 * hid, 3 * hid))):
        inits += [numpy_helper.from_array(np.array([a], np.int64), f"g_lo{k}"),
                  numpy_helper.from_array(np.array([b], np.int64), f"g_hi{k}")]
    nodes = [helper.make_node("Gemm", [INPUT_NAME, "Wx", "bx"], ["gx"]),
             helper.make_node("Gemm", [STATE_IN, "Wh", "bh"], ["gh"])]
    for src in ("gx", "gh"):
        for k in range(3):
            nodes.append(helper.make_node("Slice", [src, f"g_lo{k}", f"g_hi{k}", "g_axis"], [f"{src}{k}"]))
    nodes += [helper.make_node("Add", ["gx0", "gh0"], ["r_pre"]), helper.make_node("Sigmoid", ["r_pre"], ["r"]),
              helper.make_node("Add", ["gx1", "gh1"], ["z_pre"]), helper.make_node("Sigmoid", ["z_pre"], ["z"]),
              helper.make_node("Mul", ["r", "gh2"], ["rgh"]), helper.make_node("Add", ["gx2", "rgh"], ["n_pre"]),
              helper.make_node("Tanh", ["n_pre"], ["n"]),
              # (1 − z)·n + z·h written as n + z·(h − n): one node fewer, same value to rounding
              helper.make_node("Sub", [STATE_IN, "n"], ["h_n"]), helper.make_node("Mul", ["z", "h_n"], ["zh"]),
              helper.make_node("Add", ["n", "zh"], [STATE_OUT])]
    head = MLP.from_params(params["head"])
    hn, hi, raw = mlp_nodes(head, STATE_OUT, prefix="head")
    nodes += hn
    inits += hi
    n_out = int(head.W[-1].shape[1])
    qn, qi = quat_head_nodes(raw, n_quats, n_out - 4 * n_quats, output) if head_nodes is None \
        else head_nodes(raw, output)
    nodes += qn
    inits += qi
    return _step_model(nodes, inits, graph_name, (n_in, hid, n_out), output,
                       {"stateful": "gru", "state_size": hid, **(meta or {})})


def _step_model(nodes: list, inits: list, graph_name: str, widths: tuple[int, int, int], output: str,
                meta: dict[str, object]) -> onnx.ModelProto:
    """The checked opset-``OPSET`` one-step graph ``INPUT_NAME`` + ``STATE_IN`` → ``output`` +
    ``STATE_OUT`` (``widths`` = inputs, state, outputs), ``meta`` as its metadata (non-strings as JSON)."""
    n_in, hid, n_out = widths
    graph = helper.make_graph(
        nodes, graph_name,
        [helper.make_tensor_value_info(INPUT_NAME, TensorProto.FLOAT, ["batch", n_in]),
         helper.make_tensor_value_info(STATE_IN, TensorProto.FLOAT, ["batch", hid])],
        [helper.make_tensor_value_info(output, TensorProto.FLOAT, ["batch", n_out]),
         helper.make_tensor_value_info(STATE_OUT, TensorProto.FLOAT, ["batch", hid])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name="virtooair.training.export")
    model.ir_version = 8
    for key, val in sorted(meta.items()):
        prop = model.metadata_props.add()
        prop.key, prop.value = key, val if isinstance(val, str) else json.dumps(val)
    onnx.checker.check_model(model)
    return model


def gru_step_difference(params: dict, n_quats: int, path: Path, xs: np.ndarray) -> float:
    """Largest |onnxruntime − JAX| over a sequence xs (T, B, n_in) run step by step through
    the exported graph (its state fed back) and by ``models.gru_scan``."""
    import onnxruntime as ort

    from .jaxenv import jnp
    from .models import gru_scan, normalise_quats
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    hid = int(np.asarray(params["Wh"]).shape[0])
    h = np.zeros((xs.shape[1], hid), np.float32)
    outs = []
    for t in range(xs.shape[0]):
        y, h = sess.run(None, {INPUT_NAME: np.asarray(xs[t], np.float32), STATE_IN: h})
        outs.append(y)
    ys_j, _ = gru_scan(params, jnp.asarray(xs, jnp.float32), jnp.zeros((xs.shape[1], hid), jnp.float32))
    ys = np.asarray(ys_j)
    nq = 4 * n_quats
    ref = np.concatenate((np.asarray(normalise_quats(jnp.asarray(ys[..., :nq]))).reshape(ys.shape[:-1] + (nq,)),
                          ys[..., nq:]), axis=-1)
    return float(np.max(np.abs(np.stack(outs) - ref)))


def stateful_ensemble(members: list[onnx.ModelProto], n_quats: int, graph_name: str,
                      meta: dict[str, object] | None = None, output: str = "outputs") -> onnx.ModelProto:
    """One step graph that runs every member of ``members`` (``gru_step_model``s with the same
    inputs and output layout: ``n_quats`` unit quaternions, then plain numbers) side by side:
    the ensemble's state is the members' states one after the other (zeros = a motion's start
    for each), its output the members' mean — each quaternion turned into the first member's
    hemisphere before the sum (q and −q are one rotation), then renormalised; the rest
    (heights, probabilities) averaged.  Why in the graph: the fusion keeps one state and makes
    one onnxruntime call per sample, whatever the model holds."""
    if len(members) < 2:
        raise ValueError("an ensemble needs two members or more")
    from onnx import compose
    sizes, n_in, n_out = [], None, None
    for m in members:
        ins = {i.name: [d.dim_value for d in i.type.tensor_type.shape.dim] for i in m.graph.input}
        outs = {o.name: [d.dim_value for d in o.type.tensor_type.shape.dim] for o in m.graph.output}
        if set(ins) != {INPUT_NAME, STATE_IN} or set(outs) != {output, STATE_OUT}:
            raise ValueError(f"an ensemble member must be a one-step graph ({INPUT_NAME}, {STATE_IN} → "
                             f"{output}, {STATE_OUT}); got {sorted(ins)} → {sorted(outs)}")
        if (n_in or ins[INPUT_NAME][1]) != ins[INPUT_NAME][1] or (n_out or outs[output][1]) != outs[output][1]:
            raise ValueError("the ensemble's members differ in their input or output width")
        n_in, n_out = ins[INPUT_NAME][1], outs[output][1]
        sizes.append(ins[STATE_IN][1])
    assert n_in is not None and n_out is not None
    nq, n_rest = 4 * n_quats, n_out - 4 * n_quats
    k = len(members)
    p = "ens_"
    inits = [numpy_helper.from_array(np.array([1], np.int64), f"{p}axis1"),
             numpy_helper.from_array(np.array([-1], np.int64), f"{p}axis_last"),
             numpy_helper.from_array(np.array([0], np.int64), f"{p}q_lo"),
             numpy_helper.from_array(np.array([nq], np.int64), f"{p}q_hi"),
             numpy_helper.from_array(np.array([n_out], np.int64), f"{p}rest_hi"),
             numpy_helper.from_array(np.array([-1, n_quats, 4], np.int64), f"{p}shape_q"),
             numpy_helper.from_array(np.array([-1, nq], np.int64), f"{p}shape_flat"),
             numpy_helper.from_array(np.array(0.0, np.float32), f"{p}zero"),
             numpy_helper.from_array(np.array(1.0, np.float32), f"{p}one"),
             numpy_helper.from_array(np.array(-1.0, np.float32), f"{p}minus_one"),
             numpy_helper.from_array(np.array(1.0 / k, np.float32), f"{p}inv_k")]
    nodes: list = []
    lo = 0
    for i, (m, size) in enumerate(zip(members, sizes, strict=True)):
        g = compose.add_prefix_graph(m.graph, f"m{i}_")
        inits += list(g.initializer)
        inits += [numpy_helper.from_array(np.array([lo], np.int64), f"{p}state_lo{i}"),
                  numpy_helper.from_array(np.array([lo + size], np.int64), f"{p}state_hi{i}")]
        nodes += [helper.make_node("Identity", [INPUT_NAME], [f"m{i}_{INPUT_NAME}"]),
                  helper.make_node("Slice", [STATE_IN, f"{p}state_lo{i}", f"{p}state_hi{i}", f"{p}axis1"],
                                   [f"m{i}_{STATE_IN}"])]
        nodes += list(g.node)
        y = f"m{i}_{output}"
        nodes += [helper.make_node("Slice", [y, f"{p}q_lo", f"{p}q_hi", f"{p}axis1"], [f"{p}qraw{i}"]),
                  helper.make_node("Reshape", [f"{p}qraw{i}", f"{p}shape_q"], [f"{p}q{i}"])]
        if n_rest:
            nodes.append(helper.make_node("Slice", [y, f"{p}q_hi", f"{p}rest_hi", f"{p}axis1"], [f"{p}rest{i}"]))
        if i:
            # the member's quaternion in the first member's hemisphere: × −1 where q0 · qi < 0
            nodes += [helper.make_node("Mul", [f"{p}q0", f"{p}q{i}"], [f"{p}prod{i}"]),
                      helper.make_node("ReduceSum", [f"{p}prod{i}", f"{p}axis_last"], [f"{p}dot{i}"], keepdims=1),
                      helper.make_node("Less", [f"{p}dot{i}", f"{p}zero"], [f"{p}flip{i}"]),
                      helper.make_node("Where", [f"{p}flip{i}", f"{p}minus_one", f"{p}one"], [f"{p}sign{i}"]),
                      helper.make_node("Mul", [f"{p}q{i}", f"{p}sign{i}"], [f"{p}qa{i}"])]
        lo += size
    qs = [f"{p}q0"] + [f"{p}qa{i}" for i in range(1, k)]
    nodes += [helper.make_node("Sum", qs, [f"{p}qsum"]),
              helper.make_node("Reshape", [f"{p}qsum", f"{p}shape_flat"], [f"{p}qsum_flat"])]
    norm_nodes, norm_inits = quat_head_nodes(f"{p}qsum_flat", n_quats, 0, f"{p}qflat", prefix=f"{p}norm_")
    nodes += norm_nodes
    inits += norm_inits
    if n_rest:
        nodes += [helper.make_node("Sum", [f"{p}rest{i}" for i in range(k)], [f"{p}rest_sum"]),
                  helper.make_node("Mul", [f"{p}rest_sum", f"{p}inv_k"], [f"{p}rest_mean"]),
                  helper.make_node("Concat", [f"{p}qflat", f"{p}rest_mean"], [output], axis=1)]
    else:
        nodes.append(helper.make_node("Identity", [f"{p}qflat"], [output]))
    nodes.append(helper.make_node("Concat", [f"m{i}_{STATE_OUT}" for i in range(k)], [STATE_OUT], axis=1))
    hid = sum(sizes)
    base = {q.key: q.value for q in members[0].metadata_props}
    return _step_model(nodes, inits, graph_name, (n_in, hid, n_out), output,
                       {**base, "stateful": "gru", "state_size": hid, "members": k, "member_state_sizes": sizes,
                        **(meta or {})})
