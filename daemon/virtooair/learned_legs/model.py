"""onnxruntime wrapper for the learned lower body: one intra-op thread, warmed up,
clear errors (``LowerBodyModelError``) for a missing or foreign file.  A *stateful* model (the
recurrent lower body, ``training.learned_legs_gru``) takes its state beside the inputs and returns
the next one (``step``); the caller keeps the state (``fusion.learned_legs``)."""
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
                               "expected models/lower_body.onnx; re-create it with `virtooair train legs`", threads,
                               stateful_ok=True)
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
        self.state_size = session.state_size
        """> 0: a stateful model (its state (1, state_size) float32; zeros = a motion's start)."""
        x = np.zeros((1, F.N_INPUTS), np.float32)
        h = self.initial_state()
        for _ in range(warmup):
            if self.state_size:
                self.session.step(x, h)
            else:
                self._sess.run([self._out], {self._in: x})

    @property
    def stateful(self) -> bool:
        return self.state_size > 0

    def initial_state(self) -> np.ndarray:
        """The state a motion starts from (zeros; (1, 0) for a stateless model)."""
        return np.zeros((1, self.state_size), np.float32)

    def bound(self, x: np.ndarray, y: np.ndarray, state: np.ndarray | None = None,
              state_out: np.ndarray | None = None) -> Callable[[], None]:
        """``run`` (or ``step`` from ``state`` into ``state_out``) from the buffer ``x`` (N_INPUTS
        float32) into ``y`` (N_OUTPUTS float32), in place, for one row (``Session.bind``): the
        compiled fusion's call."""
        if self.stateful and (state is None or state_out is None):
            raise LowerBodyModelError(f"lower-body model {self.path} is stateful: bind its state buffers too")
        return self.session.bind(x, y, state, state_out)

    def step(self, x: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One sample (1, N_INPUTS) and the state → (outputs (1, N_OUTPUTS), the next state); a
        stateless model ignores the state and returns it."""
        if not self.stateful:
            return self.run(x), state
        y, h = self.session.step(np.asarray(x, np.float32), np.asarray(state, np.float32))
        return y, h

    def run(self, x: np.ndarray) -> np.ndarray:
        """(N, N_INPUTS) float32 → (N, N_OUTPUTS) float32, quaternions already unit length.  A
        stateful model runs the rows as one sequence from a motion's start."""
        if self.stateful:
            h = self.initial_state()
            out = []
            for row in np.asarray(x, np.float32):
                y, h = self.session.step(row[None], h)
                out.append(y[0])
            return np.array(out, np.float32).reshape(-1, F.N_OUTPUTS)
        return self._sess.run([self._out], {self._in: np.asarray(x, np.float32)})[0]
