"""Opening a shipped ONNX model for the per-sample path: one intra-op thread (the 90 Hz
stages share two cores with a game), sequential execution, all graph optimisations, CPU,
and errors that say which model and how to get it back."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

STATE_IN, STATE_OUT = "state", "state_out"
"""A stateful model's second input and output (``training.export.gru_step_model``)."""


@dataclass
class Session:
    """An onnxruntime session of a one-input, one-output model, or of a stateful one (its
    state as a second input ``state`` and output ``state_out``)."""
    sess: Any
    input: str
    output: str
    n_in: Any          # last input dimension (int, or a symbolic name)
    n_out: Any         # last output dimension
    metadata: dict[str, str]
    state_size: int = 0   # > 0: a stateful model

    def step(self, x: Any, state: Any) -> tuple[Any, Any]:
        """(outputs, next state) of a stateful model."""
        y, h = self.sess.run([self.output, STATE_OUT], {self.input: x, STATE_IN: state})
        return y, h

    def run(self, x: Any) -> Any:
        return self.sess.run([self.output], {self.input: x})[0]

    def bind(self, x: Any, y: Any, state: Any = None, state_out: Any = None) -> Callable[[], None]:
        """A run of this session reading ``x`` and writing ``y`` in place (onnxruntime's
        IOBinding over the two numpy buffers; each must be C-contiguous float32 of one
        row's size, and stays bound: refill ``x``, call, read ``y``).  It skips the
        per-call numpy conversion of ``run``: for the IK model at 90 Hz (caches cold
        between samples) that is about half of the call.  A stateful model also reads
        ``state`` and writes ``state_out`` (two buffers: the caller copies one to the other)."""
        import numpy as np
        import onnxruntime as ort
        bufs = []
        stateful = state is not None and state_out is not None
        for a in (x, y, *((state, state_out) if stateful else ())):
            if not (isinstance(a, np.ndarray) and a.dtype == np.float32 and a.flags["C_CONTIGUOUS"]):
                raise ValueError("bound buffers must be C-contiguous float32 numpy arrays")
            bufs.append(a.reshape(1, -1))      # a view: ORT reads and writes the caller's memory
        for name, buf, want in (("input", bufs[0], self.n_in), ("output", bufs[1], self.n_out)):
            if isinstance(want, int) and buf.shape[1] != want:     # else ORT fails only at the first run
                raise ValueError(f"bound {name} buffer holds {buf.shape[1]} values; the model wants {want}")
        binding = self.sess.io_binding()
        binding.bind_ortvalue_input(self.input, ort.OrtValue.ortvalue_from_numpy(bufs[0]))
        binding.bind_ortvalue_output(self.output, ort.OrtValue.ortvalue_from_numpy(bufs[1]))
        if stateful:
            binding.bind_ortvalue_input(STATE_IN, ort.OrtValue.ortvalue_from_numpy(bufs[2]))
            binding.bind_ortvalue_output(STATE_OUT, ort.OrtValue.ortvalue_from_numpy(bufs[3]))
        opts = ort.RunOptions()
        # The binding's own C++ entry point: the public ``run_with_iobinding`` wraps it in
        # Python checks for GPU graph capture that cost more than the run itself here.
        raw_sess, raw_binding = getattr(self.sess, "_sess", None), getattr(binding, "_iobinding", None)
        if raw_sess is None or raw_binding is None or not hasattr(raw_sess, "run_with_iobinding"):
            sess = self.sess

            def run() -> None:
                sess.run_with_iobinding(binding, opts)
            return run

        def run_raw() -> None:
            raw_sess.run_with_iobinding(raw_binding, opts)
        return run_raw

    def describe(self) -> str:
        ins, outs = self.sess.get_inputs(), self.sess.get_outputs()
        return f"inputs {[(i.name, i.shape) for i in ins]} and outputs {[(o.name, o.shape) for o in outs]}"


def open_session(path: Path, what: str, error: type[Exception], missing_hint: str, threads: int = 1,
                 stateful_ok: bool = False) -> Session:
    """``what`` names the model in messages ("IK model"); ``error`` is raised for a missing,
    unloadable or not single-input/single-output file (``stateful_ok``: or a stateful one,
    inputs (``inputs``, ``state``) → outputs (``outputs``, ``state_out``))."""
    if not path.is_file():
        raise error(f"{what} {path} not found ({missing_hint})")
    try:
        import onnxruntime as ort
    except ImportError as e:                      # pragma: no cover - run-time dep
        raise error(f"onnxruntime is not installed: {e}") from e
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    try:
        sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    except Exception as e:                        # ORT raises its own exception types
        raise error(f"{what} {path} cannot be loaded: {e}") from e
    ins, outs = sess.get_inputs(), sess.get_outputs()
    s = Session(sess, ins[0].name if ins else "", outs[0].name if outs else "",
                ins[0].shape[-1] if ins else None, outs[0].shape[-1] if outs else None,
                dict(sess.get_modelmeta().custom_metadata_map))
    names = ([i.name for i in ins], [o.name for o in outs])
    if stateful_ok and len(ins) == 2 and len(outs) == 2 and names[0][1] == STATE_IN and names[1][1] == STATE_OUT:
        size = ins[1].shape[-1]
        if not isinstance(size, int) or size <= 0 or outs[1].shape[-1] != size:
            raise error(f"{what} {path} has {s.describe()}; its state must be (batch, H) in and out")
        s.state_size = size
        return s
    if len(ins) != 1 or len(outs) != 1:
        raise error(f"{what} {path} has {s.describe()}; expected one input and one output"
                    + (f" (or a stateful model: a second input {STATE_IN!r} and output {STATE_OUT!r})"
                       if stateful_ok else ""))
    return s
