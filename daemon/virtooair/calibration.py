"""Per-user body calibration (paper §3.2.2): arm span and head height from a T-pose.

"Arm span" is the controller-to-controller distance with the user in a T-pose (arms
level, palms down) — the quantity ``ik.features`` divides the head→hand vectors by and
that ``ik.features.default_arm_span()`` gives for the training skeleton.  "Head height"
is the headset's height above the floor in that T-pose.  With Vive trackers worn in the
T-pose, each driving tracker's mounting (its pose relative to the joint it is on, the body
taken as the default skeleton under the headset: ``fusion.trackers.tpose_offsets``) is
stored too (``tracker_offsets``; files without it load, the typical mounting is used), and
trackers whose role does not fit where they are (``fusion.trackers.role_problems``) are
reported.

The file is JSON (``FORMAT`` below), one per user, written atomically.  A live trigger
gesture (both triggers held ``HOLD_S`` in a T-pose, ``TriggerCalibrator``) measures a
new one while the daemon runs; ``virtooair calibrate`` does the same guided in a terminal.
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Final

import numpy as np

ARM_SPAN_RANGE: Final[tuple[float, float]] = (1.2, 2.3)
HEAD_HEIGHT_RANGE: Final[tuple[float, float]] = (0.9, 2.4)
FORMAT: Final[str] = "virtooair-calibration-1"
HOLD_S: Final[float] = 1.0

# T-pose test (metres): controllers level with each other, a little below the headset,
# far apart horizontally, and the headset between them.
_MAX_LEVEL_DIFF = 0.15
_BELOW_HMD = (-0.10, 0.55)      # hmd_y - controller_y must lie in this range
_MIN_SPAN = 1.0
_MAX_OFF_CENTRE = 0.25
_MAX_JITTER = 0.03              # spread of spans over the hold (the user must hold still)


class CalibrationError(ValueError):
    """A calibration file or measurement that cannot be used; the message says why and what to do."""


@dataclass
class Calibration:
    arm_span: float
    head_height: float
    user: str = "local"
    measured_at: str = ""
    source: str = ""
    samples: int = 0
    extra: dict = field(default_factory=dict)
    trackers: dict[str, dict] = field(default_factory=dict)
    """Tracker role -> its mounting {"pos": [x, y, z], "rot": [x, y, z, w]} in its joint's frame."""
    problems: list[str] = field(default_factory=list)
    """Implausible tracker roles seen when this was measured (reported, not stored)."""

    def validate(self, where: str = "calibration") -> Calibration:
        checks = (("arm span", self.arm_span, ARM_SPAN_RANGE,
                   "stand in a T-pose, arms straight and level, and calibrate again: `virtooair calibrate`"),
                  ("head height", self.head_height, HEAD_HEIGHT_RANGE,
                   "is the SteamVR floor set? run SteamVR room setup, then `virtooair calibrate`"))
        for what, value, (lo, hi), fix in checks:
            if not isinstance(value, (int, float)) or not math.isfinite(value) or not lo <= value <= hi:
                raise CalibrationError(f"{where}: {what} {value!r} m is outside {lo}–{hi} m ({fix})")
        return self


def default_path(user: str) -> Path:
    """$XDG_CONFIG_HOME/virtooair/calibration/<user>.json (~/.config when unset)."""
    base = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config")
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in user) or "local"
    return base / "virtooair" / "calibration" / f"{safe}.json"


def resolve_path(file: str, user: str) -> Path:
    return Path(file).expanduser() if file else default_path(user)


def load(path: Path) -> Calibration:
    """Read and validate a calibration file; every problem is a CalibrationError."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CalibrationError(f"calibration file {path} not found (run `virtooair calibrate`)") from None
    except (OSError, UnicodeDecodeError) as e:
        raise CalibrationError(f"calibration file {path}: cannot read it: {e}") from None
    except json.JSONDecodeError as e:
        raise CalibrationError(f"calibration file {path}: not valid JSON ({e}); delete it and run "
                               "`virtooair calibrate`") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CalibrationError(f"calibration file {path}: not a {FORMAT} file")
    try:
        cal = Calibration(arm_span=data["arm_span_m"], head_height=data["head_height_m"],
                          user=str(data.get("user", "local")), measured_at=str(data.get("measured_at", "")),
                          source=str(data.get("source", "")), samples=int(data.get("samples", 0)))
    except KeyError as e:
        raise CalibrationError(f"calibration file {path}: missing {e.args[0]}") from None
    except (TypeError, ValueError) as e:
        raise CalibrationError(f"calibration file {path}: {e}") from None
    if isinstance(cal.arm_span, bool) or isinstance(cal.head_height, bool):
        raise CalibrationError(f"calibration file {path}: arm_span_m / head_height_m must be numbers")
    cal.trackers = _load_tracker_offsets(data.get("tracker_offsets", {}), path)
    return cal.validate(f"calibration file {path}")


def save(cal: Calibration, path: Path) -> Path:
    """Validate, then write atomically (a crash never leaves half a file)."""
    cal.validate()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"format": FORMAT, "user": cal.user, "arm_span_m": round(float(cal.arm_span), 4),
           "head_height_m": round(float(cal.head_height), 4),
           "measured_at": cal.measured_at or time.strftime("%Y-%m-%dT%H:%M:%S%z"),
           "source": cal.source, "samples": cal.samples}
    if cal.trackers:
        doc["tracker_offsets"] = cal.trackers
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def _load_tracker_offsets(raw: object, path: Path) -> dict[str, dict]:
    from .fusion.trackers import ROLE_JOINT, Offset
    if not isinstance(raw, dict):
        raise CalibrationError(f"calibration file {path}: tracker_offsets must be an object (role -> offset)")
    out = {}
    for role, d in raw.items():
        if role not in ROLE_JOINT:
            raise CalibrationError(f"calibration file {path}: tracker_offsets: unknown role {role!r} "
                                   f"(one of {', '.join(ROLE_JOINT)})")
        try:
            out[role] = Offset.from_dict(d).to_dict()
        except ValueError as e:
            raise CalibrationError(f"calibration file {path}: tracker_offsets.{role}: {e}; run "
                                   "`virtooair calibrate` again") from None
    return out


def tracker_offsets(cal: Calibration | None) -> dict:
    """The calibration's tracker mountings as ``fusion.trackers.Offset`` by role (empty: none measured)."""
    from .fusion.trackers import Offset
    return {} if cal is None else {r: Offset.from_dict(d) for r, d in cal.trackers.items()}


def measure_trackers(cal: Calibration, hmd_pos: np.ndarray, hmd_rot: np.ndarray,
                     trackers: dict[str, np.ndarray], floor_y: float = 0.0) -> Calibration:
    """Add the trackers' mountings (poses x y z qx qy qz qw, taken in the same T-pose) and
    their role problems to ``cal``."""
    from .fusion.trackers import role_problems, tpose_offsets
    cal.trackers = {r: o.to_dict() for r, o in tpose_offsets(hmd_pos, hmd_rot, trackers, floor_y).items()}
    cal.problems = role_problems(hmd_pos, hmd_rot, trackers, floor_y)
    return cal


def tpose_problem(hmd_pos: np.ndarray, left_pos: np.ndarray, right_pos: np.ndarray) -> str | None:
    """None when the devices look like a T-pose, else what the user should change."""
    pts = np.stack((hmd_pos, left_pos, right_pos))
    if not np.all(np.isfinite(pts)):
        return "device positions are not finite"
    ly, ry, hy = left_pos[1], right_pos[1], hmd_pos[1]
    if abs(ly - ry) > _MAX_LEVEL_DIFF:
        return "hold both arms level"
    below = hy - 0.5 * (ly + ry)
    if below < _BELOW_HMD[0]:
        return "lower your arms to shoulder height"
    if below > _BELOW_HMD[1]:
        return "raise your arms to shoulder height"
    d = left_pos - right_pos
    if math.hypot(d[0], d[2]) < _MIN_SPAN:
        return "stretch your arms out sideways"
    mid = 0.5 * (left_pos + right_pos)
    if math.hypot(mid[0] - hmd_pos[0], mid[2] - hmd_pos[2]) > _MAX_OFF_CENTRE:
        return "stand straight with your head between your hands"
    return None


def measure(hmd: np.ndarray, left: np.ndarray, right: np.ndarray, user: str = "local",
            source: str = "") -> Calibration:
    """Calibration from samples taken during a T-pose hold: (n, 3) positions each.

    Medians over the hold, so a single glitched sample does not spoil it; a hold that
    moved more than a few centimetres is refused.
    """
    hmd, left, right = (np.asarray(a, dtype=np.float64).reshape(-1, 3) for a in (hmd, left, right))
    spans = np.linalg.norm(left - right, axis=-1)
    if spans.size == 0 or not np.all(np.isfinite(spans)):
        raise CalibrationError("no usable T-pose samples")
    if spans.max() - spans.min() > _MAX_JITTER:
        raise CalibrationError(f"the arms moved {100 * (spans.max() - spans.min()):.0f} cm during the hold; "
                               "hold still")
    cal = Calibration(arm_span=float(np.median(spans)), head_height=float(np.median(hmd[:, 1])), user=user,
                      measured_at=time.strftime("%Y-%m-%dT%H:%M:%S%z"), source=source, samples=int(spans.size))
    return cal.validate("measured calibration")


class TriggerCalibrator:
    """Both triggers held ``hold_s`` while in a T-pose → a new calibration.

    Feed every sample; ``feed`` returns a Calibration once per gesture (the triggers
    must be released before the next one counts), raises nothing: a failed attempt is
    reported through ``last_problem``.
    """

    def __init__(self, user: str = "local", source: str = "", hold_s: float = HOLD_S, floor_y: float = 0.0) -> None:
        self.user, self.source, self.hold_s, self.floor_y = user, source, hold_s, floor_y
        self._since: int | None = None
        self._buf: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._poses: list[tuple[np.ndarray | None, dict[str, np.ndarray]]] = []   # (hmd rot, trackers) per sample
        self._armed = True
        self.last_problem: str | None = None

    @property
    def holding(self) -> bool:
        return self._since is not None

    def reset(self) -> None:
        self._since = None
        self._buf.clear()
        self._poses.clear()

    def feed(self, t_ns: int, both_triggers: bool, hmd: np.ndarray | None, left: np.ndarray | None,
             right: np.ndarray | None, hmd_rot: np.ndarray | None = None,
             trackers: dict[str, np.ndarray] | None = None) -> Calibration | None:
        """``hmd_rot`` and ``trackers`` (role -> pose x y z qx qy qz qw): also measure the
        trackers' mountings."""
        if not both_triggers:
            self._armed = True
            self.reset()
            return None
        if not self._armed:
            return None
        if hmd is None or left is None or right is None:
            self.last_problem = "headset and both controllers must be tracked"
            self.reset()
            return None
        problem = tpose_problem(hmd, left, right)
        if problem is not None:
            self.last_problem = problem
            self.reset()
            return None
        if self._since is None:
            self._since = t_ns
        self._buf.append((np.array(hmd, float), np.array(left, float), np.array(right, float)))
        self._poses.append((None if hmd_rot is None else np.array(hmd_rot, float),
                            {r: np.array(p, float) for r, p in (trackers or {}).items()}))
        if (t_ns - self._since) * 1e-9 < self.hold_s:
            return None
        self._armed = False
        heads, lefts, rights = (np.stack(x) for x in zip(*self._buf, strict=True))
        hmd_rot, trk = self._poses[len(self._poses) // 2]
        # positions: medians over the hold (as the arm span); rotations: the middle sample
        roles = [k for k in trk if all(k in p[1] for p in self._poses)]
        trk = {k: np.concatenate((np.median([p[1][k][:3] for p in self._poses], axis=0), trk[k][3:7]))
               for k in roles}
        self.reset()
        try:
            cal = measure(heads, lefts, rights, self.user, self.source)
        except CalibrationError as e:
            self.last_problem = str(e)
            return None
        if hmd_rot is not None and trk:
            measure_trackers(cal, np.median(heads, axis=0), hmd_rot, trk, self.floor_y)
        self.last_problem = None
        return cal


def to_dict(cal: Calibration) -> dict:
    return asdict(cal)
