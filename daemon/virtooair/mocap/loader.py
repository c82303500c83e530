"""Find motions in a folder, parse them, retarget to SMPL and resample.

Works on this project's partial copies (``MANIFEST.json``), a full CMU ``allasfamc``
download (``subjects/SS/SS_TT.amc`` + ``SS.asf``), HDM05 (``<actor>/HDM_<actor>_<class>_
<take>_120.amc`` + ``HDM_<actor>.asf``), any folder of cgspeed BVH files, and any folder
of BVH files from elsewhere (Mixamo, LaFAN, game rigs, a ``--skeleton-map``).

Subjects (one number per person, for subject-wise splits): CMU-named files (``SS_TT.*``)
keep CMU's subject and trial (1–144); HDM05 actors have fixed numbers (``hdm05.SUBJECTS``,
1001–1005); every other file gets a pseudo subject per folder — or per actor, when a
manifest names one — from ``PSEUDO_SUBJECT_BASE`` up, so a folder of one actor's takes
stays one person.  HDM05 motions also carry their actor and motion class (``person``,
``motion_class``) for per-motion-type results.

A manifest lists the motions in order, one JSON record per motion with ``path`` (under
the folder) and optionally ``actor``, ``class``, ``take``, ``asf`` and ``fps``; without one
(or when it cannot be read: logged) the files are found by name.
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
from . import hdm05
from .asfamc import ASF_DEFAULT_FPS, load_asfamc
from .bvh import load_bvh
from .normalize import height, metres_per_unit, to_y_up
from .profiles import Profile, resolve_with
from .retarget import Retargeted, retarget, use_leading_tpose
from .source import MocapError, SourceMotion

log = logging.getLogger(__name__)
_ID = re.compile(r"^(\d+)_(\d+)")
GENERIC_SUBJECT_BASE = 1000       # every person not CMU's is numbered from here (CMU: 1–144)
PSEUDO_SUBJECT_BASE = 2000        # pseudo subjects (one per folder / actor); 1000–1999: named people (HDM05)


@dataclass
class MotionRef:
    path: Path
    motion_id: str                # "SS_TT"; other files: their path under the folder, no suffix
    subject: int
    trial: int
    asf: Path | None = None       # for .amc files
    cmu: bool = True              # CMU-named (subject/trial from the name)
    dataset: str | None = None    # a known data set's name ("hdm05"), None for CMU and other files
    person: str | None = None     # the actor's name where known (HDM05: bd, bk, mm, ...)
    motion_class: str | None = None   # HDM05's motion class, e.g. "squat1Reps"
    fps: float | None = None      # the frame rate the manifest or the file name states
    frames: int | None = None     # the frame count the manifest states (checked on load)

    def record(self, root: Path) -> dict:
        """What a split decides on (``training.split``): id, file under ``root``, subject,
        CMU-named, and the data set / person / motion class where known."""
        return {"id": self.motion_id, "file": self.path.relative_to(root).as_posix(), "subject": self.subject,
                "cmu": self.cmu, **self.labels()}

    def labels(self) -> dict[str, str]:
        return {k: v for k, v in (("dataset", self.dataset), ("person", self.person),
                                  ("motion_class", self.motion_class)) if v is not None}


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


def read_manifest(root: Path) -> list[dict] | None:
    """``root/MANIFEST.json``'s records (each with a string ``path``); None without one or
    when it cannot be used (logged: the files are then found by name)."""
    f = Path(root) / "MANIFEST.json"
    if not f.is_file():
        return None
    try:
        recs = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as e:
        log.warning("%s: cannot read (%s); finding the motions by file name", f, e)
        return None
    if not isinstance(recs, list) or not all(isinstance(r, dict) and isinstance(r.get("path"), str) for r in recs):
        log.warning("%s: not a list of records with a \"path\"; finding the motions by file name", f)
        return None
    inside = []
    for r in recs:
        p = Path(r["path"])
        if p.is_absolute() or ".." in p.parts:
            log.warning("%s: ignored the record of %s (not a path under the folder)", f, r["path"])
        else:
            inside.append(r)
    return inside


def _number(v: object) -> float | None:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) and v > 0 else None


def _named_ref(path: Path, root: Path, rec: dict) -> MotionRef | None:
    """An HDM05-named motion, or one whose manifest record names its actor; None otherwise.
    The manifest's fields win over the file name's."""
    name = hdm05.parse_name(path.stem)
    actor = rec.get("actor") if isinstance(rec.get("actor"), str) and rec.get("actor") else None
    if name is None and actor is None:
        return None
    actor = actor or (name.actor if name else None)
    cls = rec.get("class") if isinstance(rec.get("class"), str) else (name.motion_class if name else None)
    take_v = _number(rec.get("take"))
    take = int(take_v) if take_v is not None else (name.take if name else 0)
    fps = _number(rec.get("fps")) or (name.fps if name else None)
    frames_v = _number(rec.get("frames"))
    asf: Path | None = None
    if path.suffix.lower() == ".amc":
        if isinstance(rec.get("asf"), str):
            asf = root / rec["asf"]
        elif actor and path.with_name(hdm05.asf_name(actor)).is_file():
            asf = path.with_name(hdm05.asf_name(actor))
        else:
            asf = _asf_for(path, ())
    dataset = hdm05.DATASET if name is not None else None
    subject = hdm05.SUBJECTS.get(actor or "", 0) if dataset else 0
    return MotionRef(path, path.relative_to(root).with_suffix("").as_posix(), subject, take, asf, cmu=False,
                     dataset=dataset, person=actor, motion_class=cls, fps=fps,
                     frames=int(frames_v) if frames_v is not None else None)


def discover(root: Path, subjects: set[int] | None = None) -> list[MotionRef]:
    """Every .amc / .bvh motion under root (MANIFEST.json order when present, else sorted).

    ``subjects`` filters CMU-named motions only; other files are always listed."""
    root = Path(root)
    records = read_manifest(root)
    if records is not None:
        listed = [(root / r["path"], r) for r in records]
    else:
        listed = [(p, {}) for p in sorted(p for p in root.rglob("*") if p.suffix.lower() in (".amc", ".bvh"))]
    refs: list[MotionRef] = []
    pseudo: dict[object, int] = {}      # folder (or actor) → pseudo subject
    takes: dict[object, int] = {}
    for p, rec in listed:
        r = _ref_for(p)
        if r is None:
            r = _named_ref(p, root, rec)
            if r is not None and r.subject == 0:        # an actor no table numbers: a pseudo subject per actor
                r.subject = PSEUDO_SUBJECT_BASE + pseudo.setdefault(("actor", r.person), len(pseudo))
        if r is None:
            key: object = p.parent
            rank = pseudo.setdefault(key, len(pseudo))
            trial = takes[key] = takes.get(key, 0) + 1
            asf = _asf_for(p, ()) if p.suffix.lower() == ".amc" else None
            r = MotionRef(p, p.relative_to(root).with_suffix("").as_posix(), PSEUDO_SUBJECT_BASE + rank, trial,
                          asf, cmu=False)
        elif subjects is not None and r.cmu and r.subject not in subjects:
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
    fps = ref.fps or (fps_index.get((ref.subject, ref.trial)) if ref.cmu else None)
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
    if ref.frames is not None and src.frames != ref.frames:
        src.notes.append(f"{src.frames} frames where the manifest lists {ref.frames}")
        log.warning("%s: %d frames where the manifest lists %d", ref.path, src.frames, ref.frames)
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
             limit: int | None = None, options: ImportOptions = DEFAULT_IMPORT,
             refs: list[MotionRef] | None = None) -> Iterator[Motion]:
    """Yield retargeted motions (``refs``: these of ``discover(root)``, else all of ``subjects``);
    unusable files are skipped and recorded in ``report``."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"mocap folder {root} does not exist")
    report = report if report is not None else LoadReport()
    fps_index = read_index(root)
    refs = discover(root, subjects) if refs is None else refs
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
