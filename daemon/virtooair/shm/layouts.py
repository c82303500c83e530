"""Record layouts (numpy structured dtypes) of the rings between stages.

Times are CLOCK_MONOTONIC ns.  Positions metres, quaternions (x, y, z, w), all in the
protocol frame (OpenVR standing universe, y up).  Every stage that writes or reads a
ring uses these dtypes; ``Ring.attach`` refuses a segment whose layout differs.
"""
from __future__ import annotations

import enum
from typing import Final

import numpy as np

MAX_DEVICES: Final[int] = 11
"""Device slots in a tracker sample: 0 headset, 1 left controller, 2 right controller,
3.. generic trackers (their role in ``dev_role``)."""
HMD, LEFT, RIGHT = 0, 1, 2

# Roles of generic trackers (dev_role); index 0 = unused slot.
TRACKER_ROLES: Final[tuple[str, ...]] = (
    "", "hip", "left_foot", "right_foot", "chest", "left_elbow", "right_elbow",
    "left_knee", "right_knee", "camera",
)

# Button bits in ``buttons`` (per controller).
BUTTON_TRIGGER: Final[int] = 1 << 0
BUTTON_GRIP: Final[int] = 1 << 1
BUTTON_MENU: Final[int] = 1 << 2
BUTTON_TOUCHPAD: Final[int] = 1 << 3

TRACKER_SAMPLE: Final[np.dtype] = np.dtype([
    ("t_sample", "<i8"),
    ("source_seq", "<u8"),          # the source's own sample counter
    ("flags", "<u4"),               # protocol Flag bits the source knows (tracked, synthetic, replay)
    ("dev_valid", "u1", (MAX_DEVICES,)),
    ("dev_role", "u1", (MAX_DEVICES,)),
    ("dev_pos", "<f8", (MAX_DEVICES, 3)),
    ("dev_rot", "<f8", (MAX_DEVICES, 4)),
    ("buttons", "<u4", (3,)),       # headset, left, right
    ("arm_span", "<f4"),            # calibration carried with the sample (m); 0 = unknown
    ("head_height", "<f4"),         # HMD height in a T-pose (m); 0 = unknown
    ("has_gt", "u1"),               # ground truth present (synthetic / mocap replay)
    ("gt_root", "<f8", (3,)),
    ("gt_quats", "<f4", (24, 4)),
    ("t_clock", "<i8"),             # the sample's time on its recording's clock (replay); 0 = t_sample
], align=True)


def sample_clock(rec) -> int:
    """The time the time-dependent filters run on for a tracker sample: the recorded sample
    clock (``t_clock``, set by a replay: the sample's recorded time, so two replays filter
    alike however the host schedules them), else ``t_sample`` (live: the same clock)."""
    t = int(rec["t_clock"])
    return t if t != 0 else int(rec["t_sample"])


POSE: Final[np.dtype] = np.dtype([
    ("t_sample", "<i8"),            # newest input sample used
    ("t_out", "<i8"),               # when the stage wrote this pose
    ("input_seq", "<u8"),           # seq of the input item this pose was made from
    ("flags", "<u4"),
    ("root", "<f8", (3,)),
    ("quats", "<f4", (24, 4)),
    ("src", "u1", (24,)),
    ("conf", "<f4", (24,)),
    ("valid", "u1", (24,)),         # which joints this stage set
], align=True)


LOWER_BODY_JOINTS: Final[int] = 8
"""Joints the legs stage estimates (``core.smpl.LOWER_BODY``, in that order)."""


class LegsState(enum.IntEnum):
    """Why the legs stage has (or has no) legs for a camera frame.  The values are the
    legs stage's telemetry status (``shm.telemetry.STATUS_NAMES["legs"]`` is built from
    these names), so the same number means the same thing in the ring and in /metrics."""
    OK = 0
    NO_PERSON = 1       # nobody in view
    LOST = 2            # the tracked person was lost this frame (re-acquiring)
    BLACK = 3           # unusable frames (``camera_legs.vision.frame_quality``)
    OVEREXPOSED = 4
    FROZEN = 5
    INVALID = 6
    NO_FRAMES = 7       # the camera ring is silent (status only, never in a record)
    MISMATCH = 8        # legs found, but the person's upper body does not fit the published one
    #                     (a bystander, a moved camera): status only, the record is OK with a low trust

    @property
    def label(self) -> str:
        """The status name shown in telemetry and metrics labels."""
        return self.name.lower()

    @property
    def bad_frame(self) -> bool:
        """The frame itself was unusable (as opposed to: nobody in it)."""
        return self in _BAD_FRAME


_BAD_FRAME: Final[frozenset[LegsState]] = frozenset(
    (LegsState.BLACK, LegsState.OVEREXPOSED, LegsState.FROZEN, LegsState.INVALID))

LEGS: Final[np.dtype] = np.dtype([
    ("t_capture", "<i8"),           # when the camera captured the frame these legs are from
    ("t_out", "<i8"),               # when the legs stage wrote this record
    ("frame_seq", "<u8"),           # seq of that frame in the camera ring
    ("flags", "<u4"),               # protocol Flag bits the camera knows (CAMERA_OK, PERSON_VISIBLE)
    ("state", "u1"),                # LegsState; legs present only when OK
    ("hip_valid", "u1"),            # hip_world located (the camera is calibrated on the upper body)
    ("hip_world", "<f8", (3,)),     # hip centre in the universe (camera_legs.extrinsics)
    ("hip_confidence", "<f4"),
    ("local", "<f4", (LOWER_BODY_JOINTS, 4)),   # SMPL local rotations of smpl.LOWER_BODY
    ("confidence", "<f4", (LOWER_BODY_JOINTS,)),
    ("trust", "<f4"),               # 0..1: how well this view's upper body fits the published one
], align=True)


def camera_frame(height: int, width: int, channels: int = 3) -> np.dtype:
    """Camera ring record for frames of one size (BGR uint8, as OpenCV gives them)."""
    return np.dtype([
        ("t_capture", "<i8"),
        ("frame_index", "<u8"),
        ("flags", "<u4"),
        ("height", "<u2"),
        ("width", "<u2"),
        ("pixels", "u1", (height, width, channels)),
    ], align=True)
