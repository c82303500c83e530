"""Write small synthetic BVH files (CMU bone names, amc2bvh style) for parser tests."""
from __future__ import annotations

from pathlib import Path

import numpy as np

# name, parent, offset (cm-ish units), left side mirrored for r*
_BONES = [
    ("root", None, (0, 0, 0)), ("lhipjoint", "root", (0, 0, 0)), ("lfemur", "lhipjoint", (9, -9, 0)),
    ("ltibia", "lfemur", (0, -42, 0)), ("lfoot", "ltibia", (0, -40, 0)), ("ltoes", "lfoot", (0, -5, 12)),
    ("rhipjoint", "root", (0, 0, 0)), ("rfemur", "rhipjoint", (-9, -9, 0)), ("rtibia", "rfemur", (0, -42, 0)),
    ("rfoot", "rtibia", (0, -40, 0)), ("rtoes", "rfoot", (0, -5, 12)),
    ("lowerback", "root", (0, 0, 0)), ("upperback", "lowerback", (0, 12, 0)), ("thorax", "upperback", (0, 12, 0)),
    ("lowerneck", "thorax", (0, 20, 0)), ("upperneck", "lowerneck", (0, 5, 0)), ("head", "upperneck", (0, 5, 0)),
    ("lclavicle", "thorax", (0, 20, 0)), ("lhumerus", "lclavicle", (16, 2, 0)), ("lradius", "lhumerus", (27, 0, 0)),
    ("lwrist", "lradius", (25, 0, 0)), ("lhand", "lwrist", (8, 0, 0)),
    ("rclavicle", "thorax", (0, 20, 0)), ("rhumerus", "rclavicle", (-16, 2, 0)), ("rradius", "rhumerus", (-27, 0, 0)),
    ("rwrist", "rradius", (-25, 0, 0)), ("rhand", "rwrist", (-8, 0, 0)),
]


def write_bvh(path: Path, frames: int = 20, seed: int = 0, tpose_first: bool = True, names=None,
              truncate: bool = False, nan: bool = False, frame_time: float = 1 / 120) -> Path:
    rng = np.random.default_rng(seed)
    ren = names or {}
    kids: dict[str | None, list[int]] = {}
    for i, (n, p, _) in enumerate(_BONES):
        kids.setdefault(p, []).append(i)
    lines: list[str] = ["HIERARCHY"]

    def emit(i: int, depth: int) -> None:
        n, p, off = _BONES[i]
        ind = "  " * depth
        lines.append(f"{ind}{'ROOT' if p is None else 'JOINT'} {ren.get(n, n)}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {off[0]} {off[1]} {off[2]}")
        ch = "Xposition Yposition Zposition Zrotation Yrotation Xrotation" if p is None else "Zrotation Xrotation Yrotation"
        lines.append(f"{ind}  CHANNELS {6 if p is None else 3} {ch}")
        if kids.get(n):
            for k in kids[n]:
                emit(k, depth + 1)
        else:
            lines.append(f"{ind}  End Site")
            lines.append(f"{ind}  {{")
            lines.append(f"{ind}    OFFSET 0 1 0")
            lines.append(f"{ind}  }}")
        lines.append(f"{ind}}}")

    emit(0, 0)
    n_ch = 6 + 3 * (len(_BONES) - 1)
    data = rng.normal(0, 20, size=(frames, n_ch))
    data[:, :3] = [0, 90, 0] + rng.normal(0, 5, size=(frames, 3))
    if tpose_first:
        data[0, 3:] = 0.0
    if nan:
        data[frames // 2, 10] = np.nan
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time:.7f}"]
    rows = [" ".join(f"{v:.5f}" for v in r) for r in data]
    if truncate:
        rows = rows[: frames - 3] + [rows[frames - 3][: len(rows[frames - 3]) // 2]]
    lines += rows
    path.write_text("\n".join(lines) + "\n")
    return path
