"""Put a parsed motion into SMPL's world convention and find its units.

Files differ in their up axis (y-up, z-up; an extra root joint may turn the body
upright) and in their units.  ``to_y_up`` rotates the whole motion so that the body's
mean up direction over its frames (pelvis → spine3/head, snapped to the nearest axis)
becomes +y; everything downstream (T-pose test, retarget, virtual devices) assumes y
up.  A take that bends to the floor or lies down for most of its frames (HDM05's
depositFloor, lieDownFloor) leans its mean toward a horizontal axis; when the reference
pose stands upright along another axis and the frames stand that way too for part of
the take, the reference pose's axis wins.  The facing direction need not be fixed here:
the retarget aligns the reference pose's own body frame, and training turns every frame
about y at random anyway.

Units: the reference pose's height (top joint above the lowest along y) against
human heights in m, cm, mm and inches.  Only the reported height depends on them: the
retarget scales the root by leg length onto the one default SMPL body.
"""
from __future__ import annotations

from typing import Final

import numpy as np

from ..core import quat
from .source import MocapError, SourceMotion

UNITS: Final[dict[str, float]] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
# Head-joint-over-lowest-joint heights of people from a child to a tall adult, in metres.
_HUMAN_M: Final = (0.75, 2.4)
_AXES: Final = np.eye(3)
_UPRIGHT_REF_COS: Final = float(np.cos(np.deg2rad(15.0)))     # a reference pose standing along an axis
_UPRIGHT_FRAME_COS: Final = float(np.cos(np.deg2rad(30.0)))   # a frame standing (people lean a little)
_UPRIGHT_FRAMES_MIN: Final = 0.05                              # of the frames, to trust the reference's axis


def snap_axis(v: np.ndarray) -> np.ndarray:
    """The signed coordinate axis nearest to ``v``."""
    k = int(np.argmax(np.abs(v)))
    return _AXES[k] * np.sign(v[k])


def _axis_name(axis: np.ndarray) -> str:
    k = int(np.argmax(np.abs(axis)))
    return f"{'-' if axis[k] < 0 else '+'}{'xyz'[k]}"


def up_axis(motion: SourceMotion, pelvis: int, top: int) -> tuple[np.ndarray, str | None]:
    """(the file's up axis, why it is not the frames' own when it is not).

    The mean pelvis→``top`` direction over the frames, snapped to an axis; the reference
    pose's when the frames lie down as often as they stand, or when they lean toward
    another axis on average but the reference pose stands upright (within 15°) along its
    own and so do at least 5 % of the frames (within 30°): a take that spends most of its
    time bent over or lying down.  A file whose rest pose lies down under a root that
    stands it up (z-up game exports) has no frame standing along the rest pose's axis,
    so its frames still decide."""
    d = motion.positions[:, top] - motion.positions[:, pelvis]
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    mean = d.mean(axis=0)
    ref = motion.ref_positions[top] - motion.ref_positions[pelvis]
    if np.linalg.norm(mean) < 0.5:
        return snap_axis(ref), None
    up = snap_axis(mean)
    ref_up = snap_axis(ref)
    if np.array_equal(up, ref_up) or ref @ ref_up < _UPRIGHT_REF_COS * np.linalg.norm(ref):
        return up, None
    standing = float(np.mean(d @ ref_up >= _UPRIGHT_FRAME_COS))
    if standing >= _UPRIGHT_FRAMES_MIN and mean @ ref_up > 0:
        return ref_up, (f"frames lean toward {_axis_name(up)} on average (bending or lying) but stand along "
                        f"the reference pose's {_axis_name(ref_up)} in {100 * standing:.0f} % of them: "
                        f"{_axis_name(ref_up)} is up")
    return up, None


def to_y_up(motion: SourceMotion, pelvis: int, top: int) -> SourceMotion:
    """Rotate the motion (frames and reference pose) so its up axis is +y (in place)."""
    up, why = up_axis(motion, pelvis, top)
    if why:
        motion.notes.append(why)
    if up[1] > 0.5:
        return motion
    w = quat.from_two_vectors(up, np.array([0.0, 1.0, 0.0])) if up[1] > -0.5 else \
        quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi)
    wc = quat.conj(w)
    motion.positions = quat.rotate(w, motion.positions)
    motion.rotations = quat.mul(quat.mul(w, motion.rotations), wc)
    motion.ref_positions = quat.rotate(w, motion.ref_positions)
    motion.ref_rotations = quat.mul(quat.mul(w, motion.ref_rotations), wc)
    motion.notes.append(f"{_axis_name(up)} up in the file: turned to +y")
    return motion


def height(motion: SourceMotion) -> float:
    """The reference pose's extent along y (file units)."""
    y = motion.ref_positions[:, 1]
    return float(y.max() - y.min())


def metres_per_unit(motion: SourceMotion, units: str | None = None) -> float | None:
    """``units`` when given (m, cm, mm, in, ft), else the unit in which the skeleton has a
    human height; None (noted) when none fits — the file's units are then its own
    (CMU's cgspeed BVH are in CMU's ASF length units)."""
    if units is not None:
        if units not in UNITS:
            raise MocapError(f"{motion.path}: unknown units {units!r} (known: {', '.join(UNITS)})")
        return UNITS[units]
    h = height(motion)
    fits = [u for u in ("m", "cm", "mm", "in") if _HUMAN_M[0] <= h * UNITS[u] <= _HUMAN_M[1]]
    if len(fits) == 1:
        return UNITS[fits[0]]
    if fits:        # cm and inches overlap at 75–94 units (a child in cm, a tall adult in inches)
        motion.notes.append(f"height {h:.4g} units fits {' and '.join(fits)}: took {fits[0]} (pass --units)")
        return UNITS[fits[0]]
    motion.notes.append(f"height {h:.4g} units is human in none of m, cm, mm, in: units unknown (pass --units)")
    return None
