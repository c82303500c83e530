"""The SMPL 24-joint skeleton: joint order, names, parents and a default adult size.

SMPL's rest pose is a T-pose with identity local rotations; the body faces +z,
y is up and the character's left is +x.  Joint order is SMPL's own, used as-is on
the wire (proto/v1) and in the Unity client.

Default rest offsets: the SMPL neutral mean-shape joint locations (J_regressor applied
to the template mesh), rounded to millimetres and made left/right symmetric.  They are
an approximation good to a few millimetres, not a copy of the SMPL model files (which
are not shipped here; their licence forbids it).  The body is about 1.70 m tall with a
wrist-to-wrist span of 1.39 m and the pelvis 0.956 m above the floor.
"""
from __future__ import annotations

from typing import Final

import numpy as np

JOINT_NAMES: Final[tuple[str, ...]] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee",
    "spine2", "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot",
    "neck", "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hand", "right_hand",
)
NUM_JOINTS: Final[int] = 24
PARENTS: Final[tuple[int, ...]] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21,
)
J: Final[dict[str, int]] = {name: i for i, name in enumerate(JOINT_NAMES)}

# Joint positions relative to the pelvis in the rest pose (metres), left side; the
# right side mirrors x.  Spine/head joints have x = 0.
_LEFT_REST: Final[dict[str, tuple[float, float, float]]] = {
    "left_hip": (0.069, -0.091, -0.005),
    "left_knee": (0.105, -0.476, -0.016),
    "left_ankle": (0.090, -0.873, -0.054),
    "left_foot": (0.119, -0.931, 0.065),
    "left_collar": (0.079, 0.421, -0.033),
    "left_shoulder": (0.175, 0.457, -0.043),
    "left_elbow": (0.437, 0.440, -0.069),
    "left_wrist": (0.695, 0.445, -0.070),
    "left_hand": (0.781, 0.437, -0.083),
}
_CENTRE_REST: Final[dict[str, tuple[float, float, float]]] = {
    "pelvis": (0.0, 0.0, 0.0),
    "spine1": (0.0, 0.120, -0.027),
    "spine2": (0.0, 0.253, -0.001),
    "spine3": (0.0, 0.307, 0.000),
    "neck": (0.0, 0.511, -0.042),
    "head": (0.0, 0.602, 0.014),
}
PELVIS_HEIGHT: Final[float] = 0.956
"""Height of the pelvis joint above the floor in the rest pose (m)."""
HEAD_TOP_ABOVE_HEAD_JOINT: Final[float] = 0.14


def _rest_positions() -> np.ndarray:
    pos = np.zeros((NUM_JOINTS, 3))
    for name, p in _CENTRE_REST.items():
        pos[J[name]] = p
    for name, (x, y, z) in _LEFT_REST.items():
        pos[J[name]] = (x, y, z)
        pos[J["right_" + name[len("left_"):]]] = (-x, y, z)
    return pos


REST_POSITIONS: Final[np.ndarray] = _rest_positions()
"""(24, 3) rest-pose joint positions relative to the pelvis."""


def offsets_from_positions(positions: np.ndarray) -> np.ndarray:
    """Parent-relative bone offsets (24, 3); the root's offset is zero."""
    off = np.zeros_like(positions)
    for j, p in enumerate(PARENTS):
        if p >= 0:
            off[..., j, :] = positions[..., j, :] - positions[..., p, :]
    return off


DEFAULT_OFFSETS: Final[np.ndarray] = offsets_from_positions(REST_POSITIONS)
"""(24, 3) default adult rest offsets of each joint from its parent (m)."""

UPPER_BODY: Final[tuple[int, ...]] = tuple(J[n] for n in (
    "spine3", "neck", "left_collar", "right_collar", "head", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_hand", "right_hand"))
LOWER_BODY: Final[tuple[int, ...]] = tuple(J[n] for n in (
    "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
    "left_foot", "right_foot"))
LEFT_ARM: Final[tuple[int, ...]] = (J["left_collar"], J["left_shoulder"], J["left_elbow"], J["left_wrist"])
RIGHT_ARM: Final[tuple[int, ...]] = (J["right_collar"], J["right_shoulder"], J["right_elbow"], J["right_wrist"])


def children(j: int) -> tuple[int, ...]:
    return tuple(i for i, p in enumerate(PARENTS) if p == j)


def chain_to_root(j: int) -> tuple[int, ...]:
    """Joint indices from the root down to j, inclusive."""
    out = []
    while j >= 0:
        out.append(j)
        j = PARENTS[j]
    return tuple(reversed(out))


def wrist_span(offsets: np.ndarray = DEFAULT_OFFSETS) -> float:
    """Wrist-to-wrist distance in the T-pose for a given skeleton (m)."""
    from .fk import rest_positions
    p = rest_positions(offsets)
    return float(np.linalg.norm(p[J["left_wrist"]] - p[J["right_wrist"]]))
