"""Bone-name mapping per skeleton flavour: SMPL joint → source joint name.

A source joint's position is where its segment starts and its global rotation turns
that segment (ASF: the bone; BVH: the joint).  SMPL joints a flavour lacks map to
``None`` (they keep an identity local rotation).  Several SMPL joints may share a
source joint (Daz has one chest joint for SMPL's spine2 and spine3).
"""
from __future__ import annotations

from collections.abc import Callable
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


# The SMPL joints a flavour names: the centre line once, each side from its left names.
_CENTRE: Final = ("pelvis", "spine1", "spine2", "spine3", "neck", "head")
_SIDE: Final = ("hip", "knee", "ankle", "foot", "collar", "shoulder", "elbow", "wrist", "hand")


def _flavour(centre: tuple[str, ...], left: tuple[str | None, ...],
             right_of: Callable[[str], str]) -> dict[str, str | None]:
    """Mapping from a flavour's names for ``_CENTRE`` and for the left ``_SIDE`` (same order);
    ``right_of`` turns a left name into the right one."""
    if len(centre) != len(_CENTRE) or len(left) != len(_SIDE):
        raise ValueError(f"a flavour names {len(_CENTRE)} centre and {len(_SIDE)} side joints")
    m: dict[str, str | None] = dict(zip(_CENTRE, centre, strict=True))
    for k, v in zip(_SIDE, left, strict=True):
        m["left_" + k] = v
        m["right_" + k] = right_of(v) if v else None
    return m


# each flavour: its names for _CENTRE, then for the left _SIDE, in those orders
_CMU: Final = _flavour(("root", "lowerback", "upperback", "thorax", "lowerneck", "head"),
                       ("lfemur", "ltibia", "lfoot", "ltoes", "lclavicle", "lhumerus", "lradius", "lwrist",
                        "lhand"),
                       lambda s: "r" + s[1:])
_MB: Final = _flavour(("Hips", "LowerBack", "Spine", "Spine1", "Neck1", "Head"),
                      ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "LeftShoulder", "LeftArm", "LeftForeArm",
                       "LeftHand", "LeftFingerBase"),
                      lambda s: s.replace("Left", "Right"))
_MAX: Final = _flavour(("Hips", "lowerback", "Chest", "Chest2", "Neck", "Head"),
                       ("LeftHip", "LeftKnee", "LeftAnkle", "LeftToe", "LeftCollar", "LeftShoulder", "LeftElbow",
                        "LeftWrist", "lhand"),
                       lambda s: "rhand" if s == "lhand" else s.replace("Left", "Right"))
_DAZ: Final = _flavour(("hip", "abdomen", "chest", "chest", "neck", "head"),
                       ("lThigh", "lShin", "lFoot", None, "lCollar", "lShldr", "lForeArm", "lHand", "lMid1"),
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
