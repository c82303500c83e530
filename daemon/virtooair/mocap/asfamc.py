"""CMU ASF skeleton + AMC motion reader with forward kinematics.

Conventions of the CMU viewer: a bone's global rotation is
``G = G_parent · C · M · C⁻¹`` where C comes from the ASF ``axis`` line and M from the
AMC dof values, both as Rz·Ry·Rx (the ``XYZ`` order); the bone's end is its start plus
``length · G · direction`` (direction in rest world coordinates).  The frame rate is not
stored in the files (CMU: 120 fps unless index.csv says otherwise).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core import quat
from .source import MocapError, SourceMotion, check_finite, euler_to_quat, read_text

ASF_DEFAULT_FPS = 120.0


@dataclass
class AsfBone:
    name: str
    direction: np.ndarray
    length: float
    axis_q: np.ndarray            # C as a quaternion
    dof: tuple[str, ...]


@dataclass
class AsfSkeleton:
    path: Path
    bones: dict[str, AsfBone]
    parent: dict[str, str]        # bone -> parent ("root" for the first level)
    order: list[str]              # bones in topological order (parents first)
    root_order: tuple[str, ...]   # e.g. ("tx", "ty", "tz", "rx", "ry", "rz")
    root_axis_q: np.ndarray
    length_scale: float           # file units → metres


def _axis_quat(vals: list[float], order: str, path: Path) -> np.ndarray:
    order = order.lower()
    if sorted(order) != ["x", "y", "z"]:
        raise MocapError(f"{path}: bad axis order {order!r}")
    # "XYZ" means rotate about x first: R = Rz Ry Rx.
    angles = dict(zip(order, vals, strict=True))
    rev = order[::-1]
    return euler_to_quat(np.array([angles[a] for a in rev]), rev)


def read_asf(path: Path) -> AsfSkeleton:
    path = Path(path)
    text = read_text(path)
    section = ""
    bones: dict[str, AsfBone] = {}
    parent: dict[str, str] = {}
    root_order: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
    root_axis = np.array([0.0, 0.0, 0.0, 1.0])
    length_unit = 1.0
    cur: dict[str, Any] = {}  # the bone being read: name, direction, length, axis, dof
    try:
        for raw in text.split("\n"):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            if line.startswith(":"):
                parts = line.split()
                section = parts[0][1:].lower()
                continue
            tok = line.split()
            key = tok[0].lower()
            if section == "units" and key == "length":
                length_unit = float(tok[1])
            elif section == "root":
                if key == "order":
                    root_order = tuple(t.lower() for t in tok[1:])
                elif key == "axis":
                    root_axis = _axis_quat([0.0, 0.0, 0.0], tok[1], path)
            elif section == "bonedata":
                if key == "begin":
                    cur = {"dof": ()}
                elif key == "end":
                    name = str(cur["name"])
                    bones[name] = AsfBone(name, np.asarray(cur["direction"], float), float(cur["length"]),
                                          np.asarray(cur["axis"]), tuple(cur["dof"]))
                elif key == "name":
                    cur["name"] = tok[1]
                elif key == "direction":
                    cur["direction"] = [float(v) for v in tok[1:4]]
                elif key == "length":
                    cur["length"] = float(tok[1])
                elif key == "axis":
                    cur["axis"] = _axis_quat([float(v) for v in tok[1:4]], tok[4], path)
                elif key == "dof":
                    cur["dof"] = tuple(t.lower() for t in tok[1:])
            elif section == "hierarchy":
                if key in ("begin", "end"):
                    continue
                for child in tok[1:]:
                    parent[child] = tok[0]
    except (KeyError, ValueError, IndexError) as e:
        raise MocapError(f"{path}: malformed ASF ({e})") from e
    if not bones or not parent:
        raise MocapError(f"{path}: no bones or no hierarchy in the ASF file")
    order: list[str] = []
    frontier = ["root"]
    while frontier:
        p = frontier.pop(0)
        kids = [c for c, pp in parent.items() if pp == p]
        order.extend(kids)
        frontier.extend(kids)
    missing = [b for b in order if b not in bones]
    if missing:
        raise MocapError(f"{path}: hierarchy names unknown bones {missing}")
    # CMU "length 0.45": values are inches / 0.45.
    scale = 0.0254 / length_unit
    return AsfSkeleton(path, bones, parent, order, root_order, root_axis, scale)


def read_amc(path: Path, skel: AsfSkeleton) -> dict[str, np.ndarray]:
    """Per-bone (T, n_dof) values (root: (T, 6)).  Incomplete frames → MocapError."""
    path = Path(path)
    lines = read_text(path).split("\n")
    frames: list[dict[str, list[float]]] = []
    cur: dict[str, list[float]] | None = None
    try:
        for raw in lines:
            line = raw.strip()
            if not line or line[0] in "#:":
                continue
            tok = line.split()
            if len(tok) == 1 and tok[0].isdigit():
                cur = {}
                frames.append(cur)
                continue
            if cur is None:
                raise MocapError(f"{path}: data before the first frame number")
            cur[tok[0]] = [float(v) for v in tok[1:]]
    except ValueError as e:
        raise MocapError(f"{path}: non-numeric value ({e})") from e
    if not frames:
        raise MocapError(f"{path}: no frames")
    need = {b: len(skel.bones[b].dof) for b in skel.order if skel.bones[b].dof}
    need["root"] = len(skel.root_order)
    out = {b: np.empty((len(frames), n)) for b, n in need.items()}
    for i, fr in enumerate(frames):
        for b, n in need.items():
            v = fr.get(b)
            if v is None or len(v) != n:
                raise MocapError(f"{path}: frame {i + 1} of {len(frames)} is incomplete "
                                 f"(bone {b!r}{' missing' if v is None else f' has {len(v)} values, expected {n}'})"
                                 " — truncated file?")
            out[b][i] = v
    for b, vals in out.items():
        check_finite(path, vals, f"values for {b!r}")
    return out


def load_asfamc(amc_path: Path, asf_path: Path, fps: float = ASF_DEFAULT_FPS) -> SourceMotion:
    """Parse and run FK; joints are "root" + bones, each joint at its bone's start."""
    skel = read_asf(asf_path)
    data = read_amc(amc_path, skel)
    t = data["root"].shape[0]
    ro = skel.root_order
    ti = [ro.index(a) for a in ("tx", "ty", "tz")]
    rot_axes = [a[1] for a in ro if a.startswith("r")]
    rvals = data["root"][:, [ro.index("r" + a) for a in rot_axes]]
    # Rotation applied about the first-listed axis first.
    m_root = euler_to_quat(rvals[:, ::-1], "".join(rot_axes)[::-1])
    g_root = quat.mul(quat.mul(skel.root_axis_q, m_root), quat.conj(skel.root_axis_q))
    root_pos = data["root"][:, ti] * skel.length_scale

    names = ("root",) + tuple(skel.order)
    idx = {n: i for i, n in enumerate(names)}
    parents = (-1,) + tuple(idx[skel.parent[b]] for b in skel.order)

    def run(zero: bool) -> tuple[np.ndarray, np.ndarray]:
        n = 1 if zero else t
        pos = np.empty((n, len(names), 3))
        rot = np.empty((n, len(names), 4))
        end = np.empty((n, len(names), 3))
        pos[:, 0] = 0.0 if zero else root_pos
        rot[:, 0] = quat.identity((n,)) if zero else g_root
        end[:, 0] = pos[:, 0]
        for b in skel.order:
            i, p = idx[b], idx[skel.parent[b]]
            bone = skel.bones[b]
            if bone.dof and not zero:
                vals = {a[1]: data[b][:, k] for k, a in enumerate(bone.dof)}
                ang = np.stack([vals.get(a, np.zeros(n)) for a in "zyx"], axis=-1)
                m = euler_to_quat(ang, "zyx")
                local = quat.mul(quat.mul(bone.axis_q, m), quat.conj(bone.axis_q))
                rot[:, i] = quat.mul(rot[:, p], local)
            else:
                rot[:, i] = rot[:, p]
            pos[:, i] = end[:, p]
            end[:, i] = pos[:, i] + quat.rotate(rot[:, i], bone.direction * bone.length * skel.length_scale)
        return pos, rot

    pos, rot = run(False)
    rpos, rrot = run(True)
    return SourceMotion(Path(amc_path), "asfamc", names, parents, pos, rot, rpos[0], rrot[0], fps)
