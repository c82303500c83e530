"""Training/evaluation data (paper §3.2): virtual Vive signals from retargeted CMU frames.

Each SMPL frame gets a random rotation about the vertical (paper §3.2.1, seeded per
motion), then FK at the default size gives the headset (head joint + rig offset) and
the controllers (wrists + grip offset, ``core.rig``).  The cache stores those signals and
the ground-truth pose, not network inputs, so every input frame / variant is built from
the same file by ``features.build_inputs``.

Split by subject (paper): test 1–30, train 31–144; validation = a fixed subset of the
training subjects (whole subjects, so validation measures generalisation to new people).
HDM05's actors, folders without CMU's naming and ``--split`` files: ``training.split``.
Several folders are merged by ``load_many`` (their pseudo subjects kept apart).
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core import fk, quat, rig, smpl
from ..mocap.loader import DEFAULT_IMPORT, PSEUDO_SUBJECT_BASE, ImportOptions, LoadReport, discover, load_all
from ..upper_body import features

log = logging.getLogger(__name__)
CACHE_VERSION = 5           # 5: HDM05 (fixed actor subjects, motion classes), up axis of bent-over takes
TEST_SUBJECTS = frozenset(range(1, 31))
TRAIN_SUBJECTS = frozenset(range(31, 145))
DEFAULT_FPS = 30.0
FOLDER_STRIDE = 1000        # load_many: the k-th folder's pseudo subjects move up by k times this
_UP = np.array([0.0, 1.0, 0.0])


MIRROR_PERM = tuple(
    smpl.J[n.replace("left_", "right_") if n.startswith("left_") else n.replace("right_", "left_")]
    for n in smpl.JOINT_NAMES)


def parse_subjects(spec: str) -> set[int]:
    """"1-30", "31-144", "1,2,5-9" → set of subject numbers."""
    out: set[int] = set()
    for part in spec.split(","):
        part = part.strip()
        if not part:
            continue
        if "-" in part:
            a, b = part.split("-", 1)
            out.update(range(int(a), int(b) + 1))
        else:
            out.add(int(part))
    if not out:
        raise ValueError(f"empty subject list {spec!r}")
    return out


def validation_subjects(train_subjects: list[int], fraction: float = 0.2) -> set[int]:
    """Every k-th training subject (sorted), at least one: deterministic, whole subjects."""
    s = sorted(train_subjects)
    k = max(2, int(round(1 / fraction)))
    return {x for i, x in enumerate(s) if i % k == k // 2} or {s[-1]}


@dataclass
class Signals:
    hmd_pos: np.ndarray       # (N, 3)
    hmd_rot: np.ndarray       # (N, 4)
    ctrl_pos: np.ndarray      # (N, 2, 3) left, right
    ctrl_rot: np.ndarray      # (N, 2, 4)
    gpos: np.ndarray          # (N, 24, 3) ground-truth joint positions
    grot: np.ndarray          # (N, 24, 4) ground-truth global rotations


def virtual_vive(root: np.ndarray, local: np.ndarray, offsets: np.ndarray = smpl.DEFAULT_OFFSETS) -> Signals:
    """Headset and controller poses a Vive would report for SMPL frames (core.rig)."""
    gpos, grot = fk.forward_kinematics(root, local, offsets)
    h = smpl.J["head"]
    hp, hr = rig.attach(gpos[..., h, :], grot[..., h, :], rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT)
    cp, cr = [], []
    for side in ("left", "right"):
        w = smpl.J[f"{side}_wrist"]
        p, r = rig.attach(gpos[..., w, :], grot[..., w, :], rig.WRIST_TO_CONTROLLER_POS[side],
                          rig.WRIST_TO_CONTROLLER_ROT[side])
        cp.append(p)
        cr.append(r)
    return Signals(hp, hr, np.stack(cp, axis=-2), np.stack(cr, axis=-2), gpos, grot)


@dataclass
class IKData:
    subject: np.ndarray       # (N,)
    motion: np.ndarray        # (N,) index into motion_ids
    root: np.ndarray          # (N, 3)
    local: np.ndarray         # (N, 24, 4), root rotation includes the random yaw
    motion_ids: list[str]
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.subject.shape[0])

    def subset(self, mask: np.ndarray) -> IKData:
        return IKData(self.subject[mask], self.motion[mask], self.root[mask], self.local[mask],
                      self.motion_ids, self.meta)

    def of_subjects(self, subjects: set[int] | frozenset[int]) -> IKData:
        return self.subset(np.isin(self.subject, sorted(subjects)))

    def mirrored(self) -> IKData:
        """Left/right mirror image (x → −x): doubles the data, exact on the symmetric body."""
        local = self.local[:, list(MIRROR_PERM)] * np.array([1.0, -1.0, -1.0, 1.0])
        return IKData(self.subject, self.motion, self.root * np.array([-1.0, 1.0, 1.0]),
                      quat.canonical(local), self.motion_ids, self.meta)

    def concat(self, other: IKData) -> IKData:
        return IKData(np.concatenate((self.subject, other.subject)), np.concatenate((self.motion, other.motion)),
                      np.concatenate((self.root, other.root)), np.concatenate((self.local, other.local)),
                      self.motion_ids, self.meta)

    def signals(self) -> Signals:
        return virtual_vive(self.root, self.local)

    def arrays(self, frame: features.InputFrame, sig: Signals | None = None, window: int = 1,
               step: int = 1, hands: bool = False, bodies: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(inputs (N, 10·window) float32, targets (N, 8, 4)) for one input frame;
        ``window`` > 1 stacks earlier frames of the same motion (``features.stack_window``);
        ``hands``: the controllers' rotations too (N, 22); ``bodies`` (N, 24, 3): each frame's
        body (rest offsets) — its devices and the arm span its calibration gives (default: the
        default body)."""
        span: float | np.ndarray = features.default_arm_span()
        if bodies is not None:
            from . import body
            sig, span = virtual_vive(self.root, self.local, bodies), body.arm_span(bodies)
        sig = sig or self.signals()
        x, h = features.build_inputs(sig.hmd_pos, sig.hmd_rot, sig.ctrl_pos[:, 0], sig.ctrl_pos[:, 1],
                                     span, frame, sig.ctrl_rot if hands else None)
        y = features.targets_from_pose(self.local, sig.grot, h if frame == "heading" else None)
        if window > 1:
            x = features.stack_window(x, self.motion, window, step)
        return x, y


YAWS = ("frame", "motion")
"""How ``build`` turns the motions about the vertical: ``frame`` a random yaw per frame (the
upper-body IK sees one frame at a time: every frame is a new facing), ``motion`` one random yaw
for the whole motion (models that see a motion's frames over time — the lower body's device
window, a recurrent state, foot speeds — need the frames to stay one coherent motion)."""


def _random_yaw(local: np.ndarray, root: np.ndarray, rng: np.random.Generator,
                yaw_per: str = "frame") -> tuple[np.ndarray, np.ndarray]:
    if yaw_per not in YAWS:
        raise ValueError(f"yaw_per must be one of {YAWS}, not {yaw_per!r}")
    n = local.shape[0] if yaw_per == "frame" else 1
    yaw = np.broadcast_to(quat.from_axis_angle(_UP, rng.uniform(-np.pi, np.pi, size=n)), (local.shape[0], 4))
    local = local.copy()
    local[:, 0] = quat.mul(yaw, local[:, 0])
    return local, quat.rotate(yaw, root)


def _cache_key(data_dir: Path, subjects: set[int] | None, fps: float, seed: int,
               options: ImportOptions = DEFAULT_IMPORT, yaw_per: str = "frame") -> str:
    """Changes with the loader (``CACHE_VERSION``), the options, and each motion's file —
    name, size, mtime — its skeleton file and what the manifest or file name says of it
    (person, class, frame rate), so editing a MANIFEST.json or an ASF rebuilds."""
    refs = discover(data_dir, subjects)
    # the per-frame key is what it was before ``yaw_per`` existed (the IK caches stay valid)
    per = "" if yaw_per == "frame" else f" yaw={yaw_per}"
    h = hashlib.sha1(f"v{CACHE_VERSION} fps={fps} seed={seed} {options.key()}{per}".encode())
    for r in refs:
        h.update(f"{r.path.relative_to(data_dir)}:{_stamp(r.path)}".encode())
        if r.asf is not None:
            h.update(f" asf={r.asf.relative_to(data_dir) if r.asf.is_relative_to(data_dir) else r.asf}:"
                     f"{_stamp(r.asf)}".encode())
        if not r.cmu:
            h.update(f" {r.subject} {sorted(r.labels().items())} fps={r.fps} frames={r.frames}".encode())
    return h.hexdigest()[:16]


def _stamp(path: Path) -> str:
    """size:mtime (ns) of a file; "missing" when it is not there (its load is then a skip, not a crash)."""
    try:
        st = path.stat()
    except OSError:
        return "missing"
    return f"{st.st_size}:{st.st_mtime_ns}"


def build(data_dir: Path, subjects: set[int] | None = None, fps: float = DEFAULT_FPS, seed: int = 0,
          limit: int | None = None, options: ImportOptions = DEFAULT_IMPORT, yaw_per: str = "frame") -> IKData:
    """Parse + retarget + augment (a random yaw per frame or per motion: ``YAWS``) every motion
    under ``data_dir`` (no cache)."""
    report = LoadReport()
    subj, mot, roots, locs, info = [], [], [], [], []
    ids: list[str] = []
    for m in load_all(Path(data_dir), subjects, fps, report=report, limit=limit, options=options):
        # Seed from the motion id so one motion's augmentation does not depend on the others
        # (CMU: subject and trial; other files: a checksum of the id, their trial being a running count
        # or, in HDM05, a take number the actor's other classes share).
        rng = np.random.default_rng([seed, m.ref.subject, m.ref.trial if m.ref.cmu else zlib.crc32(
            m.ref.motion_id.encode())])
        local, root = _random_yaw(m.data.local, m.data.root, rng, yaw_per)
        n = local.shape[0]
        subj.append(np.full(n, m.ref.subject, np.int16))
        mot.append(np.full(n, len(ids), np.int32))
        roots.append(root)
        locs.append(local)
        ids.append(m.ref.motion_id)
        info.append({**m.ref.record(Path(data_dir)), "height_m": m.height_m,
                     "flavour": m.flavour, "source_fps": m.source_fps, "frames": n,
                     "dropped_tpose": m.dropped_tpose, "notes": m.notes,
                     "limb_error_deg": m.data.limb_error_deg,
                     "rest_align_error_deg": m.data.rest_align_error_deg})
    if not ids:
        raise RuntimeError(f"no usable motions under {data_dir} ({len(report.skipped)} skipped)")
    meta = {"fps": fps, "seed": seed, "yaw_per": yaw_per, "motions": info, "skipped": report.skipped}
    return IKData(np.concatenate(subj), np.concatenate(mot), np.concatenate(roots),
                  np.concatenate(locs), ids, meta)


def load_cached(data_dir: Path, cache_dir: Path = Path(".cache/ik"), subjects: set[int] | None = None,
                fps: float = DEFAULT_FPS, seed: int = 0, options: ImportOptions = DEFAULT_IMPORT,
                yaw_per: str = "frame") -> IKData:
    """``build`` with an npz cache keyed by the files' names, sizes and mtimes."""
    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise FileNotFoundError(f"mocap folder {data_dir} does not exist")
    key = _cache_key(data_dir, subjects, fps, seed, options, yaw_per)
    f = Path(cache_dir) / f"cmu-{key}.npz"
    if f.is_file():
        z = np.load(f, allow_pickle=False)
        meta = dict(json.loads(str(z["meta"])), key=key)
        return IKData(z["subject"], z["motion"], z["root"], z["local"], list(meta["motion_ids"]), meta)
    data = build(data_dir, subjects, fps, seed, options=options, yaw_per=yaw_per)
    f.parent.mkdir(parents=True, exist_ok=True)
    meta = dict(data.meta, motion_ids=data.motion_ids)
    # One temporary file per process: two evaluations building the same cache at once each
    # write their own, and the second rename replaces the first's identical file.
    tmp = f.with_name(f"{f.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(tmp, subject=data.subject, motion=data.motion, root=data.root,
                        local=data.local.astype(np.float64), meta=json.dumps(meta))
    tmp.replace(f)
    log.info("cached %d frames from %d motions in %s", len(data), len(data.motion_ids), f)
    data.meta = dict(meta, key=key)
    return data


def load_many(data_dirs: list[Path], cache_dir: Path = Path(".cache/ik"), fps: float = DEFAULT_FPS, seed: int = 0,
              options: ImportOptions = DEFAULT_IMPORT, yaw_per: str = "frame") -> IKData:
    """Several folders as one data set.  CMU subjects and named people (HDM05's actors) keep
    their numbers — the same person in two folders stays one; the k-th folder's pseudo subjects
    move up by k·``FOLDER_STRIDE`` so two folders never share one.  Each motion's record gains
    ``source`` (its folder)."""
    parts = [load_cached(d, cache_dir, fps=fps, seed=seed, options=options, yaw_per=yaw_per) for d in data_dirs]
    if len(parts) == 1:
        for rec in parts[0].meta["motions"]:
            rec.setdefault("source", str(data_dirs[0]))
        return parts[0]
    subj, mot, motions, skipped = [], [], [], []
    ids: list[str] = []
    for k, (d, p) in enumerate(zip(data_dirs, parts, strict=True)):
        s = p.subject.astype(np.int32)
        s = np.where(s >= PSEUDO_SUBJECT_BASE, s + k * FOLDER_STRIDE, s)
        subj.append(s)
        mot.append(p.motion + len(ids))
        ids.extend(p.motion_ids)
        for rec in p.meta["motions"]:
            rec = dict(rec, source=str(d))
            if rec.get("subject", 0) >= PSEUDO_SUBJECT_BASE:
                rec["subject"] += k * FOLDER_STRIDE
            motions.append(rec)
        skipped.extend(p.meta.get("skipped", []))
    meta = {"fps": fps, "seed": seed, "motions": motions, "skipped": skipped,
            "key": "+".join(str(p.meta.get("key", "")) for p in parts)}
    return IKData(np.concatenate(subj), np.concatenate(mot), np.concatenate([p.root for p in parts]),
                  np.concatenate([p.local for p in parts]), ids, meta)
