"""The IK regressor as plain numpy: an MLP with ReLU, linear output and per-quaternion
normalisation, its loss (paper eq. 1) and exact gradients.

Why numpy and not PyTorch: the networks are tiny (≤ 50k weights) and PyPI's torch wheel
pulls gigabytes of CUDA packages (no CPU-only wheel on PyPI), too heavy for CI.  Written
out by hand, training is seeded and bit-reproducible on one machine, ``make test`` runs
the real trainer, and the gradients are checked against finite differences in the tests.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..upper_body.features import N_INPUTS, N_OUTPUTS

_EPS = 1e-9


@dataclass
class MLP:
    """Weights ``W[k]`` (in, out) and biases ``b[k]``; ReLU between layers."""

    W: list[np.ndarray]
    b: list[np.ndarray]
    meta: dict = field(default_factory=dict)

    @property
    def hidden(self) -> tuple[int, ...]:
        return tuple(w.shape[1] for w in self.W[:-1])

    def n_params(self) -> int:
        return int(sum(w.size + b.size for w, b in zip(self.W, self.b, strict=True)))

    def copy(self) -> MLP:
        return MLP([w.copy() for w in self.W], [b.copy() for b in self.b], dict(self.meta))


def init_mlp(hidden: tuple[int, ...], seed: int, n_in: int = N_INPUTS, n_out: int = N_OUTPUTS) -> MLP:
    """He-initialised hidden layers; the output bias points every quaternion at identity
    so training starts from the rest pose, not a random one."""
    rng = np.random.default_rng(seed)
    sizes = (n_in, *hidden, n_out)
    W = [rng.normal(0.0, np.sqrt(2.0 / a), size=(a, b)) for a, b in zip(sizes[:-1], sizes[1:], strict=True)]
    W[-1] *= 0.1
    b = [np.zeros(s) for s in sizes[1:]]
    b[-1][3::4] = 1.0
    return MLP(W, b)


def forward(net: MLP, x: np.ndarray, keep: bool = False, dtype: type = np.float64):
    """Raw outputs (N, 32) (before normalisation); with ``keep`` also the activations.

    ``dtype=np.float32`` computes as the exported graph does (float32 weights and sums)."""
    acts: list[np.ndarray] = [np.asarray(x, dtype=dtype)]
    h = acts[0]
    for k, (w, b) in enumerate(zip(net.W, net.b, strict=True)):
        h = h @ w.astype(dtype, copy=False) + b.astype(dtype, copy=False)
        if k < len(net.W) - 1:
            h = np.maximum(h, 0.0)
        acts.append(h)
    return (h, acts) if keep else h


def normalise(y: np.ndarray) -> np.ndarray:
    """(N, 32) → (N, 8, 4) unit quaternions (as the ONNX graph does)."""
    q = y.reshape(y.shape[0], -1, 4)
    return q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), _EPS)


def predict(net: MLP, x: np.ndarray) -> np.ndarray:
    return normalise(forward(net, x))


def geodesic_loss(y: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-quaternion angle (N, 8) = paper eq. 1, and d(mean angle)/dy (N, 32).

    φ = 2·acos|q·t| written as 4·atan2(|q − s t|, |q + s t|) (s = sign q·t): same value,
    and its gradient stays bounded (|dφ/dq| ≤ 2) where acos' derivative blows up at
    |q·t| → 1, which is exactly where a good model lives.
    """
    n = y.shape[0]
    raw = y.reshape(n, -1, 4)
    norm = np.maximum(np.linalg.norm(raw, axis=-1, keepdims=True), _EPS)
    q = raw / norm
    s = np.where(np.sum(q * target, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    dm = q - s * target
    dp = q + s * target
    a = np.linalg.norm(dm, axis=-1, keepdims=True)
    b = np.linalg.norm(dp, axis=-1, keepdims=True)
    ang = 4.0 * np.arctan2(a, b)
    r2 = a * a + b * b
    # ∂atan2(a,b)/∂a = b/r², ∂/∂b = −a/r²; ∂a/∂q = dm/a (bounded: a/a → the unit direction).
    dq = 4.0 * ((b / r2) * dm / np.maximum(a, _EPS) - (a / r2) * dp / np.maximum(b, _EPS))
    # Through the normalisation: dq/draw = (I − q qᵀ)/|raw|.
    draw = (dq - np.sum(dq * q, axis=-1, keepdims=True) * q) / norm
    grad = draw.reshape(n, -1) / (n * raw.shape[1])
    return ang[..., 0], grad


def backward(net: MLP, acts: list[np.ndarray], grad_out: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    gW: list[np.ndarray] = [np.empty(0)] * len(net.W)
    gb: list[np.ndarray] = [np.empty(0)] * len(net.W)
    g = grad_out
    for k in range(len(net.W) - 1, -1, -1):
        gW[k] = acts[k].T @ g
        gb[k] = g.sum(axis=0)
        if k > 0:
            g = (g @ net.W[k].T) * (acts[k] > 0)
    return gW, gb


class Adam:
    """Adam (β = 0.9, 0.999) with decoupled weight decay on the weight matrices
    (AdamW: per step, times the learning rate)."""

    def __init__(self, net: MLP, b1: float = 0.9, b2: float = 0.999, eps: float = 1e-8) -> None:
        self.b1, self.b2, self.eps = b1, b2, eps
        self.mW = [np.zeros_like(w) for w in net.W]
        self.vW = [np.zeros_like(w) for w in net.W]
        self.mb = [np.zeros_like(b) for b in net.b]
        self.vb = [np.zeros_like(b) for b in net.b]
        self.t = 0

    def step(self, net: MLP, gW: list[np.ndarray], gb: list[np.ndarray], lr: float,
             weight_decay: float = 0.0) -> None:
        self.t += 1
        b1, b2, eps = self.b1, self.b2, self.eps
        c1, c2 = 1 - b1 ** self.t, 1 - b2 ** self.t
        for i in range(len(net.W)):
            for p, gp, m_, v_ in ((net.W[i], gW[i], self.mW[i], self.vW[i]),
                                  (net.b[i], gb[i], self.mb[i], self.vb[i])):
                m_ *= b1
                m_ += (1 - b1) * gp
                v_ *= b2
                v_ += (1 - b2) * gp * gp
                p -= lr * (m_ / c1) / (np.sqrt(v_ / c2) + eps)
                if weight_decay > 0 and p.ndim == 2:
                    p -= lr * weight_decay * p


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
    W: list[np.ndarray] = []
    b: list[np.ndarray] = []
    W.append(np.concatenate([n.W[0] for n in nets], axis=1))
    b.append(np.concatenate([n.b[0] for n in nets]))
    for k in range(1, depth - 1):
        rows = sum(n.W[k].shape[0] for n in nets)
        cols = sum(n.W[k].shape[1] for n in nets)
        blk = np.zeros((rows, cols))
        r = c = 0
        for n in nets:
            h, w = n.W[k].shape
            blk[r:r + h, c:c + w] = n.W[k]
            r, c = r + h, c + w
        W.append(blk)
        b.append(np.concatenate([n.b[k] for n in nets]))
    outs_W, out_b = [], np.zeros_like(nets[0].b[-1])
    for n in nets:
        raw = forward(n, x_ref).reshape(x_ref.shape[0], -1, 4)
        scale = 1.0 / np.maximum(np.linalg.norm(raw, axis=-1).mean(axis=0), _EPS)     # per quaternion
        s = np.repeat(scale, 4) / len(nets)
        outs_W.append(n.W[-1] * s)
        out_b = out_b + n.b[-1] * s
    W.append(np.concatenate(outs_W, axis=0))
    b.append(out_b)
    return MLP(W, b, dict(nets[0].meta, members=len(nets)))
