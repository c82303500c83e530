"""onnxruntime wrapper for the learned lower body: one intra-op thread, warmed up,
clear errors (``LowerBodyModelError``) for a missing or foreign file."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..onnx_session import open_session
from . import features as F


class LowerBodyModelError(RuntimeError):
    """The model file is missing, unreadable, or not a lower-body model of this layout."""


class LowerBodyModel:
    def __init__(self, path: str | Path, warmup: int = 20, threads: int = 1) -> None:
        self.path = Path(path)
        session = open_session(self.path, "lower-body model", LowerBodyModelError,
                               "expected models/lower_body.onnx; re-create it with `virtooair train legs`", threads)
        self._sess = session.sess
        self.session = session
        self.metadata: dict[str, str] = session.metadata
        if session.n_in != F.N_INPUTS or session.n_out != F.N_OUTPUTS:
            raise LowerBodyModelError(f"lower-body model {self.path} has {session.describe()}; "
                                      f"expected (N, {F.N_INPUTS}) → (N, {F.N_OUTPUTS})")
        if self.metadata.get("layout") != F.LAYOUT:
            raise LowerBodyModelError(f"lower-body model {self.path}: feature layout "
                                      f"{self.metadata.get('layout')!r}, expected {F.LAYOUT!r}")
        self._in, self._out = session.input, session.output
        self.variant = self.metadata.get("variant", "unknown").strip('"')
        x = np.zeros((1, F.N_INPUTS), np.float32)
        for _ in range(warmup):
            self._sess.run([self._out], {self._in: x})

    def bound(self, x: np.ndarray, y: np.ndarray) -> Callable[[], None]:
        """``run`` from the buffer ``x`` (N_INPUTS float32) into ``y`` (N_OUTPUTS float32),
        in place, for one row (``Session.bind``): the compiled fusion's call."""
        return self.session.bind(x, y)

    def run(self, x: np.ndarray) -> np.ndarray:
        """(N, N_INPUTS) float32 → (N, N_OUTPUTS) float32, quaternions already unit length."""
        return self._sess.run([self._out], {self._in: np.asarray(x, np.float32)})[0]
