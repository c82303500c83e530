"""onnxruntime wrapper for the IK model: one intra-op thread, warmed up, clear errors.

Usage (live stage)::

    model = IKModel("models/ik_upper.onnx")          # raises IKModelError if unusable
    x, h = model.build_inputs(hmd_pos, hmd_rot, ctrl_pos, ctrl_rot, span)   # features.build_inputs
    q = model.predict(x)                              # (8, 4) unit quaternions
    # window models (model.window > 1): feed features.InputHistory(model.window,
    # model.window_dt_s).push(t_ns, x) instead of x
    spine3_world = features.spine3_to_world(q[0], h)  # q[1:] are SMPL local rotations

Run-time dependencies: onnxruntime and numpy only.
"""
from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import cast

import numpy as np

from ..onnx_session import open_session
from . import swivel as sw
from .features import (
    INPUT_FRAMES,
    INPUT_SETS,
    N_HAND_INPUTS,
    N_INPUTS,
    N_OUTPUTS,
    TARGET_JOINTS,
    InputFrame,
    build_inputs,
)


class IKModelError(RuntimeError):
    """The model file is missing, unreadable, or not an IK model of this layout."""


def _swivel(path: Path, text: str | None) -> dict[str, sw.Weights] | None:
    """The arms' swivel weights fitted with this network (``training.swivel``; metadata key
    ``arm_swivel``), or None when it carries none (the solver then takes the hand vote)."""
    if text is None:
        return None
    try:
        d = json.loads(text)
        if tuple(d["features"]) != sw.FEATURES:
            raise ValueError(f"features {d['features']} are not {list(sw.FEATURES)}")
        out = {side: tuple(float(v) for v in d[side]) for side in ("left", "right")}
    except (ValueError, KeyError, TypeError) as e:
        raise IKModelError(f"IK model {path}: bad arm_swivel metadata: {e}") from e
    for side, w in out.items():
        if len(w) != sw.N_WEIGHTS or not all(np.isfinite(w)):
            raise IKModelError(f"IK model {path}: arm_swivel {side} needs {sw.N_WEIGHTS} finite weights")
    return out


class IKModel:
    def __init__(self, path: str | Path, warmup: int = 20, threads: int = 1) -> None:
        self.path = Path(path)
        session = open_session(self.path, "IK model", IKModelError,
                               "expected models/ik_upper.onnx; re-create it with `make train`", threads)
        self._sess = session.sess
        self.session = session
        meta = session.metadata
        self.metadata: dict[str, str] = meta
        try:
            # Temporal models: window frames of N_INPUTS side by side (features.InputHistory).
            self.window = int(meta.get("window", "1"))
            self.window_dt_s = float(meta.get("window_dt_s", "0"))
        except ValueError as e:
            raise IKModelError(f"IK model {self.path}: bad window metadata: {e}") from e
        inputs = meta.get("inputs", "paper").strip('"')
        if inputs not in INPUT_SETS:
            raise IKModelError(f"IK model {self.path}: unknown inputs {inputs!r} (known: {', '.join(INPUT_SETS)})")
        self.hands = inputs == "hands"         # the controllers' rotations too (build_inputs(ctrl_rot=))
        if self.hands and self.window > 1:
            raise IKModelError(f"IK model {self.path}: window models take the paper's inputs only")
        self.n_inputs = (N_INPUTS + N_HAND_INPUTS * self.hands) * self.window
        if session.n_in != self.n_inputs or session.n_out != N_OUTPUTS:
            raise IKModelError(f"IK model {self.path} has {session.describe()}; expected (N, {self.n_inputs}) → "
                               f"(N, {N_OUTPUTS})")
        self._in, self._out = session.input, session.output
        frame = meta.get("input_frame", "world")
        frame = json.loads(frame) if frame.startswith('"') else frame
        if frame not in INPUT_FRAMES:
            raise IKModelError(f"IK model {self.path}: unknown input_frame {frame!r}")
        self.input_frame = cast(InputFrame, frame)   # checked against INPUT_FRAMES above
        joints = meta.get("joints", ",".join(TARGET_JOINTS)).split(",")
        if tuple(joints) != TARGET_JOINTS:
            raise IKModelError(f"IK model {self.path}: outputs joints {joints}, expected {TARGET_JOINTS}")
        self.variant = meta.get("variant", "unknown").strip('"')
        self.swivel = _swivel(self.path, meta.get("arm_swivel"))
        x = np.zeros((1, self.n_inputs), np.float32)
        x[0, 3:N_INPUTS * self.window:N_INPUTS] = 1.0
        for _ in range(warmup):
            self._sess.run([self._out], {self._in: x})

    def build_inputs(self, hmd_pos: np.ndarray, hmd_rot: np.ndarray, ctrl_pos: np.ndarray, ctrl_rot: np.ndarray,
                     span: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``features.build_inputs`` for this network (its input frame; the hands' rotations if it
        takes them): ``ctrl_pos`` (..., 2, 3), ``ctrl_rot`` (..., 2, 4), left then right."""
        ctrl_pos = np.asarray(ctrl_pos)
        return build_inputs(hmd_pos, hmd_rot, ctrl_pos[..., 0, :], ctrl_pos[..., 1, :], span, self.input_frame,
                            ctrl_rot if self.hands else None)

    def run(self, x: np.ndarray) -> np.ndarray:
        """Raw ONNX call: (N, n_inputs) float32 → (N, 32) float32 (already normalised)."""
        return self._sess.run([self._out], {self._in: x})[0]

    def bound(self, x: np.ndarray, y: np.ndarray) -> Callable[[], None]:
        """``run`` from the buffer ``x`` (n_inputs float32) into ``y`` (32 float32), in
        place, for one row (``Session.bind``): the compiled solver's call."""
        return self.session.bind(x, y)

    def predict(self, x: np.ndarray) -> np.ndarray:
        """(n_inputs,) → (8, 4) or (N, n_inputs) → (N, 8, 4) unit quaternions in TARGET_JOINTS order
        (n_inputs = 10 · window; 10 for frame-by-frame models, 22 for those with the hands).

        Non-finite inputs raise ValueError (the caller holds its last good pose).
        """
        x = np.asarray(x, dtype=np.float32)
        single = x.ndim == 1
        x2 = x.reshape(1, -1) if single else x
        if x2.shape[-1] != self.n_inputs:
            raise ValueError(f"IK inputs must have {self.n_inputs} values, got shape {x.shape}")
        if not np.all(np.isfinite(x2)):
            raise ValueError("IK inputs contain NaN/inf")
        y = self.run(np.ascontiguousarray(x2)).reshape(x2.shape[0], len(TARGET_JOINTS), 4)
        return y[0] if single else y
