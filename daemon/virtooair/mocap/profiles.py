"""Bone-name mapping per skeleton flavour: SMPL joint → source joint name.

A source joint's position is where its segment starts and its global rotation turns
that segment (ASF: the bone; BVH: the joint).  SMPL joints a flavour lacks map to
``None`` (they keep an identity local rotation).  Several SMPL joints may share a
source joint (Daz has one chest joint for SMPL's spine2 and spine3).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from .source import MocapError


@dataclass(frozen=True)
class Profile:
    name: str
    mapping: dict[str, str | None]
    signature: frozenset[str]       # names that identify the flavour

    def source(self, smpl_joint: str) -> str | None:
        return self.mapping.get(smpl_joint)


def _sym(centre: dict[str, str | None], left: dict[str, str | None], right_of) -> dict[str, str | None]:
    m = dict(centre)
    for k, v in left.items():
        m["left_" + k] = v
        m["right_" + k] = right_of(v) if v else None
    return m


_CMU: Final = _sym(
    {"pelvis": "root", "spine1": "lowerback", "spine2": "upperback", "spine3": "thorax",
     "neck": "lowerneck", "head": "head"},
    {"hip": "lfemur", "knee": "ltibia", "ankle": "lfoot", "foot": "ltoes", "collar": "lclavicle",
     "shoulder": "lhumerus", "elbow": "lradius", "wrist": "lwrist", "hand": "lhand"},
    lambda s: "r" + s[1:])
_MB: Final = _sym(
    {"pelvis": "Hips", "spine1": "LowerBack", "spine2": "Spine", "spine3": "Spine1",
     "neck": "Neck1", "head": "Head"},
    {"hip": "LeftUpLeg", "knee": "LeftLeg", "ankle": "LeftFoot", "foot": "LeftToeBase",
     "collar": "LeftShoulder", "shoulder": "LeftArm", "elbow": "LeftForeArm", "wrist": "LeftHand",
     "hand": "LeftFingerBase"},
    lambda s: s.replace("Left", "Right"))
_MAX: Final = _sym(
    {"pelvis": "Hips", "spine1": "lowerback", "spine2": "Chest", "spine3": "Chest2",
     "neck": "Neck", "head": "Head"},
    {"hip": "LeftHip", "knee": "LeftKnee", "ankle": "LeftAnkle", "foot": "LeftToe",
     "collar": "LeftCollar", "shoulder": "LeftShoulder", "elbow": "LeftElbow", "wrist": "LeftWrist",
     "hand": "lhand"},
    lambda s: "rhand" if s == "lhand" else s.replace("Left", "Right"))
_DAZ: Final = _sym(
    {"pelvis": "hip", "spine1": "abdomen", "spine2": "chest", "spine3": "chest",
     "neck": "neck", "head": "head"},
    {"hip": "lThigh", "knee": "lShin", "ankle": "lFoot", "foot": None, "collar": "lCollar",
     "shoulder": "lShldr", "elbow": "lForeArm", "wrist": "lHand", "hand": "lMid1"},
    lambda s: "r" + s[1:])

PROFILES: Final[dict[str, Profile]] = {
    # Original ASF/AMC and CMU-named BVH (amc2bvh) share the CMU bone names.
    "cmu": Profile("cmu", _CMU, frozenset({"lhumerus", "rhumerus", "lradius", "thorax", "lowerneck"})),
    "mb": Profile("mb", _MB, frozenset({"LeftArm", "LeftForeArm", "LeftUpLeg", "Spine1", "Neck1"})),
    "max": Profile("max", _MAX, frozenset({"LeftElbow", "LeftCollar", "Chest2", "LeftKnee"})),
    "daz": Profile("daz", _DAZ, frozenset({"lShldr", "lForeArm", "abdomen", "lThigh"})),
}


def detect(names: tuple[str, ...] | list[str], where: str = "") -> Profile:
    """The flavour whose signature names all occur; unknown → MocapError naming the file."""
    have = set(names)
    for prof in PROFILES.values():
        if prof.signature <= have:
            missing = [v for v in prof.mapping.values() if v and v not in have]
            if missing:
                raise MocapError(f"{where}: looks like the {prof.name!r} flavour but lacks joints {missing}")
            return prof
    sample = ", ".join(list(names)[:8])
    raise MocapError(f"{where}: unknown skeleton flavour (joints: {sample}, …); "
                     f"known flavours: {', '.join(PROFILES)}")
