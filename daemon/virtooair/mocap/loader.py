"""Find motions in a folder, parse them, retarget to SMPL and resample.

Works on this project's partial copy (``MANIFEST.json``), a full CMU ``allasfamc``
download (``subjects/SS/SS_TT.amc`` + ``SS.asf``), any folder of cgspeed BVH files, and
any folder of BVH files from elsewhere (Mixamo, LaFAN, game rigs, a ``--skeleton-map``).
CMU-named files (``SS_TT.*``) keep CMU's subject and trial; every other file gets a
pseudo subject per folder (``GENERIC_SUBJECT_BASE`` + the folder's rank), so a folder
of one actor's takes stays one person in subject-wise splits.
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
from typing import Final

import numpy as np

from ..core import quat
from .asfamc import ASF_DEFAULT_FPS, load_asfamc
from .bvh import load_bvh
from .normalize import height, metres_per_unit, to_y_up
from .profiles import Profile, resolve_with
from .retarget import Retargeted, retarget, use_leading_tpose
from .source import MocapError, SourceMotion

log = logging.getLogger(__name__)
_ID = re.compile(r"^(\d+)_(\d+)")
GENERIC_SUBJECT_BASE = 1000       # above every CMU subject number


@dataclass
class MotionRef:
    path: Path
    motion_id: str                # "SS_TT"; other files: their path under the folder, no suffix
    subject: int
    trial: int
    asf: Path | None = None       # for .amc files
    cmu: bool = True              # CMU-named (subject/trial from the name)


@dataclass
class Motion:
    ref: MotionRef
    flavour: str                  # the skeleton profile's name
    source_fps: float
    data: Retargeted              # at the loader's target rate
    dropped_tpose: bool
    notes: list[str] = field(default_factory=list)
    height_m: float | None = None   # the source skeleton's reference-pose height (None: units unknown)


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


def _asf_for(path: Path, names: tuple[str, ...]) -> Path | None:
    for cand in (path.with_name(f"{n}.asf") for n in names):
        if cand.is_file():
            return cand
    found = sorted(path.parent.glob("*.asf"))
    return found[0] if len(found) == 1 else None


def _ref_for(path: Path) -> MotionRef | None:
    """A CMU-named motion's reference; None for other names."""
    m = _ID.match(path.stem)
    if not m:
        return None
    subj, trial = int(m.group(1)), int(m.group(2))
    asf = _asf_for(path, (m.group(1), f"{subj:02d}")) if path.suffix.lower() == ".amc" else None
    return MotionRef(path, f"{subj:02d}_{trial:02d}", subj, trial, asf)


def discover(root: Path, subjects: set[int] | None = None) -> list[MotionRef]:
    """Every .amc / .bvh motion under root (MANIFEST.json order when present, else sorted).

    ``subjects`` filters CMU-named motions only; other files are always listed."""
    root = Path(root)
    manifest = root / "MANIFEST.json"
    if manifest.is_file():
        paths = [root / r["path"] for r in json.loads(manifest.read_text())]
    else:
        paths = sorted(p for p in root.rglob("*") if p.suffix.lower() in (".amc", ".bvh"))
    refs: list[MotionRef] = []
    folders: dict[Path, int] = {}
    takes: dict[Path, int] = {}
    for p in paths:
        r = _ref_for(p)
        if r is None:
            rank = folders.setdefault(p.parent, len(folders))
            trial = takes[p.parent] = takes.get(p.parent, 0) + 1
            asf = _asf_for(p, ()) if p.suffix.lower() == ".amc" else None
            r = MotionRef(p, p.relative_to(root).with_suffix("").as_posix(), GENERIC_SUBJECT_BASE + rank, trial,
                          asf, cmu=False)
        elif subjects is not None and r.subject not in subjects:
            continue
        refs.append(r)
    return refs


def has_cmu_layout(refs: list[MotionRef]) -> bool:
    """Whether a folder's motions are CMU-named (subject splits apply)."""
    return any(r.cmu for r in refs)


def resample(data: Retargeted, fps: float) -> Retargeted:
    """Slerp local rotations / lerp root to ``fps`` (no-op when already there)."""
    n = data.local.shape[0]
    if abs(data.fps - fps) < 1e-5 * fps or n < 2:        # header frame times are rounded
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


@dataclass(frozen=True)
class ImportOptions:
    """How to read files that are not CMU's: a skeleton map instead of auto-detection,
    units instead of detecting them from the skeleton's height, and the frame that holds
    the rig's T-pose (the retarget reference; 0 = the first) instead of looking for one."""
    skeleton_map: Profile | None = None
    units: str | None = None
    tpose_frame: int | None = None

    def key(self) -> str:
        m = self.skeleton_map
        key = f"map={(m.name, sorted(m.candidates.items())) if m else ''} units={self.units}"
        # only when given, so the keys (and caches) of imports without one stay as they were
        return key + (f" tpose={self.tpose_frame}" if self.tpose_frame is not None else "")


DEFAULT_IMPORT: Final = ImportOptions()


def load_one(ref: MotionRef, fps_index: dict[tuple[int, int], float], target_fps: float,
             min_frames: int = 2, options: ImportOptions = DEFAULT_IMPORT) -> Motion:
    if not ref.cmu and ref.path.suffix.lower() == ".amc" and ref.asf is None:
        raise MocapError(f"{ref.path}: no single ASF skeleton file next to it")
    src = parse(ref, fps_index)
    prof = resolve_with(options.skeleton_map, src.names, str(ref.path))
    head = prof.source("head") or prof.source("neck") or prof.source("spine3")
    src = to_y_up(src, src.index(prof.source("pelvis") or ""), src.index(head or ""))
    src = use_leading_tpose(src, prof, options.tpose_frame)
    mpu = metres_per_unit(src, options.units)
    if src.frames < min_frames:
        raise MocapError(f"{ref.path}: {src.frames} frames, shorter than the window of {min_frames}")
    data = resample(retarget(src, prof), target_fps)
    if data.local.shape[0] < min_frames:
        raise MocapError(f"{ref.path}: {data.local.shape[0]} frames at {target_fps:g} fps, "
                         f"shorter than the window of {min_frames}")
    h = height(src) * mpu if mpu is not None else None
    return Motion(ref, prof.name, src.fps, data, src.dropped_tpose, src.notes, h)


def load_all(root: Path, subjects: set[int] | None = None, target_fps: float = 30.0,
             min_frames: int = 2, report: LoadReport | None = None,
             limit: int | None = None, options: ImportOptions = DEFAULT_IMPORT) -> Iterator[Motion]:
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
            m = load_one(ref, fps_index, target_fps, min_frames, options)
        except MocapError as e:
            report.skip(ref.path, str(e).removeprefix(f"{ref.path}: "))
            continue
        except (OSError, ValueError, IndexError) as e:   # a parser bug must not end the run
            report.skip(ref.path, f"unexpected {type(e).__name__}: {e}")
            continue
        report.loaded += 1
        yield m
