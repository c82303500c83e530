"""Small vector/frame helpers shared by the retargeter and the IK solvers."""
from __future__ import annotations

import numpy as np

from ..core import quat

_EPS = 1e-12


def unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), _EPS)


def frame(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Orthonormal frame (..., 3, 3), columns (e1 ∥ primary, e2 ⟂ e1 toward secondary, e1×e2)."""
    e1 = unit(primary)
    s = np.asarray(secondary, dtype=np.float64)
    e2 = unit(s - np.sum(s * e1, axis=-1, keepdims=True) * e1)
    e3 = np.cross(e1, e2)
    return np.stack((e1, e2, e3), axis=-1)


def align_two(p0: np.ndarray, s0: np.ndarray, p1: np.ndarray, s1: np.ndarray) -> np.ndarray:
    """Rotation taking direction p0 exactly onto p1, and s0 as close as possible to s1."""
    f0 = frame(p0, s0)
    f1 = frame(p1, s1)
    return quat.from_matrix(f1 @ np.swapaxes(f0, -1, -2))


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between direction vectors (radians), robust near 0 and pi."""
    a, b = unit(a), unit(b)
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def swing_to(q: np.ndarray, rest_dir: np.ndarray, target_dir: np.ndarray) -> np.ndarray:
    """q corrected by the smallest rotation so that q·rest_dir points along target_dir."""
    cur = quat.rotate(q, rest_dir)
    return quat.normalize(quat.mul(quat.from_two_vectors(cur, target_dir), q))
