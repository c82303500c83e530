"""onnxruntime wrapper for the learned lower body: one intra-op thread, warmed up,
clear errors (``LowerBodyModelError``) for a missing or foreign file."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import features as F


class LowerBodyModelError(RuntimeError):
    """The model file is missing, unreadable, or not a lower-body model of this layout."""


class LowerBodyModel:
    def __init__(self, path: str | Path, warmup: int = 20, threads: int = 1) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise LowerBodyModelError(f"lower-body model {self.path} not found (expected models/lower_body.onnx; "
                                      "re-create it with `virtooair train legs`)")
        try:
            import onnxruntime as ort
        except ImportError as e:                      # pragma: no cover - run-time dep
            raise LowerBodyModelError(f"onnxruntime is not installed: {e}") from e
        so = ort.SessionOptions()
        so.intra_op_num_threads = threads
        so.inter_op_num_threads = 1
        so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        try:
            self._sess = ort.InferenceSession(str(self.path), so, providers=["CPUExecutionProvider"])
        except Exception as e:                        # ORT raises its own exception types
            raise LowerBodyModelError(f"lower-body model {self.path} cannot be loaded: {e}") from e
        ins, outs = self._sess.get_inputs(), self._sess.get_outputs()
        self.metadata: dict[str, str] = dict(self._sess.get_modelmeta().custom_metadata_map)
        if len(ins) != 1 or ins[0].shape[-1] != F.N_INPUTS or len(outs) != 1 or outs[0].shape[-1] != F.N_OUTPUTS:
            raise LowerBodyModelError(
                f"lower-body model {self.path} has inputs {[(i.name, i.shape) for i in ins]} and outputs "
                f"{[(o.name, o.shape) for o in outs]}; expected (N, {F.N_INPUTS}) → (N, {F.N_OUTPUTS})")
        if self.metadata.get("layout") != F.LAYOUT:
            raise LowerBodyModelError(f"lower-body model {self.path}: feature layout "
                                      f"{self.metadata.get('layout')!r}, expected {F.LAYOUT!r}")
        self._in, self._out = ins[0].name, outs[0].name
        self.variant = self.metadata.get("variant", "unknown").strip('"')
        x = np.zeros((1, F.N_INPUTS), np.float32)
        for _ in range(warmup):
            self._sess.run([self._out], {self._in: x})

    def run(self, x: np.ndarray) -> np.ndarray:
        """(N, N_INPUTS) float32 → (N, N_OUTPUTS) float32, quaternions already unit length."""
        return self._sess.run([self._out], {self._in: np.asarray(x, np.float32)})[0]
