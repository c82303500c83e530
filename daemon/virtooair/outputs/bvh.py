"""BVH of the published SMPL body (``virtooair export bvh``).

Hierarchy: the 24 SMPL joints under their SMPL names, pelvis the root, depth first
(``ORDER``); offsets are the
daemon's default skeleton (``core.smpl``), scaled to a session's calibration when it has
one (``skeleton``).  Units metres, y up, right-handed: the protocol frame (a user facing
SteamVR forward faces -z).  Channels: the root ``Xposition Yposition Zposition``
(the published pelvis position) and every joint ``Zrotation Xrotation Yrotation``,
whose product in that order (Rz Rx Ry) is the joint's local rotation — the pelvis's is
its global one.  One frame per published frame, ``Frame Time`` = 1 / sample rate.
"""
from __future__ import annotations

from pathlib import Path
from typing import Final

import numpy as np
from numpy.typing import ArrayLike

from ..core import body_scale, quat, smpl

_END_SITES: Final[dict[int, tuple[float, float, float]]] = {
    # where a leaf's bone ends (cosmetic: importers draw the last bone to it)
    smpl.J["head"]: (0.0, smpl.HEAD_TOP_ABOVE_HEAD_JOINT, 0.0),
    smpl.J["left_foot"]: (0.0, 0.0, 0.05), smpl.J["right_foot"]: (0.0, 0.0, 0.05),
    smpl.J["left_hand"]: (0.05, 0.0, 0.0), smpl.J["right_hand"]: (-0.05, 0.0, 0.0),
}


def _depth_first(j: int = 0) -> tuple[int, ...]:
    return (j,) + tuple(k for c in smpl.children(j) for k in _depth_first(c))


ORDER: Final[tuple[int, ...]] = _depth_first()
"""SMPL joint indices in the order the hierarchy lists them (and the frame rows hold them)."""


def skeleton(head_height: float = 0.0, arm_span: float = 0.0) -> np.ndarray:
    """Rest offsets (24, 3): the default skeleton, or the calibrated user's when head height
    and/or arm span are known (> 0) — the skeleton the live upper body solves on
    (``core.body_scale``: head height scales the whole body, the arm span the arm bones so
    the T-pose span is the measured one)."""
    return body_scale.offsets(body_scale.from_calibration(arm_span, head_height))


def write(path: Path, root: np.ndarray, quats: np.ndarray, frame_time: float,
          offsets: np.ndarray = smpl.DEFAULT_OFFSETS) -> None:
    """root (T, 3) pelvis positions, quats (T, 24, 4) SMPL rotations (x, y, z, w)."""
    root, quats = np.asarray(root, dtype=np.float64), np.asarray(quats, dtype=np.float64)
    if root.ndim != 2 or root.shape[1] != 3 or quats.shape != (root.shape[0], smpl.NUM_JOINTS, 4):
        raise ValueError(f"expected root (T, 3) and quats (T, 24, 4), got {root.shape} and {quats.shape}")
    if frame_time <= 0:
        raise ValueError(f"frame time must be > 0, got {frame_time}")
    lines = ["HIERARCHY"]
    _joint(lines, 0, np.asarray(offsets, dtype=np.float64), 0)
    angles = zxy_angles(quats[:, list(ORDER)])                   # (T, 24, 3) = z, x, y, file order
    rows = np.concatenate([root, angles.reshape(len(root), -1)], axis=1)
    lines += ["MOTION", f"Frames: {len(root)}", f"Frame Time: {frame_time:.9f}"]
    body = "\n".join(" ".join(f"{v:.6f}" for v in r) for r in rows)
    Path(path).write_text("\n".join(lines) + "\n" + body + ("\n" if len(rows) else ""))


def _joint(lines: list[str], j: int, offsets: np.ndarray, depth: int) -> None:
    pad = "  " * depth
    o = offsets[j] if j else np.zeros(3)
    lines.append(f"{pad}{'ROOT' if j == 0 else 'JOINT'} {smpl.JOINT_NAMES[j]}")
    lines.append(f"{pad}{{")
    lines.append(f"{pad}  OFFSET {o[0]:.6f} {o[1]:.6f} {o[2]:.6f}")
    pos = "Xposition Yposition Zposition " if j == 0 else ""
    lines.append(f"{pad}  CHANNELS {6 if j == 0 else 3} {pos}Zrotation Xrotation Yrotation")
    kids = smpl.children(j)
    for c in kids:
        _joint(lines, c, offsets, depth + 1)
    if not kids:
        scale = float(np.linalg.norm(offsets[j])) / max(float(np.linalg.norm(smpl.DEFAULT_OFFSETS[j])), 1e-9)
        e = np.array(_END_SITES.get(j, (0.0, 0.0, 0.0))) * scale
        lines += [f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {e[0]:.6f} {e[1]:.6f} {e[2]:.6f}", f"{pad}  }}"]
    lines.append(f"{pad}}}")


def zxy_angles(q: ArrayLike) -> np.ndarray:
    """Quaternion(s) (..., 4) -> "Zrotation Xrotation Yrotation" channel values (..., 3)
    = (z, x, y) in degrees, R = Rz Rx Ry."""
    m = quat.to_matrix(q)
    sx = np.clip(m[..., 2, 1], -1.0, 1.0)
    x = np.arcsin(sx)
    gimbal = np.abs(sx) > 1.0 - 1e-9
    z = np.where(gimbal, np.arctan2(m[..., 1, 0], m[..., 0, 0]), np.arctan2(-m[..., 0, 1], m[..., 1, 1]))
    y = np.where(gimbal, 0.0, np.arctan2(-m[..., 2, 0], m[..., 2, 2]))
    return np.degrees(np.stack([z, x, y], axis=-1))
