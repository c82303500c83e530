"""Vectorised quaternion maths.

Layout everywhere in virtooair (Python, proto, C#): ``(x, y, z, w)``, scalar last,
Hamilton convention, active rotations, right-handed frames.  ``mul(a, b)`` applies
``b`` first, then ``a`` (same as rotation matrices ``A @ B``).  All functions take
arrays of shape ``(..., 4)`` / ``(..., 3)`` and broadcast over leading axes.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

F = NDArray[np.floating]

_EPS = 1e-12


def identity(shape: tuple[int, ...] = (), dtype: type = np.float64) -> F:
    q: F = np.zeros(shape + (4,), dtype=dtype)
    q[..., 3] = 1.0
    return q


def normalize(q: ArrayLike) -> F:
    """Unit quaternion; a zero quaternion becomes the identity (never NaN)."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape == (4,):                               # single quaternion: plain floats (fast path)
        x, y, z, w = q.tolist()
        n1 = math.sqrt(x * x + y * y + z * z + w * w)
        if not n1 >= _EPS:                            # zero (or NaN norm, as the array path gives)
            return np.array((0.0, 0.0, 0.0, 1.0)) if n1 < _EPS else q / n1
        return np.array((x / n1, y / n1, z / n1, w / n1))
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    bad = n[..., 0] < _EPS
    out = q / np.where(n < _EPS, 1.0, n)
    if np.any(bad):
        out = np.array(out, copy=True)
        out[bad] = (0.0, 0.0, 0.0, 1.0)
    return out


def canonical(q: ArrayLike) -> F:
    """Same rotation on the w >= 0 hemisphere (q and -q are one rotation)."""
    q = np.asarray(q, dtype=np.float64)
    return np.where(q[..., 3:4] < 0.0, -q, q)


def conj(q: ArrayLike) -> F:
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def inverse(q: ArrayLike) -> F:
    """Inverse of any non-zero quaternion (conjugate / |q|^2)."""
    q = np.asarray(q, dtype=np.float64)
    n2 = np.sum(q * q, axis=-1, keepdims=True)
    return conj(q) / np.maximum(n2, _EPS)


def mul(a: ArrayLike, b: ArrayLike) -> F:
    """Hamilton product a ⊗ b (apply b, then a)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 1] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 2] = aw * bz + ax * by - ay * bx + az * bw
    out[..., 3] = aw * bw - ax * bx - ay * by - az * bz
    return out


def rotate(q: ArrayLike, v: ArrayLike) -> F:
    """Rotate vectors v by unit quaternions q (v' = q v q*)."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    # t = 2 (u x v); v' = v + w t + u x t   (written out: np.cross is slow on tiny arrays)
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    out = np.empty(np.broadcast_shapes(q.shape[:-1], v.shape[:-1]) + (3,))
    out[..., 0] = vx + w * tx + (y * tz - z * ty)
    out[..., 1] = vy + w * ty + (z * tx - x * tz)
    out[..., 2] = vz + w * tz + (x * ty - y * tx)
    return out


def to_matrix(q: ArrayLike) -> F:
    """Unit quaternion -> 3x3 rotation matrix."""
    q = normalize(q)
    x, y, z, w = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.stack(
        (
            1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
            2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
            2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy),
        ),
        axis=-1,
    )
    return m.reshape(q.shape[:-1] + (3, 3))


def from_matrix(m: ArrayLike) -> F:
    """Rotation matrix -> unit quaternion (canonical, w >= 0).

    Shepperd's method: pick the largest of (trace, m00, m11, m22) per element so the
    divisor never gets small.
    """
    m = np.asarray(m, dtype=np.float64)
    if m.shape == (3, 3) and np.isfinite(m).all():
        return _from_one_matrix(m)
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    tr = m00 + m11 + m22
    choice = np.argmax(np.stack((tr, m00, m11, m22), axis=-1), axis=-1)
    q = np.empty((m.shape[0], 4))
    c = choice == 0
    s = np.sqrt(np.maximum(tr[c] + 1.0, _EPS)) * 2.0
    q[c] = np.stack(((m[c, 2, 1] - m[c, 1, 2]) / s, (m[c, 0, 2] - m[c, 2, 0]) / s,
                     (m[c, 1, 0] - m[c, 0, 1]) / s, 0.25 * s), axis=-1)
    c = choice == 1
    s = np.sqrt(np.maximum(1.0 + m00[c] - m11[c] - m22[c], _EPS)) * 2.0
    q[c] = np.stack((0.25 * s, (m[c, 0, 1] + m[c, 1, 0]) / s, (m[c, 0, 2] + m[c, 2, 0]) / s,
                     (m[c, 2, 1] - m[c, 1, 2]) / s), axis=-1)
    c = choice == 2
    s = np.sqrt(np.maximum(1.0 + m11[c] - m00[c] - m22[c], _EPS)) * 2.0
    q[c] = np.stack(((m[c, 0, 1] + m[c, 1, 0]) / s, 0.25 * s, (m[c, 1, 2] + m[c, 2, 1]) / s,
                     (m[c, 0, 2] - m[c, 2, 0]) / s), axis=-1)
    c = choice == 3
    s = np.sqrt(np.maximum(1.0 + m22[c] - m00[c] - m11[c], _EPS)) * 2.0
    q[c] = np.stack(((m[c, 0, 2] + m[c, 2, 0]) / s, (m[c, 1, 2] + m[c, 2, 1]) / s, 0.25 * s,
                     (m[c, 1, 0] - m[c, 0, 1]) / s), axis=-1)
    return canonical(normalize(q)).reshape(shape + (4,))


def _from_one_matrix(m: F) -> F:
    """``from_matrix`` of one finite matrix on plain floats: the same operations in the same
    order (bit-identical), without the per-case masks that make the array path ~20x slower
    for a single matrix (the camera legs solver converts several per frame)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m.tolist()
    tr = m00 + m11 + m22
    cand = (tr, m00, m11, m22)
    choice = cand.index(max(cand))           # the first maximum, as np.argmax
    if choice == 0:
        s = math.sqrt(max(tr + 1.0, _EPS)) * 2.0
        q = ((m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s)
    elif choice == 1:
        s = math.sqrt(max(1.0 + m00 - m11 - m22, _EPS)) * 2.0
        q = (0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s)
    elif choice == 2:
        s = math.sqrt(max(1.0 + m11 - m00 - m22, _EPS)) * 2.0
        q = ((m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s)
    else:
        s = math.sqrt(max(1.0 + m22 - m00 - m11, _EPS)) * 2.0
        q = ((m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s)
    return canonical(normalize(np.array(q)))


def from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> F:
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    axis = axis / np.where(n < _EPS, 1.0, n)
    half = 0.5 * angle[..., None]
    return np.concatenate((axis * np.sin(half), np.cos(half)), axis=-1)


def from_rotvec(rv: ArrayLike) -> F:
    rv = np.asarray(rv, dtype=np.float64)
    angle = np.linalg.norm(rv, axis=-1)
    half = 0.5 * angle
    # sin(x/2)/x with its Taylor series near 0 so tiny rotations stay exact.
    small = angle < 1e-6
    k = np.where(small, 0.5 - angle**2 / 48.0, np.sin(half) / np.where(small, 1.0, angle))
    return np.concatenate((rv * k[..., None], np.cos(half)[..., None]), axis=-1)


def to_rotvec(q: ArrayLike) -> F:
    q = canonical(normalize(q))
    s = np.linalg.norm(q[..., :3], axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 3])
    small = s < 1e-9
    k = np.where(small, 2.0, angle / np.where(small, 1.0, s))
    return q[..., :3] * k[..., None]


def from_two_vectors(a: ArrayLike, b: ArrayLike) -> F:
    """Shortest-arc rotation taking direction a onto direction b."""
    a0 = np.asarray(a, dtype=np.float64)
    b0 = np.asarray(b, dtype=np.float64)
    ua = a0 / np.maximum(np.sqrt(np.sum(a0 * a0, axis=-1, keepdims=True)), _EPS)
    ub = b0 / np.maximum(np.sqrt(np.sum(b0 * b0, axis=-1, keepdims=True)), _EPS)
    ax, ay, az = ua[..., 0], ua[..., 1], ua[..., 2]
    bx, by, bz = ub[..., 0], ub[..., 1], ub[..., 2]
    q = np.empty(np.broadcast_shapes(ua.shape, ub.shape)[:-1] + (4,))
    q[..., 0] = ay * bz - az * by
    q[..., 1] = az * bx - ax * bz
    q[..., 2] = ax * by - ay * bx
    q[..., 3] = 1.0 + ax * bx + ay * by + az * bz
    # Opposite vectors: rotate 180 degrees about any axis perpendicular to a.
    opp = q[..., 3] < 1e-9
    if np.any(opp):
        ao = np.broadcast_to(ua, q.shape[:-1] + (3,))[opp]
        perp = np.cross(ao, np.array([1.0, 0.0, 0.0]))
        weak = np.linalg.norm(perp, axis=-1) < 1e-6
        perp[weak] = np.cross(ao[weak], np.array([0.0, 1.0, 0.0]))
        q[opp] = np.concatenate((perp, np.zeros(perp.shape[:-1] + (1,))), axis=-1)
    return q / np.sqrt(np.sum(q * q, axis=-1, keepdims=True))


def dot(a: ArrayLike, b: ArrayLike) -> F:
    return np.sum(np.asarray(a, dtype=np.float64) * np.asarray(b, dtype=np.float64), axis=-1)


def geodesic_angle(a: ArrayLike, b: ArrayLike) -> F:
    """The paper's rotation distance phi = 2 acos(|<a, b>|) in radians, in [0, pi].

    Computed as 2 atan2(|a x b part|, |<a,b>|) on normalised inputs: same value, but
    well conditioned near |<a,b>| = 1, where acos loses half its digits.
    """
    a = normalize(a)
    b = normalize(b)
    d = np.abs(dot(a, b))
    # |a - s b| and |a + s b| give sin/cos of half the angle without acos' cancellation.
    s = np.sign(dot(a, b))[..., None]
    s = np.where(s == 0, 1.0, s)
    num = np.linalg.norm(a - s * b, axis=-1)
    den = np.linalg.norm(a + s * b, axis=-1)
    ang = 4.0 * np.arctan2(num, den)
    return np.clip(np.where(np.isfinite(ang), ang, 2.0 * np.arccos(np.clip(d, 0, 1))), 0.0, np.pi)


def slerp(a: ArrayLike, b: ArrayLike, t: ArrayLike) -> F:
    """Spherical interpolation along the shorter arc; t = 0 -> a, t = 1 -> b."""
    a = normalize(a)
    b = normalize(b)
    t = np.asarray(t, dtype=np.float64)[..., None]
    d = dot(a, b)[..., None]
    b = np.where(d < 0.0, -b, b)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    sin_t = np.sin(theta)
    near = sin_t < 1e-6
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / np.where(near, 1.0, sin_t))
    wb = np.where(near, t, np.sin(t * theta) / np.where(near, 1.0, sin_t))
    return normalize(wa * a + wb * b)


def swing_twist(q: ArrayLike, axis: ArrayLike) -> tuple[F, F]:
    """Decompose q = swing ⊗ twist, twist about ``axis`` (in q's local frame).

    Singular at a 180-degree swing, where the twist is undefined; then twist = identity.
    """
    q = normalize(q)
    ax = np.asarray(axis, dtype=np.float64)
    ax = ax / np.linalg.norm(ax, axis=-1, keepdims=True)
    proj = np.sum(q[..., :3] * ax, axis=-1, keepdims=True) * ax
    twist = np.concatenate((np.broadcast_to(proj, q.shape[:-1] + (3,)), q[..., 3:4]), axis=-1)
    twist = normalize(twist)
    swing = mul(q, conj(twist))
    return swing, twist


def is_unit(q: ArrayLike, tol: float = 1e-3) -> NDArray[np.bool_]:
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1)
    return np.isfinite(n) & (np.abs(n - 1.0) <= tol)
