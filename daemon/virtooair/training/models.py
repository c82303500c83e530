"""The networks the trainer fits, as pure JAX functions of their parameters.

Parameters are plain pytrees of float32 arrays (lists of ``{"W": (in, out), "b": (out,)}``
for an MLP) so that export (``training.export``) reads them as numpy without any
framework in between.

* ``mlp``: ReLU hidden layers, a linear output layer.
* ``gru``: a GRU cell (PyTorch's gate order and reset-gate placement, so a reader who
  knows that one knows this one) with an MLP head on its state; ``gru_step`` is the one
  step the live path runs per sample (inputs + state in, outputs + state out) and
  ``gru_scan`` runs it over a sequence for training.
* heads: ``normalise_quats`` (raw 4-vectors → unit quaternions), ``left_multiply``
  (a residual head's ``base ⊗ q``).
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .jaxenv import jax, jnp

Params = Any
EPS = 1e-9


# --- MLP ------------------------------------------------------------------------------------

def mlp_init(key: jax.Array, sizes: Sequence[int], quat_outputs: int = 0, out_scale: float = 0.1) -> list[dict]:
    """He-initialised layers ``sizes[0] → … → sizes[-1]``.  The output layer is scaled by
    ``out_scale`` and its first ``quat_outputs`` quaternions start at the identity, so a
    rotation model starts from the rest pose rather than a random one."""
    layers = []
    keys = jax.random.split(key, len(sizes) - 1)
    for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        w = jax.random.normal(keys[k], (a, b), jnp.float32) * np.float32(np.sqrt(2.0 / a))
        bias = jnp.zeros((b,), jnp.float32)
        if k == len(sizes) - 2:
            w = w * np.float32(out_scale)
            if quat_outputs:
                bias = bias.at[3:4 * quat_outputs:4].set(1.0)
        layers.append({"W": w, "b": bias})
    return layers


def mlp(params: list[dict], x: jax.Array) -> jax.Array:
    h = x
    for k, layer in enumerate(params):
        h = h @ layer["W"] + layer["b"]
        if k < len(params) - 1:
            h = jax.nn.relu(h)
    return h


def n_params(params: Params) -> int:
    return int(sum(np.size(a) for a in jax.tree_util.tree_leaves(params)))


# --- heads ----------------------------------------------------------------------------------

def normalise_quats(raw: jax.Array) -> jax.Array:
    """(..., 4k) raw outputs → (..., k, 4) unit quaternions (as the ONNX graphs do)."""
    q = raw.reshape(raw.shape[:-1] + (-1, 4))
    return q / jnp.maximum(jnp.linalg.norm(q, axis=-1, keepdims=True), EPS)


def quat_mul(a: jax.Array, b: jax.Array) -> jax.Array:
    """Hamilton product of (..., 4) quaternions (x, y, z, w), as ``core.quat.mul``."""
    ax, ay, az, aw = (a[..., i] for i in range(4))
    bx, by, bz, bw = (b[..., i] for i in range(4))
    return jnp.stack((aw * bx + ax * bw + ay * bz - az * by,
                      aw * by - ax * bz + ay * bw + az * bx,
                      aw * bz + ax * by - ay * bx + az * bw,
                      aw * bw - ax * bx - ay * by - az * bz), axis=-1)


def left_multiply(base: jax.Array, q: jax.Array) -> jax.Array:
    """A residual head: ``base ⊗ q`` for (..., 4) quaternions."""
    return quat_mul(base, q)


# --- GRU ------------------------------------------------------------------------------------

def gru_init(key: jax.Array, n_in: int, hidden: int, head: Sequence[int], n_out: int,
             quat_outputs: int = 0) -> dict:
    """A GRU cell ``n_in → hidden`` (uniform ±1/√hidden, as PyTorch) and an MLP head
    ``hidden → head… → n_out``."""
    k1, k2, k3 = jax.random.split(key, 3)
    s = np.float32(1.0 / np.sqrt(hidden))
    return {"Wx": jax.random.uniform(k1, (n_in, 3 * hidden), jnp.float32, -s, s),
            "Wh": jax.random.uniform(k2, (hidden, 3 * hidden), jnp.float32, -s, s),
            "bx": jnp.zeros((3 * hidden,), jnp.float32), "bh": jnp.zeros((3 * hidden,), jnp.float32),
            "head": mlp_init(k3, (hidden, *head, n_out), quat_outputs)}


def gru_cell(p: dict, x: jax.Array, h: jax.Array) -> jax.Array:
    """One GRU update: gates (reset r, update z, candidate n) in that order along 3·H."""
    hidden = h.shape[-1]
    gx = x @ p["Wx"] + p["bx"]
    gh = h @ p["Wh"] + p["bh"]
    r = jax.nn.sigmoid(gx[..., :hidden] + gh[..., :hidden])
    z = jax.nn.sigmoid(gx[..., hidden:2 * hidden] + gh[..., hidden:2 * hidden])
    n = jnp.tanh(gx[..., 2 * hidden:] + r * gh[..., 2 * hidden:])
    return (1.0 - z) * n + z * h


def gru_step(p: dict, x: jax.Array, h: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(raw outputs, new state) of one sample: what the exported step graph computes."""
    h2 = gru_cell(p, x, h)
    return mlp(p["head"], h2), h2


def gru_scan(p: dict, xs: jax.Array, h0: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Run ``gru_step`` over time: xs (T, B, n_in), h0 (B, H) → (outputs (T, B, n_out), last state)."""
    def body(h: jax.Array, x: jax.Array) -> tuple[jax.Array, jax.Array]:
        y, h2 = gru_step(p, x, h)
        return h2, y
    h_last, ys = jax.lax.scan(body, h0, xs)
    return ys, h_last


def to_numpy(params: Params) -> Any:
    """The same pytree with numpy float32 leaves (for export and checkpoints)."""
    return jax.tree_util.tree_map(lambda a: np.asarray(a, np.float32), params)
