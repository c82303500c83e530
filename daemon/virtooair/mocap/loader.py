"""Find motions in a folder, parse them, retarget to SMPL and resample.

Works on this project's partial copy (``MANIFEST.json``), a full CMU ``allasfamc``
download (``subjects/SS/SS_TT.amc`` + ``SS.asf``) or any folder of cgspeed BVH files.
A file that cannot be used is reported (one line naming it and why), counted and
skipped; the run goes on.
"""
from __future__ import annotations

import csv
import json
import logging
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core import quat
from .asfamc import ASF_DEFAULT_FPS, load_asfamc
from .bvh import load_bvh
from .profiles import detect
from .retarget import Retargeted, retarget, use_leading_tpose
from .source import MocapError, SourceMotion

log = logging.getLogger(__name__)
_ID = re.compile(r"^(\d+)_(\d+)")


@dataclass
class MotionRef:
    path: Path
    motion_id: str                # "SS_TT"
    subject: int
    trial: int
    asf: Path | None = None       # for .amc files


@dataclass
class Motion:
    ref: MotionRef
    flavour: str
    source_fps: float
    data: Retargeted              # at the loader's target rate
    dropped_tpose: bool
    notes: list[str] = field(default_factory=list)


@dataclass
class LoadReport:
    loaded: int = 0
    skipped: list[tuple[str, str]] = field(default_factory=list)   # (file, reason)

    def skip(self, path: Path, reason: str) -> None:
        self.skipped.append((str(path), reason))
        log.warning("skipped %s: %s", path, reason)


def read_index(root: Path) -> dict[tuple[int, int], float]:
    """(subject, trial) → fps from CMU's index CSV, if one lies in or above ``root``."""
    for d in (root, *root.parents[:2]):
        for name in ("index.csv", "cmu-mocap-index-text.csv"):
            f = d / name
            if f.is_file():
                out: dict[tuple[int, int], float] = {}
                with f.open(newline="", errors="replace") as fh:
                    for row in csv.DictReader(fh):
                        try:
                            out[(int(row["Subject"]), int(row["Trial #"]))] = float(row["framerate"])
                        except (KeyError, ValueError, TypeError):
                            continue
                return out
    return {}


def _ref_for(path: Path) -> MotionRef | None:
    m = _ID.match(path.stem)
    if not m:
        return None
    subj, trial = int(m.group(1)), int(m.group(2))
    asf = None
    if path.suffix.lower() == ".amc":
        for cand in (path.with_name(f"{m.group(1)}.asf"), path.with_name(f"{subj:02d}.asf")):
            if cand.is_file():
                asf = cand
                break
        else:
            found = sorted(path.parent.glob("*.asf"))
            asf = found[0] if len(found) == 1 else None
    return MotionRef(path, f"{subj:02d}_{trial:02d}", subj, trial, asf)


def discover(root: Path, subjects: set[int] | None = None) -> list[MotionRef]:
    """Every .amc / .bvh motion under root (MANIFEST.json order when present)."""
    root = Path(root)
    manifest = root / "MANIFEST.json"
    if manifest.is_file():
        paths = [root / r["path"] for r in json.loads(manifest.read_text())]
    else:
        paths = sorted(p for p in root.rglob("*") if p.suffix.lower() in (".amc", ".bvh"))
    refs = []
    for p in paths:
        r = _ref_for(p)
        if r is not None and (subjects is None or r.subject in subjects):
            refs.append(r)
    return refs


def resample(data: Retargeted, fps: float) -> Retargeted:
    """Slerp local rotations / lerp root to ``fps`` (no-op when already there)."""
    n = data.local.shape[0]
    if abs(data.fps - fps) < 1e-6 or n < 2:
        return data
    duration = (n - 1) / data.fps
    t = np.arange(0.0, duration + 1e-9, 1.0 / fps) * data.fps
    i0 = np.clip(np.floor(t).astype(int), 0, n - 1)
    i1 = np.clip(i0 + 1, 0, n - 1)
    w = t - i0
    local = quat.canonical(quat.slerp(data.local[i0], data.local[i1], np.broadcast_to(w[:, None], i0.shape + (24,))))
    root = data.root[i0] * (1 - w[:, None]) + data.root[i1] * w[:, None]
    return Retargeted(local, root, fps, data.limb_error_deg, data.rest_align_error_deg)


def parse(ref: MotionRef, fps_index: dict[tuple[int, int], float]) -> SourceMotion:
    fps = fps_index.get((ref.subject, ref.trial))
    if ref.path.suffix.lower() == ".amc":
        if ref.asf is None:
            raise MocapError(f"{ref.path}: no ASF skeleton file next to it")
        return load_asfamc(ref.path, ref.asf, fps or ASF_DEFAULT_FPS)
    return load_bvh(ref.path, fps)


def load_one(ref: MotionRef, fps_index: dict[tuple[int, int], float], target_fps: float,
             min_frames: int = 2) -> Motion:
    src = parse(ref, fps_index)
    prof = detect(src.names, str(ref.path))
    src = use_leading_tpose(src, prof)
    if src.frames < min_frames:
        raise MocapError(f"{ref.path}: {src.frames} frames, shorter than the window of {min_frames}")
    data = resample(retarget(src, prof), target_fps)
    if data.local.shape[0] < min_frames:
        raise MocapError(f"{ref.path}: {data.local.shape[0]} frames at {target_fps:g} fps, "
                         f"shorter than the window of {min_frames}")
    return Motion(ref, prof.name, src.fps, data, src.dropped_tpose, src.notes)


def load_all(root: Path, subjects: set[int] | None = None, target_fps: float = 30.0,
             min_frames: int = 2, report: LoadReport | None = None,
             limit: int | None = None) -> Iterator[Motion]:
    """Yield retargeted motions; unusable files are skipped and recorded in ``report``."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"mocap folder {root} does not exist")
    report = report if report is not None else LoadReport()
    fps_index = read_index(root)
    refs = discover(root, subjects)
    if limit is not None:
        refs = refs[:limit]
    for ref in refs:
        try:
            m = load_one(ref, fps_index, target_fps, min_frames)
        except MocapError as e:
            report.skip(ref.path, str(e).removeprefix(f"{ref.path}: "))
            continue
        except (OSError, ValueError, IndexError) as e:   # a parser bug must not end the run
            report.skip(ref.path, f"unexpected {type(e).__name__}: {e}")
            continue
        report.loaded += 1
        yield m
