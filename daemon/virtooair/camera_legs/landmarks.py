"""Which BlazePose landmarks the leg solver reads, and where they sit on an SMPL body.

The solver works from bone *directions*, so only the rest-pose geometry matters, not
the user's size.  Heel and toe tip are not SMPL joints; their rest offsets from the
ankle joint below are measured on the SMPL neutral template (about 1 cm accurate),
and are also what the evaluation uses to synthesise heel / toe landmarks from SMPL
poses — a stated approximation of where BlazePose puts them.
"""
from __future__ import annotations

from typing import Final

import numpy as np

from ..core import smpl

# BlazePose topology indices (vision.blazepose.LANDMARK_NAMES), duplicated as constants
# so the solver does not import the onnxruntime-based vision package.
LEFT_SHOULDER, RIGHT_SHOULDER = 11, 12
LEFT_ELBOW, RIGHT_ELBOW = 13, 14
LEFT_WRIST, RIGHT_WRIST = 15, 16
LEFT_HIP, RIGHT_HIP = 23, 24
LEFT_KNEE, RIGHT_KNEE = 25, 26
LEFT_ANKLE, RIGHT_ANKLE = 27, 28
LEFT_HEEL, RIGHT_HEEL = 29, 30
LEFT_TOE, RIGHT_TOE = 31, 32
NUM_LANDMARKS: Final[int] = 33

SIDES: Final[dict[str, dict[str, int]]] = {
    "left": {"hip": LEFT_HIP, "knee": LEFT_KNEE, "ankle": LEFT_ANKLE, "heel": LEFT_HEEL, "toe": LEFT_TOE},
    "right": {"hip": RIGHT_HIP, "knee": RIGHT_KNEE, "ankle": RIGHT_ANKLE, "heel": RIGHT_HEEL, "toe": RIGHT_TOE},
}

# Heel (back of the sole) and toe tip relative to the SMPL ankle joint, left side, in the
# rest pose (m); right side mirrors x.
HEEL_FROM_ANKLE: Final[np.ndarray] = np.array([-0.005, -0.070, -0.060])
TOE_FROM_ANKLE: Final[np.ndarray] = np.array([0.035, -0.078, 0.185])


def rest_points(side: str) -> dict[str, np.ndarray]:
    """Rest-pose (pelvis-relative) hip, knee, ankle, foot, heel, toe of one side."""
    p = smpl.REST_POSITIONS
    mirror = np.array([1.0, 1.0, 1.0]) if side == "left" else np.array([-1.0, 1.0, 1.0])
    ankle = p[smpl.J[f"{side}_ankle"]]
    return {
        "hip": p[smpl.J[f"{side}_hip"]], "knee": p[smpl.J[f"{side}_knee"]], "ankle": ankle,
        "foot": p[smpl.J[f"{side}_foot"]],
        "heel": ankle + HEEL_FROM_ANKLE * mirror, "toe": ankle + TOE_FROM_ANKLE * mirror,
    }


def rest_torso_up() -> np.ndarray:
    """Unit vector mid-hip -> mid-shoulder in the SMPL rest pose (pelvis frame)."""
    p = smpl.REST_POSITIONS
    hips = 0.5 * (p[smpl.J["left_hip"]] + p[smpl.J["right_hip"]])
    sh = 0.5 * (p[smpl.J["left_shoulder"]] + p[smpl.J["right_shoulder"]])
    u = sh - hips
    return u / np.linalg.norm(u)
