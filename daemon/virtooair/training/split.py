"""Which motions are fitted, validated on and tested: CMU's subject split, a data set's
default split file, or the user's split file.

Without a split file: CMU-named motions follow the paper (test subjects 1–30, training
31–144, validation = whole training subjects, ``dataset.validation_subjects``); motions of
a data set with a shipped split file (``DEFAULT_SPLITS``: HDM05, ``splits/hdm05.toml`` —
actor bd trains, bk validates, mm is the test person) follow that file; any other
folder is one test set for ``eval`` and training data for ``train``, its validation
again whole (pseudo) subjects — or every 5th motion when the folder is one person.
Folders mixed with ``--data A --data B`` each keep their own default.

A split file (TOML) lists glob patterns per role, matched against each motion's path
under its folder (``actor1/*.bvh``) and its id::

    test = ["actor1/*", "01_*"]
    validation = ["actor2/*"]
    train = ["*"]

The first role whose pattern matches wins (test, then validation, then train; when
training, validation before test, so a held-out person listed under both validates the
training and is the test set of ``eval``); motions no pattern matches are left out.
Without ``validation`` patterns, validation is drawn from the training motions as above.
A split file given with ``--split`` applies to every motion of every folder.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from fnmatch import fnmatchcase
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Final, Literal

import numpy as np

from ..mocap import hdm05
from ..mocap.loader import GENERIC_SUBJECT_BASE
from .dataset import TEST_SUBJECTS, TRAIN_SUBJECTS, IKData, validation_subjects

Purpose = Literal["train", "eval"]
ROLES: Final = ("test", "validation", "train")
_ORDER: Final[dict[str, tuple[str, ...]]] = {"eval": ROLES, "train": ("validation", "test", "train")}
# Data set (a motion record's "dataset") → its shipped split file under training/splits/.
DEFAULT_SPLITS: Final = {hdm05.DATASET: "hdm05.toml"}


@dataclass(frozen=True)
class SplitFile:
    patterns: dict[str, tuple[str, ...]]        # role → glob patterns
    path: Path | None = None

    @classmethod
    def load(cls, path: Path) -> SplitFile:
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise ValueError(f"{path}: cannot read split file ({e})") from e
        return cls.parse(text, path)

    @classmethod
    def parse(cls, text: str, path: Path | None = None) -> SplitFile:
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{path}: cannot read split file ({e})") from e
        unknown = sorted(set(raw) - set(ROLES))
        if unknown:
            raise ValueError(f"{path}: unknown keys {unknown} (known: {', '.join(ROLES)})")
        pats: dict[str, tuple[str, ...]] = {}
        for role, v in raw.items():
            vals = [v] if isinstance(v, str) else v
            if not isinstance(vals, list) or not all(isinstance(x, str) for x in vals):
                raise ValueError(f"{path}: {role} must be a list of glob patterns (strings)")
            pats[role] = tuple(vals)
        if not pats:
            raise ValueError(f"{path}: no patterns (keys: {', '.join(ROLES)})")
        return cls(pats, path)

    def role_of(self, rec: dict, purpose: Purpose = "eval") -> str | None:
        names = (str(rec.get("file", "")), str(rec.get("id", "")))
        for role in _ORDER[purpose]:
            if any(fnmatchcase(n, p) for p in self.patterns.get(role, ()) for n in names):
                return role
        return None


@cache
def default_split(dataset: str) -> SplitFile | None:
    """The shipped split file of a data set (``DEFAULT_SPLITS``); None for others."""
    name = DEFAULT_SPLITS.get(dataset)
    if name is None:
        return None
    res = resources.files("virtooair.training").joinpath("splits", name)
    return SplitFile.parse(res.read_text(encoding="utf-8"), Path(str(res)))


def motion_roles(data: IKData, purpose: Purpose, split: SplitFile | None = None) -> list[str | None]:
    """Each motion's role (``test``, ``validation``, ``train`` = fitted, None = unused)."""
    recs = data.meta["motions"]
    if len(recs) != len(data.motion_ids):
        raise ValueError("motion records do not match the data's motions")
    return record_roles(recs, purpose, split)


def record_roles(recs: list[dict], purpose: Purpose, split: SplitFile | None = None) -> list[str | None]:
    """``motion_roles`` on motion records (``dataset.build``'s ``meta["motions"]``)."""
    roles: list[str | None] = []
    drawn: list[bool] = []          # whether validation is drawn from this motion's training motions
    for rec in recs:
        use = split if split is not None else default_split(str(rec.get("dataset", "")))
        if use is not None:
            roles.append(use.role_of(rec, purpose))
        elif rec.get("cmu", True):
            s = _subject(rec)
            roles.append("test" if s in TEST_SUBJECTS else "train" if s in TRAIN_SUBJECTS else None)
        else:
            roles.append("test" if purpose == "eval" else "train")
        drawn.append(use is None or "validation" not in use.patterns)
    _draw_validation(recs, roles, drawn)
    return roles


def _subject(rec: dict) -> int:
    """A motion record's subject (records cached before they held one: from the CMU id)."""
    return int(rec["subject"]) if "subject" in rec else int(str(rec["id"]).split("_", 1)[0])


def _draw_validation(recs: list[dict], roles: list[str | None], drawn: list[bool]) -> None:
    """Whole subjects of the training motions (those whose split names no validation
    motions) become validation, CMU and other people separately (CMU keeps the paper-style
    choice whatever else is mixed in)."""
    for generic in (False, True):
        idx = [i for i, r in enumerate(roles)
               if r == "train" and drawn[i] and (_subject(recs[i]) >= GENERIC_SUBJECT_BASE) == generic]
        subjects = sorted({_subject(recs[i]) for i in idx})
        if len(subjects) >= 2:
            val = validation_subjects(subjects)
            for i in idx:
                if _subject(recs[i]) in val:
                    roles[i] = "validation"
        elif len(idx) >= 2:         # one person: every 5th of their motions
            for k, i in enumerate(idx):
                if k % 5 == 2 or (len(idx) < 5 and k == len(idx) - 1):
                    roles[i] = "validation"


def frames_with(data: IKData, roles: list[str | None], role: str) -> IKData:
    """The frames of the motions in ``role``."""
    keep = [i for i, r in enumerate(roles) if r == role]
    return data.subset(np.isin(data.motion, keep))
