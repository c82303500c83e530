"""HDM05 naming (M. Müller et al., "Documentation Mocap Database HDM05", Bonn 2007).

HDM05's cut motion classes are named ``HDM_<actor>_<class>_<take>_<fps>.amc`` (e.g.
``HDM_bd_squat1Reps_003_120.amc``; the full recordings ``HDM_bd_01-01_01_120.amc``, their
scene in place of the class) with one skeleton per actor, ``HDM_<actor>.asf``; the
ASF/AMC dialect is CMU's.  An actor is one person: each gets a fixed subject number
(``SUBJECTS``), numbered over all five HDM05 actors so a partial and a full copy agree,
above CMU's 1–144 and below the pseudo subjects of other folders
(``loader.PSEUDO_SUBJECT_BASE``).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Final

DATASET: Final = "hdm05"
SUBJECTS: Final[dict[str, int]] = {"bd": 1001, "bk": 1002, "dg": 1003, "mm": 1004, "tr": 1005}
# The cut classes: HDM_bd_squat1Reps_003_120; the full recordings: HDM_bd_01-01_01_120 (scene 01-01).
_NAME = re.compile(r"^HDM_(?P<actor>[A-Za-z]+)_(?P<cls>[A-Za-z0-9-]+)_(?P<take>\d+)_(?P<fps>\d+)$")
_WORD = re.compile(r"[A-Z]?[a-z]+|[A-Z]+(?![a-z])|\d+")


@dataclass(frozen=True)
class Name:
    actor: str
    motion_class: str
    take: int
    fps: float


def parse_name(stem: str) -> Name | None:
    """A motion file's stem → its parts; None when it is not HDM05-named."""
    m = _NAME.match(stem)
    if not m:
        return None
    return Name(m.group("actor"), m.group("cls"), int(m.group("take")), float(m.group("fps")))


def asf_name(actor: str) -> str:
    return f"HDM_{actor}.asf"


def class_words(motion_class: str) -> str:
    """``jogLeftCircle4StepsRstart`` → ``jog left circle 4 steps rstart`` (a description
    the CMU-style motion-type words match)."""
    return " ".join(w.lower() for w in _WORD.findall(motion_class))
