"""Scalar quaternion / 3-vector maths on float tuples, for the per-frame hot loops
(the IK arm chain, the fusion stage's spine and foot grounding).

Same conventions and formulas as ``core.quat`` ((x, y, z, w), Hamilton, ``mul(a, b)``
applies b first), written on plain Python floats: the arm chain works on single
quaternions and 3-vectors, where each numpy call costs about a microsecond of overhead
for a handful of flops (CCD went from milliseconds to tens of microseconds per arm).
``tests/ik/test_ccd_fast.py`` checks them against ``core.quat``; use
``core.quat`` everywhere else.
"""
from __future__ import annotations

import math
from collections.abc import Iterable

Vec = tuple[float, float, float]
Quat = tuple[float, float, float, float]

IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)
_EPS = 1e-12


def vec(v: Iterable[float]) -> Vec:
    """Any 3-sequence (numpy array included) → a tuple of Python floats."""
    x, y, z = v.tolist() if hasattr(v, "tolist") else v
    return (float(x), float(y), float(z))


def quat(q: Iterable[float]) -> Quat:
    x, y, z, w = q.tolist() if hasattr(q, "tolist") else q
    return (float(x), float(y), float(z), float(w))


def add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a: Vec, s: float) -> Vec:
    return (a[0] * s, a[1] * s, a[2] * s)


def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a: Vec) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def dist(a: Vec, b: Vec) -> float:
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


def unit(a: Vec) -> Vec:
    n = max(norm(a), _EPS)
    return (a[0] / n, a[1] / n, a[2] / n)


def mul(a: Quat, b: Quat) -> Quat:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def conj(q: Quat) -> Quat:
    return (-q[0], -q[1], -q[2], q[3])


def normalize(q: Quat) -> Quat:
    """Unit quaternion; zero → identity (as ``core.quat.normalize``)."""
    x, y, z, w = q
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not n >= _EPS:
        return IDENTITY if n < _EPS else (x / n, y / n, z / n, w / n)
    return (x / n, y / n, z / n, w / n)


def canonical(q: Quat) -> Quat:
    """Same rotation with w ≥ 0."""
    return (-q[0], -q[1], -q[2], -q[3]) if q[3] < 0.0 else q


def rotate(q: Quat, v: Vec) -> Vec:
    x, y, z, w = q
    vx, vy, vz = v
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx))


def from_axis_angle(axis: Vec, angle: float) -> Quat:
    """``axis`` must be a unit vector (the chains' hinge axes are)."""
    s = math.sin(0.5 * angle)
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(0.5 * angle))


def from_two_vectors(a: Vec, b: Vec) -> Quat:
    """Shortest-arc rotation taking direction a onto b (opposite: 180° about a ⟂ axis)."""
    a, b = unit(a), unit(b)
    d = dot(a, b)
    if 1.0 + d < 1e-9:
        perp = cross(a, (1.0, 0.0, 0.0))
        if norm(perp) < 1e-6:
            perp = cross(a, (0.0, 1.0, 0.0))
        return normalize((perp[0], perp[1], perp[2], 0.0))
    c = cross(a, b)
    return normalize((c[0], c[1], c[2], 1.0 + d))


def slerp_from_identity(q: Quat, t: float) -> Quat:
    """``core.quat.slerp(identity, q, t)``: the fraction t of rotation q (shorter arc)."""
    q = normalize(q)
    if q[3] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    theta = math.acos(min(1.0, q[3]))
    s = math.sin(theta)
    if s < 1e-6:
        wa, wb = 1.0 - t, t
    else:
        wa, wb = math.sin((1.0 - t) * theta) / s, math.sin(t * theta) / s
    return normalize((wb * q[0], wb * q[1], wb * q[2], wa + wb * q[3]))


def twist_angle(q: Quat, axis: Vec) -> float:
    """Signed angle of q's twist about the unit ``axis`` (``chain.flexion`` on tuples)."""
    p = q[0] * axis[0] + q[1] * axis[1] + q[2] * axis[2]
    w = q[3]
    if p * p + w * w < _EPS * _EPS:
        return 0.0
    return 2.0 * math.atan2(p, w)


def twist_y(q: Quat) -> Quat:
    """The twist about +y of q (``core.quat.swing_twist(q, y)[1]``; identity if undefined)."""
    return normalize((0.0, q[1], 0.0, q[3]))


def slerp_q(a: Quat, b: Quat, t: float) -> Quat:
    """``core.quat.slerp(a, b, t)``: from a (t = 0) to b (t = 1) along the shorter arc."""
    return normalize(mul(a, slerp_from_identity(mul(conj(a), b), t)))


def lerp(a: Vec, b: Vec, w: float) -> Vec:
    """a + w (b - a)."""
    return (a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))


def to_rotvec(q: Quat) -> Vec:
    """``core.quat.to_rotvec`` of one unit quaternion: its rotation vector (rad), the shorter way round."""
    if q[3] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    s = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
    k = 2.0 if s < 1e-9 else 2.0 * math.atan2(s, q[3]) / s
    return (k * q[0], k * q[1], k * q[2])
