"""The common form every parser produces: global joint positions and rotations.

Parsers differ in how local rotations are composed, so they hand the retargeter
world-space results (y up, the rest pose faces +z, character's left = +x in every CMU
flavour).  Rotations are relative to each parser's zero pose.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core import quat

_AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


class MocapError(ValueError):
    """A mocap file that cannot be used; the message names the file and the reason."""


@dataclass
class SourceMotion:
    """One parsed motion in its own skeleton's joints.

    positions: (T, J, 3) global joint positions (file units); rotations: (T, J, 4)
    global joint rotations (identity = the file's zero pose).  ``ref_positions`` /
    ``ref_rotations`` (J, 3) / (J, 4) are the pose used as the T-pose reference for
    retargeting (``retarget.use_leading_tpose``: a given or leading T-pose frame, else the
    zero pose, else — rigs with joint orients, whose zero pose is no body — the first frame).
    """

    path: Path
    fmt: str                      # "asfamc" or "bvh"
    names: tuple[str, ...]
    parents: tuple[int, ...]
    positions: np.ndarray
    rotations: np.ndarray
    ref_positions: np.ndarray
    ref_rotations: np.ndarray
    fps: float
    dropped_tpose: bool = False
    notes: list[str] = field(default_factory=list)

    def index(self, name: str) -> int:
        return self.names.index(name)

    @property
    def frames(self) -> int:
        return int(self.positions.shape[0])


def euler_to_quat(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic rotation product in the listed order: order "zyx" → Rz · Ry · Rx.

    ``angles_deg`` (..., len(order)) in degrees, matching ``order`` position by position
    (the BVH CHANNELS / ASF dof convention).
    """
    angles = np.deg2rad(np.asarray(angles_deg, dtype=np.float64))
    q = quat.identity(angles.shape[:-1])
    for k, ax in enumerate(order.lower()):
        q = quat.mul(q, quat.from_axis_angle(_AXES[ax], angles[..., k]))
    return q


def read_text(path: Path) -> str:
    """A mocap file's text with LF line ends; unreadable -> MocapError naming it.

    UTF-8 (a byte-order mark dropped), else Latin-1, which decodes every byte: HDM05's
    AMC files carry a Latin-1 path in their first line.  CRLF (HDM05, Windows exports) and
    lone CR line ends become LF, so parsers split on LF alone — ``str.splitlines``
    would also break at characters such as U+0085 that Latin-1 text can hold."""
    try:
        raw = Path(path).read_bytes()
    except OSError as e:
        raise MocapError(f"{path}: cannot read ({e})") from e
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return text.replace("\r\n", "\n").replace("\r", "\n")


def check_finite(path: Path, values: np.ndarray, what: str) -> None:
    if not np.all(np.isfinite(values)):
        bad = int(np.argmax(~np.isfinite(values).reshape(values.shape[0], -1).all(axis=1)))
        raise MocapError(f"{path}: NaN/inf {what} (first at frame {bad + 1})")
