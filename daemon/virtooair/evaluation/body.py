"""`virtooair eval body`: the pose the daemon publishes, end to end, against the truth.

Every 90 Hz frame goes through the daemon's own code in the merged topology
(``hot_path.topology = "merged"``, ``stages.fusion``): a tracker sample is written to a
tracker ring; ``fusion.inputs.SolvedInput`` solves the learned upper body + CCD on it
(``upper_body.solver``, built by ``stages.upper_body.new_solver``) and composes the pose
(``fusion.compose``); ``fusion.lower_body.LowerBodyFuser`` adds the learned lower body
(``fusion.learned_legs``), the camera legs read from legs rings, the Vive trackers and
the grounding; the result is written to the "fused" ring the legs stage learns its
camera extrinsics from (``stages.legs.body_at``).  Configuration, models and the
compiled hot path are the daemon's (``--config``, defaults otherwise).

Inputs (the protocols of `eval ik` and `eval legs`):

* devices: the virtual Vive headset and controllers of the true body
  (``training.dataset.virtual_vive``: exact poses, default SMPL body, ``core.rig``
  offsets), the calibrated arm span of that body;
* cameras (``evaluation.legs_views``): every 10 s a front camera within ±15° of the
  user's facing and a second one at 90° to a random side, 2.5–4 m away, 30 fps (the
  second a fusion frame later), landmarks synthesised with each view's own occlusion
  and noise, each estimate reaching the fusion 40 ms after its capture; each view learns
  its extrinsics online from the *published* body (``camera_legs.from_camera.solve_landmarks``);
* trackers (``evaluation.legs``' tracker rows): simulated Vive trackers (2 mm / 0.5°
  jitter, 100 ms dropouts) with mountings measured by a simulated T-pose calibration.

The floor is each motion's own (``legs._floor_of``).  Every frame of every motion is
scored, for every row on the same frames.  Metrics over the 22 SMPL body joints (SMPL's
24 minus ``left_hand`` / ``right_hand``, as AvatarPoser and AGRoL), with their
definitions (``evaluation.pose_metrics``, ``evaluation.legs_metrics``):

* MPJPE (mm): global joint positions, not aligned (the root where the daemon puts it);
  also root-relative (pelvis at the origin);
* MPJRE (°): geodesic angle of the global joint rotations (also of the local ones, and
  as AvatarPoser's / AGRoL's code computes it: the mean absolute difference of the local
  rotations' axis-angle components, ``pose_metrics.axis_angle_component_errors_deg``);
* MPJVE (mm/s): velocity error, first differences at 90 Hz;
* jitter: mean jerk magnitude (third differences × fps³), printed in 10² m/s³ as the
  papers' tables, and its ratio to the ground truth's;
* root (pelvis), head, hands (SMPL wrists, AGRoL's ``hand_idx``), feet (SMPL
  ``*_foot``), upper / lower body (AGRoL's index sets) position errors (mm);
* foot skating (cm/s): horizontal speed of the published foot while the truth's is
  planted (``legs_metrics.planted``), beside the truth's own on the same frames.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import exit_codes
from ..camera_legs import synthetic as syn
from ..core import fk, quat, smpl
from . import legs as L
from . import legs_metrics as M
from . import legs_views as V
from . import pose_metrics as P

log = logging.getLogger(__name__)

J = smpl.J
BODY_JOINTS = tuple(j for j in range(smpl.NUM_JOINTS) if j not in (J["left_hand"], J["right_hand"]))
"""The 22 SMPL body joints scored (SMPL's 24 minus the two hands, as AvatarPoser / AGRoL)."""
UPPER = tuple(J[n] for n in ("spine1", "spine2", "spine3", "neck", "left_collar", "right_collar", "head",
                             "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist",
                             "right_wrist"))
"""AGRoL's ``upper_index``; ``LOWER`` its ``lower_index`` (pelvis and legs)."""
LOWER = tuple(J[n] for n in ("pelvis", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle",
                             "right_ankle", "left_foot", "right_foot"))
PARTS = {"root": (J["pelvis"],), "head": (J["head"],), "hands": (J["left_wrist"], J["right_wrist"]),
         "feet": (J["left_foot"], J["right_foot"]), "upper": UPPER, "lower": LOWER}
"""Position errors by part (mm); ``hands`` are SMPL's wrists (what AGRoL's ``hand_idx`` scores)."""


@dataclass(frozen=True)
class RowSpec:
    views: tuple[str, ...] = ()       # legs_views.VIEW_YAW_DEG keys
    trackers: str | None = None        # a legs.TRACKER_ROWS row name


ROWS: dict[str, RowSpec] = {
    "devices only": RowSpec(),
    "+ 1 camera": RowSpec(("front",)),
    "+ 2 cameras": RowSpec(("front", "side")),
    L.TRACKER_ROWS["hip"][0]: RowSpec(trackers=L.TRACKER_ROWS["hip"][0]),
    L.TRACKER_ROWS["feet"][0]: RowSpec(trackers=L.TRACKER_ROWS["feet"][0]),
}
"""Rows: headset + controllers, then + cameras (front; front + side at 90°), then, without
cameras, + a hip tracker, + hip and foot trackers."""
ROW_KEYS = dict(zip(("devices", "camera", "cameras", "hip", "feet"), ROWS, strict=True))
"""``--rows`` names → rows."""
WINDOW_S = L.WINDOW_S
CAMERA_FPS = 30.0
T0_NS = 10**9


# ---- the daemon, one row, one motion ----------------------------------------------------------------------
class _Daemon:
    """The merged fusion stage's per-sample path on rings of its own (shared memory, unlinked
    by ``close``): tracker ring → ``SolvedInput`` → ``LowerBodyFuser`` → fused ring, with one
    legs ring per camera written as the legs stage writes it."""

    def __init__(self, cfg, ik, lower, lib, floor_y: float, n_views: int, trackers=None) -> None:
        from ..camera_legs.record import LEGS
        from ..fusion.inputs import SolvedInput
        from ..fusion.learned_legs import LearnedLegs
        from ..fusion.lower_body import LowerBodyFuser
        from ..fusion.trackers import TrackerFusion
        from ..shm import layouts
        from ..shm.ring import Ring
        from ..stages.upper_body import new_solver
        tag = f"vt_evb{os.getpid()}_{uuid.uuid4().hex[:8]}"
        self._rings: list[Ring] = []
        self.errors = 0
        try:                                   # nothing left in /dev/shm if any part cannot be built
            self.tracker = self._ring(Ring.create(f"{tag}_tracker", layouts.TRACKER_SAMPLE, 16))
            self.fused = self._ring(Ring.create(f"{tag}_fused", layouts.POSE, 256))
            self.legs = [self._ring(Ring.create(f"{tag}_legs{k}", LEGS, 8)) for k in range(n_views)]
            self.input = SolvedInput(self.tracker, new_solver(cfg, ik, lib, floor_y), None, self._on_errors,
                                     native=lib)
            fusion_cfg = dataclasses.replace(cfg.fusion, floor_y=floor_y)
            learned = LearnedLegs(None, floor_y, model=lower, with_camera=cfg.lower_body.with_camera, native=lib,
                                  contacts=cfg.lower_body.contacts) if lower is not None else None
            # as the stage: a tracker fusion always (no calibration file: the typical mountings)
            self.fuser = LowerBodyFuser(fusion_cfg, self.legs or None, learned=learned,
                                        trackers=trackers if trackers is not None else TrackerFusion({}), native=lib)
        except BaseException:
            self.close()
            raise
        self.per_leg_hips = n_views > 1
        self.frame_seq = 0

    def _ring(self, r):
        self._rings.append(r)
        return r

    def _on_errors(self, errors: list[str]) -> None:
        self.errors += len(errors)

    def close(self) -> None:
        for r in self._rings:
            r.unlink()
            r.close()
        self._rings = []

    def sample(self, rec: np.ndarray):
        """One tracker sample through the fusion stage's path: the published pose."""
        from ..stages.fusion import write_pose
        v = self.tracker.claim()
        v[...] = rec
        self.tracker.commit()
        got = self.input.next(timeout_s=0.0)
        if got is None:                        # cannot happen: the sample was just written
            raise RuntimeError("eval body: the tracker ring returned no sample")
        pose = self.fuser(got[1])
        write_pose(self.fused, pose)
        return pose

    def camera(self, view: int, ext, world: np.ndarray, vis: np.ndarray, t_capture: int) -> None:
        """One camera frame's landmarks through the legs stage's code into its legs ring.
        The person counts as seen when every leg joint has some confidence (the eval legs
        protocol); otherwise the frame says nobody is in view."""
        from ..camera_legs.from_camera import LegsEstimate, solve_landmarks
        from ..camera_legs.record import write_legs
        from ..shm.layouts import LegsState
        from ..stages.legs import body_at
        sol, hip = solve_landmarks(ext, world, vis, body_at(self.fused, t_capture), self.per_leg_hips)
        if float(sol.confidence.min()) > 0.0:
            est = LegsEstimate(LegsState.OK, sol.local, sol.confidence, hip_world=None if hip is None else hip[0],
                               hip_confidence=0.0 if hip is None else hip[1], trust=ext.trust)
        else:
            est = LegsEstimate(LegsState.NO_PERSON, None, np.zeros(len(sol.confidence)))
        self.frame_seq += 1
        write_legs(self.legs[view].claim(), est, t_capture, self.frame_seq)
        self.legs[view].commit()


# ---- inputs of one motion ---------------------------------------------------------------------------------
@dataclass
class MotionInputs:
    """What every row of one motion sees: the truth, the tracker samples (devices and all
    simulated trackers), the camera windows."""
    gpos: np.ndarray                   # (T, 24, 3) true joint positions
    grot: np.ndarray                   # (T, 24, 4) true global rotations
    local: np.ndarray                  # (T, 24, 4) true local rotations
    floor: float
    samples: np.ndarray                # (T,) TRACKER_SAMPLE, devices only
    trackers: dict[str, tuple[Any, tuple[np.ndarray, np.ndarray, tuple[str, ...]]]]
    windows: list[dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]] = field(default_factory=list)
    """per 10 s window: view → (world landmarks (F, 33, 3), visibility (F, 33), motion frames (F,))."""


def motion_inputs(root: np.ndarray, local: np.ndarray, fps: float, cam_rng: np.random.Generator,
                  tracker_rng: np.random.Generator, views: tuple[str, ...],
                  noise: syn.NoiseModel | None = V.VIEW_NOISE) -> MotionInputs:
    from ..protocol.v1 import Flag
    from ..shm import layouts
    from ..training.dataset import virtual_vive
    from ..upper_body.features import default_arm_span
    root = np.asarray(root, np.float64)
    local = quat.normalize(np.asarray(local, np.float64))
    sig = virtual_vive(root, local)
    n = len(root)
    s = np.zeros(n, layouts.TRACKER_SAMPLE)
    s["t_sample"] = T0_NS + np.round(np.arange(n) * 1e9 / fps).astype(np.int64)
    s["source_seq"] = np.arange(1, n + 1)
    s["flags"] = int(Flag.HMD_TRACKED | Flag.LEFT_CONTROLLER_TRACKED | Flag.RIGHT_CONTROLLER_TRACKED)
    s["dev_valid"][:, :3] = 1
    s["dev_pos"][:, layouts.HMD], s["dev_rot"][:, layouts.HMD] = sig.hmd_pos, sig.hmd_rot
    for k, slot in enumerate((layouts.LEFT, layouts.RIGHT)):
        s["dev_pos"][:, slot], s["dev_rot"][:, slot] = sig.ctrl_pos[:, k], sig.ctrl_rot[:, k]
    s["arm_span"] = default_arm_span()         # what calibration measures on the default body
    floor = L._floor_of(sig.gpos)
    trk = L._tracker_rows(("hip", "feet"), sig.gpos, sig.grot, floor, tracker_rng, fps)
    out = MotionInputs(sig.gpos, sig.grot, local, floor, s, trk)
    if not views:
        return out
    pts, _, _ = syn.body_points(root, local)
    step = max(1, int(round(fps / CAMERA_FPS)))
    win = max(step, int(round(WINDOW_S * fps)))
    for w0 in range(0, n, win):
        stop = min(n, w0 + win)
        fwd = quat.rotate(sig.grot[w0, 0], np.array([0.0, 0.0, 1.0]))
        facing = float(np.arctan2(fwd[0], fwd[2]))
        obs = {}
        for v in views:
            cam = V.view_camera(cam_rng, sig.gpos[w0, 0], facing, V.VIEW_YAW_DEG[v])
            idx = np.arange(w0 + (0 if v == "front" else 1), stop, step)   # the second camera's own clock
            world, vis = syn.observe(pts[idx], cam, cam_rng, noise)
            obs[v] = (world, vis, idx)
        out.windows.append(obs)
    return out


def with_trackers(samples: np.ndarray, worn: tuple[np.ndarray, np.ndarray, tuple[str, ...]]) -> np.ndarray:
    from ..sources import tracker_sim
    s = samples.copy()
    tracker_sim.fill_samples(s, *worn)
    return s


def run_row(spec: RowSpec, inp: MotionInputs, cfg, ik, lower, lib, fps: float) -> tuple[np.ndarray, np.ndarray, int]:
    """One row on one motion: (published roots (T, 3), local rotations (T, 24, 4), bad-input
    messages of the upper body)."""
    from ..camera_legs.extrinsics import CameraExtrinsics
    trk, samples = None, inp.samples
    if spec.trackers is not None:
        trk, worn = inp.trackers[spec.trackers]
        samples = with_trackers(samples, worn)
    dt = 1e9 / fps
    events = sorted((int(idx[f]), k, w, f)             # (capture frame, view, window, index in it)
                    for w, obs in enumerate(inp.windows) for k, v in enumerate(spec.views)
                    for f, idx in [(f, obs[v][2]) for f in range(len(obs[v][2]))])
    lat = L._StageFusion.LATENCY_NS
    d = _Daemon(cfg, ik, lower, lib, inp.floor, len(spec.views), trk)
    exts: dict[tuple[int, int], CameraExtrinsics] = {}
    n = len(samples)
    roots, quats = np.empty((n, 3)), np.empty((n, smpl.NUM_JOINTS, 4))
    try:
        e = 0
        for i in range(n):
            t = int(samples["t_sample"][i])
            while e < len(events) and T0_NS + round(events[e][0] * dt) + lat <= t:
                c, k, w, f = events[e]
                world, vis, _ = inp.windows[w][spec.views[k]]
                ext = exts.setdefault((w, k), CameraExtrinsics())     # a new camera each window
                d.camera(k, ext, world[f], vis[f], T0_NS + round(c * dt))
                e += 1
            pose = d.sample(samples[i])
            roots[i], quats[i] = pose.root, pose.quats
    finally:
        d.close()
    return roots, quats, d.errors


# ---- scoring ----------------------------------------------------------------------------------------------
@dataclass
class RowAcc:
    """Pooled sums and counts of one row's metrics (every frame and joint of every motion)."""
    sums: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    by_type: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    upper_errors: int = 0

    def add(self, key: str, values: np.ndarray, mtype: str | None = None) -> None:
        v = np.asarray(values, np.float64)
        self.sums[key] = self.sums.get(key, 0.0) + float(v.sum())
        self.counts[key] = self.counts.get(key, 0) + int(v.size)
        if mtype is not None:
            t = self.by_type.setdefault(mtype, {}).setdefault(key, [0.0, 0])
            t[0] += float(v.sum())
            t[1] += int(v.size)

    def add_sum(self, key: str, total: float, count: int) -> None:
        self.sums[key] = self.sums.get(key, 0.0) + total
        self.counts[key] = self.counts.get(key, 0) + count

    def mean(self, key: str) -> float | None:
        c = self.counts.get(key, 0)
        return self.sums[key] / c if c else None


def score(acc: RowAcc, roots: np.ndarray, quats: np.ndarray, gpos: np.ndarray, grot: np.ndarray,
          glocal: np.ndarray, fps: float, mtype: str = "other") -> None:
    """Add one motion of one row: published (roots (T, 3), local rotations (T, 24, 4))
    against the truth (positions, global and local rotations)."""
    pos, rot = fk.forward_kinematics(np.asarray(roots, np.float64), quat.normalize(np.asarray(quats, np.float64)))
    b = list(BODY_JOINTS)
    dist = P.joint_distances(pos, gpos)
    acc.add("mpjpe", dist[:, b], mtype)
    acc.add("mpjpe_root_relative", P.root_relative_distances(pos[:, b], gpos[:, b]))
    acc.add("mpjre", P.rotation_errors_deg(rot[:, b], grot[:, b]), mtype)
    acc.add("mpjre_local", P.rotation_errors_deg(quats[:, b], glocal[:, b]))
    acc.add("mpjre_papers", P.axis_angle_component_errors_deg(quats[:, b], glocal[:, b]))
    acc.add("mpjve", P.velocity_errors(pos[:, b], gpos[:, b], fps))
    for part, ids in PARTS.items():
        acc.add(part, dist[:, list(ids)], mtype if part in ("lower", "feet") else None)
    acc.add_sum("jitter", *M.jerk_sum(pos[:, b], fps))
    acc.add_sum("jitter_gt", *M.jerk_sum(gpos[:, b], fps))
    plant = M.planted(gpos, fps)
    acc.add("skate", M.foot_speed(pos, fps)[plant], mtype)
    acc.add("skate_gt", M.foot_speed(gpos, fps)[plant])


def summarize_row(a: RowAcc) -> dict:
    """Means in the report's units: mm, °, mm/s, m/s³ (jitter), cm/s (skating)."""
    def mm(k: str) -> float | None:
        v = a.mean(k)
        return None if v is None else _r(1e3 * v)
    jit, jit_gt = a.mean("jitter"), a.mean("jitter_gt")
    row: dict[str, Any] = {
        "mpjpe_mm": mm("mpjpe"), "mpjpe_root_relative_mm": mm("mpjpe_root_relative"),
        "mpjre_deg": _r(a.mean("mpjre")), "mpjre_local_deg": _r(a.mean("mpjre_local")),
        "mpjre_papers_deg": _r(a.mean("mpjre_papers")),
        "mpjve_mm_s": mm("mpjve"),
        "jitter_m_s3": _r(jit), "jitter_gt_m_s3": _r(jit_gt),
        "jitter_ratio": _r(jit / jit_gt) if jit is not None and jit_gt else None,
        **{f"{p}_mm": mm(p) for p in PARTS},
        "skate_cm_s": _r(None if a.mean("skate") is None else 100 * a.mean("skate")),   # type: ignore[operator]
        "skate_gt_cm_s": _r(None if a.mean("skate_gt") is None else 100 * a.mean("skate_gt")),  # type: ignore[operator]
        "frames": a.counts.get("mpjpe", 0) // len(BODY_JOINTS),
        "upper_body_errors": a.upper_errors,
    }
    by_type = {}
    for t, d in sorted(a.by_type.items()):
        by_type[t] = {"mpjpe_mm": _pooled(d, "mpjpe", 1e3), "mpjre_deg": _pooled(d, "mpjre", 1.0),
                      "lower_mm": _pooled(d, "lower", 1e3), "feet_mm": _pooled(d, "feet", 1e3),
                      "skate_cm_s": _pooled(d, "skate", 100.0),
                      "frames": int(d.get("mpjpe", (0, 0))[1]) // len(BODY_JOINTS)}
    row["by_type"] = by_type
    return row


def _pooled(d: dict[str, list[float]], key: str, scale: float) -> float | None:
    s, c = d.get(key, (0.0, 0))
    return _r(scale * s / c) if c else None


def _r(x: float | None) -> float | None:
    """A JSON number at full precision (the tables round; the known-answer tests compare)."""
    return None if x is None else float(x)


# ---- the run ----------------------------------------------------------------------------------------------
@dataclass
class Pipeline:
    """What the daemon loads: its configuration, the models, the compiled library (or None)."""
    cfg: Any
    ik: Any
    lower: Any
    lib: Any


def evaluate(sequences, pipeline: Pipeline, rows: tuple[str, ...] = tuple(ROWS), seed: int = 0,
             fps: float = 90.0, noise: syn.NoiseModel | None = V.VIEW_NOISE,
             types: dict[str, str] | None = None) -> dict:
    """``sequences``: (motion id, root (T, 3), local (T, 24, 4)) at ``fps``; ``types``:
    motion id → motion type (``legs_metrics.motion_type``; default "other")."""
    cam_rng = np.random.default_rng([seed, 2])
    tracker_rng = np.random.default_rng([seed, 1])
    views = tuple(v for v in V.VIEW_YAW_DEG if any(v in ROWS[r].views for r in ROWS))  # all rows' draws
    accs = {r: RowAcc() for r in rows}
    counts: dict[str, int] = {}
    motions, frames = 0, 0
    for mid, root, local in sequences:
        mtype = (types or {}).get(mid, "other")
        inp = motion_inputs(root, local, fps, cam_rng, tracker_rng, views, noise)
        for r in rows:
            roots, quats, errors = run_row(ROWS[r], inp, pipeline.cfg, pipeline.ik, pipeline.lower, pipeline.lib,
                                           fps)
            score(accs[r], roots, quats, inp.gpos, inp.grot, inp.local, fps, mtype)
            accs[r].upper_errors += errors
        counts[mtype] = counts.get(mtype, 0) + 1
        motions += 1
        frames += len(root)
        log.info("eval body: %s (%s, %d frames) done", mid, mtype, len(root))
    return {"motions": motions, "frames": frames, "fps": fps, "seconds_of_motion": round(frames / fps, 1),
            "joints": [smpl.JOINT_NAMES[j] for j in BODY_JOINTS], "seed": seed,
            "rows": {r: summarize_row(a) for r, a in accs.items()}, "motion_types": counts}


def sequences(data: Path, subjects: str, options, split, fps: float, limit: int | None, seconds: float | None,
              report) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """(motion id, root, local) at ``fps``: with a split file its test motions, else
    CMU-named motions of ``subjects`` and every motion of other folders (as `eval ik`);
    one per motion id; unreadable files are named in ``report`` and skipped."""
    from ..mocap.loader import load_all
    from ..training.dataset import parse_subjects
    want = None if split is not None else parse_subjects(subjects)
    seen: set[str] = set()
    for m in load_all(Path(data), want, fps, report=report, options=options):
        mid = m.ref.motion_id
        if mid in seen:
            continue
        if split is not None and split.role_of({"file": m.ref.path.relative_to(data).as_posix(), "id": mid}) != "test":
            continue
        seen.add(mid)
        n = len(m.data.root) if seconds is None else min(len(m.data.root), max(4, int(round(seconds * fps))))
        yield mid, m.data.root[:n], m.data.local[:n]
        if limit is not None and len(seen) >= limit:
            break


# ---- output -----------------------------------------------------------------------------------------------
PUBLISHED = {
    "AvatarPoser": {"mpjre_deg": 3.08, "mpjpe_mm": 41.8, "mpjve_mm_s": 277.0, "jitter": 14.49},
    "AGRoL": {"mpjre_deg": 2.66, "mpjpe_mm": 37.1, "mpjve_mm_s": 185.9, "jitter": 7.26},
    "HMD-Poser": {"mpjre_deg": 2.28, "mpjpe_mm": 31.9, "mpjve_mm_s": 174.7, "jitter": 6.97},
}
"""AMASS protocol 1 (as AGRoL's and HMD-Poser's tables report them; papers: cm, cm/s, 10² m/s³)."""


def _c(x: float | None, fmt: str) -> str:
    return "—" if x is None else format(x, fmt)


def markdown(res: dict) -> str:
    lines = [f"Full body as published, {res['motions']} motions, {res['frames']} frames at {res['fps']:g} Hz "
             f"({res['seconds_of_motion']} s), seed {res['seed']}; {len(res['joints'])} SMPL body joints.", "",
             "| Row | MPJPE (mm) | root-rel. (mm) | MPJRE (°) | MPJRE papers' form (°) | MPJVE (mm/s) "
             "| jitter (10² m/s³) | jitter × truth | root (mm) | head (mm) | hands (mm) | feet (mm) | upper (mm) "
             "| lower (mm) | skate (cm/s) |",
             "|---|" + "---:|" * 14]
    for name, r in res["rows"].items():
        jit = None if r["jitter_m_s3"] is None else r["jitter_m_s3"] / 100
        lines.append(f"| {name} | {_c(r['mpjpe_mm'], '.1f')} | {_c(r['mpjpe_root_relative_mm'], '.1f')} | "
                     f"{_c(r['mpjre_deg'], '.2f')} | {_c(r['mpjre_papers_deg'], '.2f')} | "
                     f"{_c(r['mpjve_mm_s'], '.0f')} | {_c(jit, '.2f')} | "
                     f"{_c(r['jitter_ratio'], '.2f')} | {_c(r['root_mm'], '.1f')} | {_c(r['head_mm'], '.1f')} | "
                     f"{_c(r['hands_mm'], '.1f')} | {_c(r['feet_mm'], '.1f')} | {_c(r['upper_mm'], '.1f')} | "
                     f"{_c(r['lower_mm'], '.1f')} | {_c(r['skate_cm_s'], '.1f')} (truth "
                     f"{_c(r['skate_gt_cm_s'], '.1f')}) |")
    first = next(iter(res["rows"].values()), None)
    if first is not None and first["jitter_gt_m_s3"] is not None:
        lines.append(f"| ground truth | | | | | | {first['jitter_gt_m_s3'] / 100:.2f} | 1.00 | | | | | | | |")
    for name, p in PUBLISHED.items():
        lines.append(f"| {name} (AMASS, published) | {p['mpjpe_mm']:.1f} | | | {p['mpjre_deg']:.2f} | "
                     f"{p['mpjve_mm_s']:.0f} | {p['jitter']:.2f} | | | | | | | | |")
    lines += ["", "MPJPE: global positions, not aligned; MPJRE: geodesic angle of the global joint rotations "
              "(papers' form: mean |Δ| of the local rotations' axis-angle components, as their code computes it); "
              "MPJVE: 90 Hz first differences; jitter: mean jerk magnitude at 90 Hz; hands = SMPL wrists; "
              "skate: horizontal speed of the published foot while the truth's is planted.  The published rows "
              "are AMASS at 60 Hz with the SMPL shapes of AMASS and no device offsets: side by side, not "
              "comparable (README, `eval body`).", ""]
    types = res.get("motion_types", {})
    if types:
        names = list(res["rows"])
        lines += ["Per motion type, MPJPE / lower body mm (motions):", "",
                  "| Type | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
        for t in M.MOTION_TYPES:
            if t not in types:
                continue
            cells = []
            for n in names:
                d = res["rows"][n]["by_type"].get(t, {})
                cells.append(f"{_c(d.get('mpjpe_mm'), '.1f')} / {_c(d.get('lower_mm'), '.1f')}")
            lines.append(f"| {t} ({types[t]}) | " + " | ".join(cells) + " |")
    skipped = res.get("skipped_files", [])
    if skipped:
        lines += ["", f"{len(skipped)} file(s) skipped:"] + [f"- {f}: {why}" for f, why in skipped]
    return "\n".join(lines) + "\n"


def write(res: dict, out_dir: Path) -> tuple[Path, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    j, m = out_dir / "eval_body.json", out_dir / "eval_body.md"
    j.write_text(json.dumps(res, indent=1))
    m.write_text(markdown(res))
    return j, m


# ---- command ----------------------------------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..commands.train import add_import_options
    p.add_argument("--data", type=Path, default=Path("../shared/data/cmu"), help="mocap folder")
    p.add_argument("--subjects", default="1-30", help="CMU test subjects, e.g. 1-30 or 1,2,5-9 (CMU-named motions)")
    p.add_argument("--out", type=Path, default=Path("out/eval"), help="folder for eval_body.json / eval_body.md")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--limit", type=int, default=None, help="at most this many motions")
    p.add_argument("--seconds", type=float, default=None,
                   help="at most this many seconds of each motion (quick looks on a slow machine)")
    p.add_argument("--rows", default=",".join(ROW_KEYS), type=_row_names,
                   help=f"rows to run, of {','.join(ROW_KEYS)} (default: all)")
    p.add_argument("--config", type=Path, default=None, help="the daemon's TOML config (default: the defaults)")
    p.add_argument("--model", default=None, help="upper-body model (default: the config's upper_body.model)")
    p.add_argument("--lower-model", default=None,
                   help="lower-body model (default: the config's lower_body.model; '' = none: the camera filter "
                        "and stance path, as with lower_body.enabled = false)")
    p.add_argument("--compiled", choices=["auto", "on", "off"], default=None,
                   help="the compiled hot path (default: the config's hot_path.compiled)")
    p.add_argument("--noise", choices=("realistic", "none"), default="realistic",
                   help="camera landmark error model (none = exact landmarks)")
    add_import_options(p)


def _row_names(text: str) -> tuple[str, ...]:
    keys = [x.strip() for x in text.split(",") if x.strip()]
    bad = [k for k in keys if k not in ROW_KEYS]
    if bad or not keys:
        raise argparse.ArgumentTypeError(f"{','.join(bad) or text!r}: use some of {','.join(ROW_KEYS)}")
    return tuple(r for k, r in ROW_KEYS.items() if k in keys)


def load_pipeline(args: argparse.Namespace) -> Pipeline:
    """The daemon's configuration, models and library; ValueError with the message when one
    cannot be used."""
    from .. import config, native
    from ..learned_legs.model import LowerBodyModel, LowerBodyModelError
    from ..model_files import model_path
    from ..stages.base import StageConfigError
    from ..stages.upper_body import load_native
    from ..upper_body.onnx_model import IKModel, IKModelError
    try:
        cfg = config.load(args.config)
    except config.ConfigError as e:
        raise ValueError(str(e)) from None
    try:
        ik = IKModel(model_path(args.model if args.model is not None else cfg.upper_body.model), warmup=20, threads=1)
    except IKModelError as e:
        raise ValueError(str(e)) from None
    lower = None
    name = args.lower_model if args.lower_model is not None else (cfg.lower_body.model if cfg.lower_body.enabled
                                                                   else "")
    if name:
        try:
            lower = LowerBodyModel(model_path(name), threads=1)
        except LowerBodyModelError as e:
            raise ValueError(str(e)) from None
    try:
        lib = load_native(args.compiled or cfg.hot_path.compiled)
    except (StageConfigError, native.NativeUnavailable) as e:
        raise ValueError(str(e)) from None
    return Pipeline(cfg, ik, lower, lib)


def main(args: argparse.Namespace) -> int:
    from ..commands.train import import_options
    from ..mocap.loader import LoadReport
    if not Path(args.data).is_dir():
        print(f"eval body: mocap folder {args.data} does not exist (pass --data DIR)")
        return exit_codes.CONFIG
    t0 = time.perf_counter()
    report = LoadReport()
    try:
        options, split = import_options(args)
        pipeline = load_pipeline(args)
        seqs = list(_typed(sequences(Path(args.data), args.subjects, options, split, 90.0, args.limit,
                                     args.seconds, report), Path(args.data)))
    except ValueError as e:
        print(f"eval body: {e}")
        return exit_codes.CONFIG
    for f, why in report.skipped:
        print(f"eval body: skipped {f}: {why}")
    if not seqs:
        print(f"eval body: no usable test motions under {args.data} (subjects {args.subjects}, "
              f"{len(report.skipped)} file(s) skipped)")
        return exit_codes.FAIL
    noise = None if args.noise == "none" else V.VIEW_NOISE
    res = evaluate(((mid, r, q) for mid, r, q, _ in seqs), pipeline, args.rows, args.seed, 90.0, noise,
                   {mid: t for mid, _, _, t in seqs})
    res.update(data=str(args.data), subjects=args.subjects if split is None else None,
               split=str(split.path) if split is not None else None, seconds_per_motion=args.seconds,
               limit=args.limit, noise=args.noise, compiled=pipeline.lib is not None,
               models={"upper_body": str(pipeline.ik.path),
                       "lower_body": None if pipeline.lower is None else str(pipeline.lower.path)},
               skipped_files=[list(s) for s in report.skipped], wall_s=round(time.perf_counter() - t0, 1))
    print(markdown(res), end="")
    j, m = write(res, args.out)
    print(f"\nwrote {j} and {m} ({res['wall_s']} s)")
    return 0


def _typed(seqs: Iterator[tuple[str, np.ndarray, np.ndarray]], data: Path
           ) -> Iterator[tuple[str, np.ndarray, np.ndarray, str]]:
    """Each motion with its type: from CMU's index description, else from its file name."""
    desc = M.read_descriptions(data)
    for mid, root, local in seqs:
        yield mid, root, local, M.motion_type(desc.get(mid, mid.replace("_", " ").replace("/", " ")))
