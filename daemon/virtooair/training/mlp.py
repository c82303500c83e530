"""A trained MLP's weights as numpy — what export writes and what the ensemble combines.

The trainer (``training.fit`` on ``training.models.mlp``) works on JAX pytrees; a finished
network comes back here as float32 numpy arrays so that export, checks and the ensemble's
weight surgery need no framework.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .jaxenv import jnp
from .models import mlp as mlp_apply
from .models import normalise_quats

_EPS = 1e-9


@dataclass
class MLP:
    """Weights ``W[k]`` (in, out) and biases ``b[k]`` (float32); ReLU between layers."""

    W: list[np.ndarray]
    b: list[np.ndarray]
    meta: dict = field(default_factory=dict)

    @staticmethod
    def from_params(params: list[dict], meta: dict | None = None) -> MLP:
        return MLP([np.asarray(p["W"], np.float32) for p in params], [np.asarray(p["b"], np.float32) for p in params],
                   dict(meta or {}))

    def params(self) -> list[dict]:
        """The JAX pytree of these weights (``training.models.mlp``'s parameters)."""
        return [{"W": jnp.asarray(w, jnp.float32), "b": jnp.asarray(b, jnp.float32)}
                for w, b in zip(self.W, self.b, strict=True)]

    @property
    def hidden(self) -> tuple[int, ...]:
        return tuple(w.shape[1] for w in self.W[:-1])

    def n_params(self) -> int:
        return int(sum(w.size + b.size for w, b in zip(self.W, self.b, strict=True)))

    def copy(self) -> MLP:
        return MLP([w.copy() for w in self.W], [b.copy() for b in self.b], dict(self.meta))


def forward(net: MLP, x: np.ndarray) -> np.ndarray:
    """Raw outputs (N, n_out) in float32, computed by JAX (the trainer's own forward pass)."""
    return np.asarray(mlp_apply(net.params(), jnp.asarray(np.asarray(x, np.float32))))


def predict_quats(net: MLP, x: np.ndarray) -> np.ndarray:
    """(N, k, 4) unit quaternions of a rotation model's raw outputs (as its ONNX graph)."""
    return np.asarray(normalise_quats(jnp.asarray(forward(net, x))))


def combine(nets: list[MLP], x_ref: np.ndarray) -> MLP:
    """One MLP computing the mean of ``nets``' outputs (an ensemble as a single graph).

    Hidden layers side by side (the first concatenated, the rest block-diagonal), the
    output layer stacked and averaged.  Each member's raw quaternions are first scaled to
    unit mean length on ``x_ref`` so that no member dominates the average by its output
    scale (the loss only sees directions, so the scales drift freely in training).
    """
    if len(nets) == 1:
        return nets[0].copy()
    depth = len(nets[0].W)
    if any(len(n.W) != depth or n.W[0].shape[0] != nets[0].W[0].shape[0] for n in nets):
        raise ValueError("ensemble members must have the same depth and inputs")
    W: list[np.ndarray] = [np.concatenate([n.W[0] for n in nets], axis=1)]
    b: list[np.ndarray] = [np.concatenate([n.b[0] for n in nets])]
    for k in range(1, depth - 1):
        rows = sum(n.W[k].shape[0] for n in nets)
        cols = sum(n.W[k].shape[1] for n in nets)
        blk = np.zeros((rows, cols), np.float32)
        r = c = 0
        for n in nets:
            h, w = n.W[k].shape
            blk[r:r + h, c:c + w] = n.W[k]
            r, c = r + h, c + w
        W.append(blk)
        b.append(np.concatenate([n.b[k] for n in nets]))
    outs_W, out_b = [], np.zeros(nets[0].b[-1].shape, np.float64)
    for n in nets:
        raw = forward(n, x_ref).astype(np.float64).reshape(x_ref.shape[0], -1, 4)
        scale = 1.0 / np.maximum(np.linalg.norm(raw, axis=-1).mean(axis=0), _EPS)     # per quaternion
        s = np.repeat(scale, 4) / len(nets)
        outs_W.append(n.W[-1].astype(np.float64) * s)
        out_b = out_b + n.b[-1].astype(np.float64) * s
    W.append(np.concatenate(outs_W, axis=0).astype(np.float32))
    b.append(out_b.astype(np.float32))
    return MLP(W, b, dict(nets[0].meta, members=len(nets)))
