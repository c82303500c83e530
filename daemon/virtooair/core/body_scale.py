"""The user's skeleton from the calibration: the default SMPL body scaled to the measured
head height and arm span (issue 28, item 2).

Two numbers are all a T-pose calibration gives (``calibration``): the headset's height
above the floor and the controller-to-controller distance.  The model:

- ``height``: the whole body ×h, so that the scaled body's headset in the T-pose is at the
  measured height (the headset's mounting on the head, ``rig.HEAD_TO_HMD_POS``, is the
  device's and is not scaled; the pelvis stands h × ``smpl.PELVIS_HEIGHT`` above the floor);
- ``arm``: the arm bones from collar to hand (the collar→shoulder, upper-arm, forearm and
  hand offsets, both sides alike) ×a of the default body's (a replaces h there), so that
  the scaled body's T-pose span is exactly the measured one (the controller grip offsets,
  ``rig.WRIST_TO_CONTROLLER_POS``, are the device's).  The spine3→collar offset belongs to
  the torso (×h).

Both relations are linear in h and a (the T-pose is axis-aligned and left/right
symmetric), so the inverse is closed-form.  Proportions the two numbers cannot see (upper
arm against forearm, neck against legs) stay the default body's.

Without a usable head height (0 = unknown, or outside ``calibration.HEAD_HEIGHT_RANGE``)
h = 1; without a usable arm span a = h (the arms follow the height).  A factor within
``SNAP`` of 1 is exactly 1, so the default body's own calibration (as float32 on a tracker
sample, or measured by FK) gives the default offsets bit for bit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from ..calibration import ARM_SPAN_RANGE, HEAD_HEIGHT_RANGE
from . import rig, smpl

J = smpl.J
ARM_JOINTS: Final[tuple[int, ...]] = tuple(J[f"{s}_{n}"] for s in ("left", "right")
                                           for n in ("shoulder", "elbow", "wrist", "hand"))
"""Joints whose offsets (from their parents) the arm factor scales: collar→shoulder to wrist→hand."""
SNAP: Final[float] = 1e-6
"""|factor − 1| below this is the default body (float32 spans are good to ~1e-7)."""

_HMD_Y: Final[float] = float(rig.HEAD_TO_HMD_POS[1])      # headset above the head joint, T-pose
_GRIP_X: Final[float] = float(abs(rig.WRIST_TO_CONTROLLER_POS["left"][0]))
_REST: Final = smpl.REST_POSITIONS
# the default body's T-pose: head joint above the floor, and the x-extent of one arm split
# into the torso's part (spine3→collar) and the arm's (collar→wrist)
_HEAD_ABOVE_FLOOR: Final[float] = float(smpl.PELVIS_HEIGHT + _REST[J["head"], 1])
_COLLAR_X: Final[float] = float(_REST[J["left_collar"], 0])
_ARM_X: Final[float] = float(_REST[J["left_wrist"], 0] - _REST[J["left_collar"], 0])


@dataclass(frozen=True)
class BodyScale:
    """Factors on the default body: ``height`` (everything) and ``arm`` (``ARM_JOINTS``)."""
    height: float = 1.0
    arm: float = 1.0

    @property
    def is_default(self) -> bool:
        return self.height == 1.0 and self.arm == 1.0


DEFAULT: Final[BodyScale] = BodyScale()


def _snap(f: float) -> float:
    return 1.0 if abs(f - 1.0) < SNAP else f


def usable(value: float, bounds: tuple[float, float]) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value) and bounds[0] <= value <= bounds[1]


def from_calibration(arm_span: float, head_height: float) -> BodyScale:
    """The factors that give the default body this T-pose arm span and head height (m);
    unusable values (0 = unknown, NaN, outside the calibration's ranges) as described above.
    Within the ranges both factors stay in about [0.5, 1.7]: never zero, never NaN."""
    h = 1.0
    if usable(head_height, HEAD_HEIGHT_RANGE):
        # head height = h · (head joint above the floor) + the headset's mounting height
        h = _snap((float(head_height) - _HMD_Y) / _HEAD_ABOVE_FLOOR)
    a = h
    if usable(arm_span, ARM_SPAN_RANGE):
        # span = 2 (collar_x h + arm_x a + grip_x)
        a = _snap((0.5 * float(arm_span) - _GRIP_X - _COLLAR_X * h) / _ARM_X)
    return BodyScale(h, a)


def describe(scale: BodyScale) -> str:
    """What the solve makes of a calibration, for people (``virtooair calibrate``, doctor)."""
    if scale.is_default:
        return "solved on the default skeleton"
    return f"solved on the default skeleton scaled ×{scale.height:.3f} (arm bones ×{scale.arm:.3f})"


def offsets(scale: BodyScale) -> np.ndarray:
    """The scaled body's rest offsets (24, 3); the default body's own array values when
    ``scale`` is the default."""
    off = np.array(smpl.DEFAULT_OFFSETS, dtype=np.float64)
    if scale.is_default:
        return off
    off *= scale.height
    off[list(ARM_JOINTS)] = smpl.DEFAULT_OFFSETS[list(ARM_JOINTS)] * scale.arm
    return off


def standing_pelvis_height(offsets: np.ndarray) -> np.ndarray:
    """Pelvis height above the floor of bodies (..., 24, 3) standing straight: the default
    body's ``smpl.PELVIS_HEIGHT`` scaled by their pelvis→lowest-foot-joint drop (the sole
    below the foot joint grows with the leg)."""
    from .fk import rest_positions
    drop = -rest_positions(offsets)[..., [J["left_foot"], J["right_foot"]], 1].min(axis=-1)
    default_drop = -float(_REST[[J["left_foot"], J["right_foot"]], 1].min())
    return smpl.PELVIS_HEIGHT * drop / default_drop
