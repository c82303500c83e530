"""What `virtooair eval legs` measures beyond joint errors: jitter, foot skating, and the
motion type of a CMU motion (for the per-type breakdown).

* jitter: mean magnitude of the third time difference (jerk, m/s³) of the lower-body
  joint positions, reported as a ratio to the ground truth's own jerk over the same
  frames (1 = as smooth as the motion itself);
* foot skating: mean horizontal speed (cm/s) of an estimated foot (SMPL ``*_foot``)
  over the frames where the ground truth has that foot planted (within 5 cm of its
  lowest height in the stretch scored, and moving slower than 10 cm/s; `eval legs`
  scores each 10 s camera window on its own, so the lowest height is the window's);
* the user score (``user_score``): what a user sees in one number — leg error, jitter and
  skating, each divided by issue 27's target for it (knee 65 / foot 95 mm with the camera,
  jitter 1.5× the truth's, skating 8 cm/s) and the three terms added: 3 = every target just
  met, lower is better.  The default of ``[lower_body] with_camera`` is the row with the lower
  score, not the lower knee error;
* motion type from the CMU index description or HDM05's motion class: run, crouch-sit,
  turn, walk, stand, other (first match in that order).
"""
from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np

from ..core import smpl

LOWER_JOINTS = [0, *smpl.LOWER_BODY]
FEET = [smpl.J["left_foot"], smpl.J["right_foot"]]
PLANT_HEIGHT_M = 0.05
PLANT_SPEED_MS = 0.10
MOTION_TYPES = ("walk", "run", "crouch-sit", "turn", "stand", "other")
_TYPE_WORDS = (("run", r"\b(run|jog|sprint)"), ("crouch-sit", r"(crouch|sit|squat|kneel|stoop|bend|pick ?up)"),
               ("turn", r"\b(turn|spin|pivot)"), ("walk", r"\b(walk|step|march|stride)"),
               ("stand", r"\b(stand|idle|wait|talk|gesture|look)"))


SCORE_TARGETS = {"knee_mm": 65.0, "foot_mm": 95.0, "jitter": 1.5, "skate_cm_s": 8.0}


def user_score(knee_mm: float | None, foot_mm: float | None, jitter: float | None,
               skate_cm_s: float | None) -> float | None:
    """½ (knee / 65 + foot / 95) + jitter / 1.5 + skating / 8 (see the module docstring); None
    when a term is missing."""
    if None in (knee_mm, foot_mm, jitter, skate_cm_s):
        return None
    t = SCORE_TARGETS
    return (0.5 * (float(knee_mm) / t["knee_mm"] + float(foot_mm) / t["foot_mm"])  # type: ignore[arg-type]
            + float(jitter) / t["jitter"] + float(skate_cm_s) / t["skate_cm_s"])  # type: ignore[arg-type]


def jerk_sum(pos: np.ndarray, fps: float) -> tuple[float, int]:
    """(sum of |jerk| over frames and joints, count) of positions (T, J, 3)."""
    if len(pos) < 4:
        return 0.0, 0
    j = np.diff(pos, n=3, axis=0) * fps ** 3
    n = np.linalg.norm(j, axis=-1)
    return float(n.sum()), int(n.size)


def planted(gt: np.ndarray, fps: float) -> np.ndarray:
    """(T, 2) where the ground truth's feet (positions (T, 24, 3)) are planted: within
    ``PLANT_HEIGHT_M`` of the foot's lowest height in these T frames and slower than
    ``PLANT_SPEED_MS`` horizontally (frame 0 takes frame 1's speed)."""
    f = gt[:, FEET]
    low = f[:, :, 1].min(axis=0, keepdims=True)
    v = np.zeros(f.shape[:2])
    v[1:] = np.linalg.norm(np.diff(f[:, :, [0, 2]], axis=0), axis=-1) * fps
    v[0] = v[1] if len(v) > 1 else 0.0
    return (f[:, :, 1] - low < PLANT_HEIGHT_M) & (v < PLANT_SPEED_MS)


def foot_speed(pos: np.ndarray, fps: float) -> np.ndarray:
    """(T, 2) horizontal speed (m/s) of the feet of positions (T, 24, 3), frame 0 = frame 1."""
    f = pos[:, FEET][:, :, [0, 2]]
    v = np.zeros(f.shape[:2])
    if len(f) > 1:
        v[1:] = np.linalg.norm(np.diff(f, axis=0), axis=-1) * fps
        v[0] = v[1]
    return v


def motion_type(description: str) -> str:
    d = description.lower()
    for name, pat in _TYPE_WORDS:
        if re.search(pat, d):
            return name
    return "other"


def read_descriptions(data: Path) -> dict[str, str]:
    """motion id → description: CMU's index description ("SS_TT", from index.csv) and an
    HDM05 motion's class in words (``jogLeftCircle4StepsRstart`` → "jog left circle 4 steps
    rstart": run)."""
    from ..mocap import hdm05
    from ..mocap.loader import discover
    out = {r.motion_id: hdm05.class_words(r.motion_class) for r in discover(Path(data)) if r.motion_class}
    f = Path(data) / "index.csv"
    if not f.is_file():
        return out
    with f.open(newline="", encoding="utf-8", errors="replace") as fh:
        for row in csv.DictReader(fh):
            try:
                out[f"{int(row['Subject']):02d}_{int(row['Trial #']):02d}"] = row["Motion Description"]
            except (KeyError, ValueError):
                continue
    return out
