"""Write BVH files of known SMPL poses in any naming convention, rest pose, axes, units,
channel layout and frame rate, for the generic-import tests.

The skeleton is SMPL's (default size) with every joint named by the profile's first
candidate name.  Rest pose: SMPL's T-pose with optional local swings per joint
(``rest_swing``: SMPL joint → (axis, degrees), the axis made perpendicular to the
bone so each is a pure swing, applied down the tree), which is how a
non-T rest pose (an A-pose, bent elbows) is built.  For a ground-truth SMPL pose with
global rotations G_j the file's joint j turns by S_j = W · G_j · Rg_j⁻¹ · Z⁻¹, where Rg_j is
the rest swing's global rotation, W the canonical→file axes and Z the frame the rest
offsets are written in (W itself, or the canonical frame under an ``extra_root`` that
carries W as a constant rotation, the way some game exports hold a z-up conversion).

``joint_orient``: the rig's joint frames are not the world axes but, as in Maya or
MotionBuilder exports with joint orients, each joint's x axis runs along its bone
(to its first child; a leaf continues its parent's), with a roll about it that differs
per joint.  Z⁻¹ above becomes that frame O_j (the rest offsets are written in the
parent's O_p), so the zero-rotation pose is no standing pose: every bone lies along
the same x axis.  ``rest_local`` gives the bind pose, to place as a T-pose frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from virtooair.core import fk, quat, smpl
from virtooair.mocap.profiles import PROFILES, Profile


@dataclass
class Layout:
    profile: Profile = PROFILES["mobu"]
    prefix: str = ""                              # e.g. "mixamorig:"
    units: float = 1.0                            # file units per metre (100: cm)
    axes: np.ndarray = field(default_factory=lambda: quat.identity())   # W: canonical → file
    extra_root: str | None = None                 # joint above the hips holding W
    rest_swing: dict[str, tuple[tuple[float, float, float], float]] = field(default_factory=dict)
    orders: tuple[str, ...] = ("ZXY",)            # rotation channel orders, cycled over the joints
    six_channels: bool = False                    # every joint: full local translation + rotation
    fps: float = 30.0
    joint_orient: bool = False                    # joint frames with x along the bone (zero pose ≠ standing)


A_POSE: dict[str, tuple[tuple[float, float, float], float]] = {
    "left_shoulder": ((0, 0, 1), -40.0), "right_shoulder": ((0, 0, 1), 40.0),
    "left_elbow": ((0, 1, 0), 20.0), "right_elbow": ((0, 1, 0), -20.0),
    "left_hip": ((0, 0, 1), 8.0), "right_hip": ((0, 0, 1), -8.0),
    "left_knee": ((1, 0, 0), 6.0), "right_knee": ((1, 0, 0), 6.0),
}


def random_pose(frames: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(root (T, 3), local (T, 24, 4)): smooth random poses within human-ish ranges."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, frames)[:, None, None]
    a, b = rng.normal(0, 0.35, (2, 1, 24, 3))
    rv = a + (b - a) * t
    rv[:, 0] = np.array([0.1, 1.0, 0.05]) * rng.normal(0, 1, 3) * np.linspace(0.5, 1.5, frames)[:, None]
    root = np.array([0.0, 0.95, 0.0]) + rng.normal(0, 0.1, (1, 3)) * np.linspace(0, 1, frames)[:, None]
    return root, quat.from_rotvec(rv)


def rest_local(layout: Layout) -> np.ndarray:
    """The layout's rest (bind) pose as SMPL local rotations (24, 4)."""
    loc = quat.identity((24,))
    for name, (axis, deg) in layout.rest_swing.items():
        j = smpl.J[name]
        bone = smpl.DEFAULT_OFFSETS[smpl.children(j)[0]]
        bone = bone / np.linalg.norm(bone)
        ax = np.array(axis, float) - (np.array(axis, float) @ bone) * bone     # a swing: no twist
        loc[j] = quat.from_axis_angle(ax / np.linalg.norm(ax), np.deg2rad(deg))
    return loc


def _rest(layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """Rest-pose global rotations Rg (24, 4) and positions (24, 3), canonical frame."""
    pos, rot = fk.forward_kinematics(np.zeros(3), rest_local(layout))
    return rot, pos


_X = np.array([1.0, 0.0, 0.0])


def _joint_frames(rpos: np.ndarray) -> np.ndarray:
    """Per joint (24, 4): x along its bone in the rest pose (its first child, a leaf its
    parent's bone), rolled about it by an angle that differs per joint."""
    out = np.empty((24, 4))
    for j in range(24):
        kids = smpl.children(j)
        a, b = (j, kids[0]) if kids else (smpl.PARENTS[j], j)
        d = rpos[b] - rpos[a]
        roll = quat.from_axis_angle(_X, np.deg2rad(37.0 * j - 100.0))
        out[j] = quat.mul(quat.from_two_vectors(_X, d / np.linalg.norm(d)), roll)
    return out


def _name(layout: Layout, j: int) -> str:
    return layout.prefix + layout.profile.candidates[smpl.JOINT_NAMES[j]][0]


def write(path: Path, layout: Layout, root: np.ndarray, local: np.ndarray) -> Path:
    """A BVH file of the SMPL motion (root (T, 3) m, local (T, 24, 4)) in ``layout``."""
    gpos, grot = fk.forward_kinematics(root, local)
    rg, rpos = _rest(layout)
    w = np.asarray(layout.axes, float)
    z = quat.identity() if layout.extra_root else w
    s = layout.units
    T = root.shape[0]
    # each joint's frame in the rest pose (canonical): the offsets below it are written in it
    frames = _joint_frames(rpos) if layout.joint_orient else np.broadcast_to(quat.conj(z), (24, 4))
    glob = quat.mul(quat.mul(w, quat.mul(grot, quat.conj(rg))), frames)            # (T, 24, 4)
    e = quat.mul(w, quat.conj(z))                                                   # the extra root
    names = [_name(layout, j) for j in range(24)]
    lines = ["HIERARCHY"]
    cols: list[np.ndarray] = []
    order_i = [0]

    def rot_cols(q: np.ndarray) -> tuple[str, np.ndarray]:
        order = layout.orders[order_i[0] % len(layout.orders)]
        order_i[0] += 1
        ang = Rotation.from_quat(q.reshape(-1, 4)).as_euler(order, degrees=True).reshape(q.shape[:-1] + (3,))
        return " ".join(f"{a}rotation" for a in order), ang

    def emit(j: int, depth: int) -> None:
        ind = "  " * depth
        p = smpl.PARENTS[j]
        off = s * quat.rotate(quat.conj(frames[p]) if p >= 0 else z, rpos[j] - (rpos[p] if p >= 0 else 0.0))
        kw = "ROOT" if (p < 0 and not layout.extra_root) else "JOINT"
        lines.extend([f"{ind}{kw} {names[j]}", f"{ind}{{", f"{ind}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}"])
        parent_g = glob[:, p] if p >= 0 else np.broadcast_to(e, (T, 4))
        loc = quat.mul(quat.conj(parent_g), glob[:, j])
        chans, ang = rot_cols(loc)
        if p < 0:
            trans = s * quat.rotate(quat.conj(e) if layout.extra_root else quat.identity(), quat.rotate(w, root))
            lines.append(f"{ind}  CHANNELS 6 Xposition Yposition Zposition {chans}")
            cols.append(np.concatenate((trans, ang), axis=1))
        elif layout.six_channels:
            lines.append(f"{ind}  CHANNELS 6 Xposition Yposition Zposition {chans}")
            cols.append(np.concatenate((np.broadcast_to(off, (T, 3)), ang), axis=1))
        else:
            lines.append(f"{ind}  CHANNELS 3 {chans}")
            cols.append(ang)
        kids = smpl.children(j)
        for k in kids:
            emit(k, depth + 1)
        if not kids:
            end = f"{0.05 * s:.4f} 0 0" if layout.joint_orient else f"0 {0.05 * s:.4f} 0"
            lines.extend([f"{ind}  End Site", f"{ind}  {{", f"{ind}    OFFSET {end}", f"{ind}  }}"])
        lines.append(f"{ind}}}")

    if layout.extra_root:
        lines.extend([f"ROOT {layout.extra_root}", "{", "  OFFSET 0 0 0"])
        chans, ang = rot_cols(np.broadcast_to(e, (T, 4)).copy())
        lines.append(f"  CHANNELS 6 Xposition Yposition Zposition {chans}")
        cols.append(np.concatenate((np.zeros((T, 3)), ang), axis=1))
        emit(0, 1)
        lines.append("}")
    else:
        emit(0, 0)
    data = np.concatenate(cols, axis=1)
    lines += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / layout.fps:.8f}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in data]
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


def truth(root: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Ground-truth SMPL global rotations (T, 24, 4)."""
    return fk.forward_kinematics(root, local)[1]
