"""Where a Vive headset and controllers sit on an SMPL body (documented in proto/v1).

One definition used by the synthetic source, the IK training data and the live
upper-body stage, so that training signals and live signals agree.

- Headset: OpenVR's HMD frame looks along its -z, y up.  Its origin (between the
  displays) is ``HEAD_TO_HMD_POS`` from the SMPL head joint in the head joint's frame
  (SMPL faces +z), rotated 180 degrees about y so -z_hmd = +z_head.
- Controllers: the OpenVR controller ("raw" pose, HTC Vive wand / Index grip) frame
  points along its -z.  Held in a fist, it sits ``WRIST_TO_CONTROLLER_POS`` from the
  wrist joint in the wrist's frame and, in the T-pose with palms down, points forward
  (+z world): a 180-degree turn about y.
"""
from __future__ import annotations

from typing import Final

import numpy as np

from . import quat

_RY180: Final[np.ndarray] = np.array([0.0, 1.0, 0.0, 0.0])

HEAD_TO_HMD_POS: Final[np.ndarray] = np.array([0.0, 0.05, 0.11])
HEAD_TO_HMD_ROT: Final[np.ndarray] = _RY180
WRIST_TO_CONTROLLER_POS: Final[dict[str, np.ndarray]] = {
    "left": np.array([0.09, -0.02, 0.03]),
    "right": np.array([-0.09, -0.02, 0.03]),
}
WRIST_TO_CONTROLLER_ROT: Final[dict[str, np.ndarray]] = {"left": _RY180, "right": _RY180}


def attach(joint_pos: np.ndarray, joint_rot: np.ndarray, off_pos: np.ndarray,
           off_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pose of a device rigidly attached to a joint: (position, quaternion)."""
    return joint_pos + quat.rotate(joint_rot, off_pos), quat.normalize(quat.mul(joint_rot, off_rot))


def detach(dev_pos: np.ndarray, dev_rot: np.ndarray, off_pos: np.ndarray,
           off_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of ``attach``: joint pose from a measured device pose."""
    jrot = quat.normalize(quat.mul(dev_rot, quat.conj(off_rot)))
    return dev_pos - quat.rotate(jrot, off_pos), jrot


def default_head_height() -> float:
    """Headset height above the floor of the default body in a T-pose (m): what the
    calibration's head height is for a user of the default skeleton's size."""
    from . import smpl
    from .fk import rest_positions
    return float(smpl.PELVIS_HEIGHT + rest_positions()[smpl.J["head"], 1] + HEAD_TO_HMD_POS[1])
