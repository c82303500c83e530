"""Write small HDM05-style folders for the loader tests: ``<actor>/HDM_<actor>.asf`` and
``<actor>/HDM_<actor>_<class>_<take>_<fps>.amc`` in CMU's ASF/AMC dialect (``length 0.45``,
degrees), with what the real files have that CMU's do not: a Latin-1 path in the AMC's
first line, CRLF line ends, and a MANIFEST.json (actor, class, take, path, asf, fps, frames).

The skeleton is CMU's bone set (no fingers), y up, facing +z, left = +x, about 1.5 m from
ankle to head; each actor's bones are scaled a little so the ASF files differ.  Poses are
AMC dof values in degrees; ``pose`` builds them from a few named joint angles.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

SCALE_M = 0.0254 / 0.45          # metres per ASF length unit ("length 0.45": inches / 0.45)
# bone, parent, vector from the bone's start to its end (m, rest pose), dof
BONES: tuple[tuple[str, str, tuple[float, float, float], tuple[str, ...]], ...] = (
    ("lhipjoint", "root", (0.09, -0.09, 0.0), ()),
    ("lfemur", "lhipjoint", (0.0, -0.42, 0.0), ("rx", "ry", "rz")),
    ("ltibia", "lfemur", (0.0, -0.40, 0.0), ("rx",)),
    ("lfoot", "ltibia", (0.0, -0.05, 0.12), ("rx", "rz")),
    ("ltoes", "lfoot", (0.0, 0.0, 0.05), ("rx",)),
    ("rhipjoint", "root", (-0.09, -0.09, 0.0), ()),
    ("rfemur", "rhipjoint", (0.0, -0.42, 0.0), ("rx", "ry", "rz")),
    ("rtibia", "rfemur", (0.0, -0.40, 0.0), ("rx",)),
    ("rfoot", "rtibia", (0.0, -0.05, 0.12), ("rx", "rz")),
    ("rtoes", "rfoot", (0.0, 0.0, 0.05), ("rx",)),
    ("lowerback", "root", (0.0, 0.12, 0.0), ("rx", "ry", "rz")),
    ("upperback", "lowerback", (0.0, 0.12, 0.0), ("rx", "ry", "rz")),
    ("thorax", "upperback", (0.0, 0.20, 0.0), ("rx", "ry", "rz")),
    ("lowerneck", "thorax", (0.0, 0.05, 0.0), ("rx", "ry", "rz")),
    ("upperneck", "lowerneck", (0.0, 0.05, 0.0), ("rx", "ry", "rz")),
    ("head", "upperneck", (0.0, 0.10, 0.0), ("rx", "ry", "rz")),
    ("lclavicle", "thorax", (0.16, 0.02, 0.0), ("ry", "rz")),
    ("lhumerus", "lclavicle", (0.27, 0.0, 0.0), ("rx", "ry", "rz")),
    ("lradius", "lhumerus", (0.25, 0.0, 0.0), ("rx",)),
    ("lwrist", "lradius", (0.04, 0.0, 0.0), ("ry",)),
    ("lhand", "lwrist", (0.08, 0.0, 0.0), ("rx", "rz")),
    ("rclavicle", "thorax", (-0.16, 0.02, 0.0), ("ry", "rz")),
    ("rhumerus", "rclavicle", (-0.27, 0.0, 0.0), ("rx", "ry", "rz")),
    ("rradius", "rhumerus", (-0.25, 0.0, 0.0), ("rx",)),
    ("rwrist", "rradius", (-0.04, 0.0, 0.0), ("ry",)),
    ("rhand", "rwrist", (-0.08, 0.0, 0.0), ("rx", "rz")),
)
FIRST_LINE = "#!OML:ASF X:\\für Bonn\\!DataBase\\Schäfer\\c3d\\{actor}.ASF"   # Latin-1 bytes on disk


def write_asf(path: Path, scale: float = 1.0, crlf: bool = True) -> Path:
    lines = ["# AST/ASF file generated for a test (HDM05-style)", ":version 1.10", ":name VICON", ":units",
             "  mass 1.0", "  length 0.45", "  angle deg", ":documentation", "   test skeleton", ":root",
             "   order TX TY TZ RX RY RZ", "   axis XYZ", "   position 0 0 0  ", "   orientation 0 0 0 ", ":bonedata"]
    for i, (name, _, vec, dof) in enumerate(BONES, start=1):
        v = np.asarray(vec) * scale
        n = float(np.linalg.norm(v))
        d = v / n
        lines += ["  begin", f"     id {i} ", f"     name {name}",
                  f"     direction {d[0]:.6f} {d[1]:.6f} {d[2]:.6f} ", f"     length {n / SCALE_M:.5f}  ",
                  "     axis 0 0 0  XYZ"]
        if dof:
            lines.append(f"    dof {' '.join(dof)}")
            lines.append("    limits " + "\n           ".join("(-180.0 180.0)" for _ in dof))
        lines.append("  end")
    kids: dict[str, list[str]] = {}
    for name, parent, _, _ in BONES:
        kids.setdefault(parent, []).append(name)
    lines += [":hierarchy", "  begin"] + [f"    {p} {' '.join(c)}" for p, c in kids.items()] + ["  end"]
    _write(path, lines, crlf, "ascii")
    return path


def pose(frames: int, seed: int = 0, knee_deg: float = 0.0, bend_deg: np.ndarray | float = 0.0,
         jitter_deg: float = 5.0) -> dict[str, np.ndarray]:
    """AMC values per bone (T, n_dof) (root: (T, 6), units / degrees): a person standing
    at the origin, arms down, with small random joint angles, the left knee bent ``knee_deg`` and the
    lower back bent forward ``bend_deg`` (a scalar or one value per frame)."""
    rng = np.random.default_rng(seed)
    out: dict[str, np.ndarray] = {}
    root = np.zeros((frames, 6))
    root[:, 1] = 0.92 / SCALE_M
    root[:, :3] += np.linspace(0, 1, frames)[:, None] * rng.normal(0, 0.1, 3) / SCALE_M
    root[:, 3:] = rng.normal(0, jitter_deg, 3) * np.linspace(0.5, 1.0, frames)[:, None]
    out["root"] = root
    for name, _, _, dof in BONES:
        if dof:
            out[name] = rng.normal(0, jitter_deg, (1, len(dof))) * np.ones((frames, 1))
    out["lhumerus"][:, 2] += -75.0          # arms down, as people stand (not a T-pose frame)
    out["rhumerus"][:, 2] += 75.0
    out["ltibia"][:, 0] = knee_deg
    out["lowerback"][:, 0] = np.broadcast_to(bend_deg, (frames,))
    return out


def write_amc(path: Path, values: dict[str, np.ndarray], actor: str, crlf: bool = True,
              encoding: str = "latin-1") -> Path:
    frames = values["root"].shape[0]
    lines = [FIRST_LINE.format(actor=actor), ":FULLY-SPECIFIED", ":DEGREES"]
    order = ["root"] + [b for b, _, _, dof in BONES if dof]
    for t in range(frames):
        lines.append(str(t + 1))
        lines += [f"{b} " + " ".join(f"{v:.6g}" for v in values[b][t]) for b in order]
    _write(path, lines, crlf, encoding)
    return path


def _write(path: Path, lines: list[str], crlf: bool, encoding: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(("\r\n" if crlf else "\n").join(lines + [""]).encode(encoding))


def folder(root: Path, actors: dict[str, dict[str, int]], frames: int = 48, fps: int = 120,
           manifest: bool = True) -> list[dict]:
    """An HDM05-style folder: ``actors`` = {actor: {class: takes}}; returns the manifest
    records (written to MANIFEST.json when ``manifest``)."""
    recs = []
    for a, (actor, classes) in enumerate(actors.items()):
        write_asf(root / actor / f"HDM_{actor}.asf", scale=1.0 + 0.04 * a)
        take = 0
        for cls, takes in classes.items():
            for _ in range(takes):
                take += 1
                rel = f"{actor}/HDM_{actor}_{cls}_{take:03d}_{fps}.amc"
                write_amc(root / rel, pose(frames, seed=100 * a + take), actor)
                recs.append({"actor": actor, "class": cls, "take": take, "path": rel,
                             "asf": f"{actor}/HDM_{actor}.asf", "fps": fps, "frames": frames})
    if manifest:
        (root / "MANIFEST.json").write_text(json.dumps(recs, indent=1))
    return recs


def truncate(path: Path) -> Path:
    """Cut an AMC file in the middle of a frame (a broken download)."""
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) * 2 // 3])
    return path
