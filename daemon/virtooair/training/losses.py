"""Losses of the trainer (JAX): rotations, positions through forward kinematics, contacts."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..core import smpl
from .jaxenv import jax, jnp
from .models import quat_mul

_TINY = 1e-24


def _safe_norm(v: jax.Array) -> jax.Array:
    """|v| whose gradient stays finite at v = 0 (where the rotation error is exactly zero)."""
    return jnp.sqrt(jnp.maximum(jnp.sum(v * v, axis=-1), _TINY))


def geodesic(q: jax.Array, t: jax.Array) -> jax.Array:
    """Angle (rad) between unit quaternions (..., 4) q and t — the paper's eq. 1, 2·acos|q·t|.

    Written as 4·atan2(|q − s t|, |q + s t|) (s = sign q·t): the same value, and its
    gradient stays bounded where acos' derivative blows up at |q·t| → 1, which is exactly
    where a good model lives."""
    s = jnp.where(jnp.sum(q * t, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return 4.0 * jnp.arctan2(_safe_norm(q - s * t), _safe_norm(q + s * t))


def weighted_mean(values: jax.Array, weights: Sequence[float] | None) -> jax.Array:
    """Mean of (N, K) values with per-column ``weights`` normalised to mean 1."""
    if weights is None:
        return jnp.mean(values)
    w = np.asarray(weights, np.float32)
    return jnp.mean(values * (w / w.mean()))


def bce_with_logits(logits: jax.Array, target: jax.Array) -> jax.Array:
    """Mean binary cross-entropy of sigmoid(logits) against targets in [0, 1] (stable form)."""
    return jnp.mean(jnp.maximum(logits, 0.0) - logits * target + jnp.log1p(jnp.exp(-jnp.abs(logits))))


def quat_rotate(q: jax.Array, v: jax.Array) -> jax.Array:
    """Rotate (..., 3) vectors by unit quaternions (..., 4), as ``core.quat.rotate``."""
    u, w = q[..., :3], q[..., 3:4]
    t = 2.0 * jnp.cross(u, v)
    return v + w * t + jnp.cross(u, t)


def forward_kinematics(root_pos: jax.Array, local: jax.Array,
                       offsets: np.ndarray = smpl.DEFAULT_OFFSETS) -> tuple[jax.Array, jax.Array]:
    """Global positions (..., 24, 3) and rotations (..., 24, 4) of root positions (..., 3)
    and SMPL local rotations (..., 24, 4): ``core.fk.forward_kinematics`` in JAX, so a
    position loss differentiates through the kinematic chain."""
    off = jnp.asarray(offsets, jnp.float32)
    pos = [root_pos]
    rot = [local[..., 0, :]]
    for j in range(1, smpl.NUM_JOINTS):
        p = smpl.PARENTS[j]
        rot.append(quat_mul(rot[p], local[..., j, :]))
        pos.append(pos[p] + quat_rotate(rot[p], jnp.broadcast_to(off[j], pos[p].shape)))
    return jnp.stack(pos, axis=-2), jnp.stack(rot, axis=-2)


def distances(pred: jax.Array, true: jax.Array) -> jax.Array:
    """Euclidean distances (..., J) (m) of (..., J, 3) positions, with a finite gradient at 0."""
    return _safe_norm(pred - true)


def position_error(pred: jax.Array, true: jax.Array) -> jax.Array:
    """Mean Euclidean distance (m) of (..., J, 3) positions."""
    return jnp.mean(distances(pred, true))
