"""`virtooair eval legs --data DIR`: accuracy of the lower-body solver on held-out mocap.

Protocol: the test motions of ``--data`` (CMU: test subjects 01–30; HDM05: the held-out
actor; ``training.split``, as `eval ik`) retargeted to SMPL (virtooair.mocap) at 90 fps (the
fusion rate); the virtual webcam sees every third frame (30 fps).
Every 10 s a new virtual webcam is drawn in front of the user (±60° yaw, 2.5–4 m,
0.8–2 m high, 56–77° horizontal field of view, 640 x 480); landmarks are synthesised from the SMPL pose
(camera_legs.synthetic: joints, heel and toe on the foot), expressed as BlazePose world
landmarks in that camera, and corrupted (image-plane / depth noise, per-window bias,
self-occlusion, out-of-frame, 5 % dropouts with low visibility).  The solver then
recovers the leg rotations, which are posed with the true bone lengths and the true
root *position*, in two pelvis variants (the solver protocol):

* ``camera``: pelvis orientation from the landmarks too (the camera alone);
* ``fused``: the true pelvis orientation, related to the camera by extrinsics learned
  causally from the upper body in the frames so far of the current camera
  (camera_legs.extrinsics).

and ``stage``: what a user sees — the legs stage's and the fusion stage's own code on
the true upper body, nothing of the lower body given (``_StageFusion``).

Position error: mean Euclidean joint error (mm) over both sides, all frames with the
person in view; rotation error: geodesic distance of the SMPL local rotations (°).

The systems table (``SYSTEMS``) runs the same fusion code five ways on the same frames:
the stance fallback (camera lost), the learned lower body (``--model``,
``fusion.learned_legs``) on the devices alone and with the camera, today's camera
stage, and that stage with the learned legs where it would show the stance — with
jitter, foot skating (``legs_metrics``) and a per-motion-type breakdown; ``--trackers``
adds the stage with simulated Vive trackers.  The "cameras" rows (``evaluation.legs_views``;
``--views none`` leaves them out) run the stage with one front camera and with a second one
at 90° or 45°, every view with its own occlusion and extrinsics.
The paper's 132 / 196 / 366 mm (hip / knee / foot) were measured with a real camera
and a different setup, so the numbers are side by side, not comparable.
"""
from __future__ import annotations

import argparse
import json
import logging
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import exit_codes
from ..camera_legs import extrinsics, solver
from ..camera_legs import synthetic as syn
from ..core import fk, quat, smpl
from . import legs_metrics as M

if TYPE_CHECKING:       # the eval command registers this module: keep the mocap/training imports lazy
    from ..mocap.loader import ImportOptions
    from ..training.split import SplitFile

log = logging.getLogger(__name__)

JOINT_TYPES = ("hip", "knee", "ankle", "foot")
PAPER_MM = {"hip": 132.0, "knee": 196.0, "ankle": None, "foot": 366.0}
TARGET_MM = {"hip": 50.0, "knee": 70.0, "ankle": None, "foot": 100.0}
WINDOW_S = 10.0
DEFAULT_NOISE = syn.NoiseModel()   # frozen: one shared default is safe
SYSTEMS = ("stance", "learned-devices", "stage", "learned+camera", "stage+learned")
"""Rows of the systems table: today's camera-lost stance fallback, the learned lower body
on the devices alone, today's camera stage, the learned lower body with the camera
(``lower_body.with_camera``), and the camera stage with the learned legs in place of
its stance (``with_camera`` false)."""
TRACKER_ROWS = {"hip": ("+ hip tracker", ("hip",)),
                "feet": ("+ hip and foot trackers", ("hip", "left_foot", "right_foot"))}
"""``--trackers`` item -> (row after SYSTEMS': the stage with these simulated Vive trackers
worn, roles); "feet" comes with the hip tracker."""


@dataclass
class SystemAcc:
    """One system's per-frame errors (frames with the person in view) and its smoothness."""
    pos: dict[str, list[np.ndarray]] = field(default_factory=lambda: {k: [] for k in JOINT_TYPES})
    rot: list[np.ndarray] = field(default_factory=list)
    pelvis: list[np.ndarray] = field(default_factory=list)
    jerk: list[float] = field(default_factory=lambda: [0.0, 0.0])
    gt_jerk: list[float] = field(default_factory=lambda: [0.0, 0.0])
    skate: list[np.ndarray] = field(default_factory=list)
    skate_gt: list[np.ndarray] = field(default_factory=list)
    by_type: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    # per ``grounding.FOOT_STATES``: [summed speed (m/s), frames] of the truly planted foot-frames
    by_state: list[list[float]] = field(default_factory=list)


@dataclass
class Accumulator:
    pos_camera: dict[str, list[np.ndarray]] = field(default_factory=lambda: {k: [] for k in JOINT_TYPES})
    pos_fused: dict[str, list[np.ndarray]] = field(default_factory=lambda: {k: [] for k in JOINT_TYPES})
    pos_stage: dict[str, list[np.ndarray]] = field(default_factory=lambda: {k: [] for k in JOINT_TYPES})
    rot: dict[str, list[np.ndarray]] = field(default_factory=lambda: {k: [] for k in JOINT_TYPES})
    conf: dict[str, list[np.ndarray]] = field(default_factory=lambda: {k: [] for k in JOINT_TYPES})
    frames: int = 0
    frames_in_view: int = 0
    motions: int = 0
    systems: dict[str, SystemAcc] = field(default_factory=dict)
    types: dict[str, int] = field(default_factory=dict)


def _joint_ids(kind: str) -> list[int]:
    return [smpl.J[f"left_{kind}"], smpl.J[f"right_{kind}"]]


def evaluate_motion(root: np.ndarray, local: np.ndarray, rng: np.random.Generator, acc: Accumulator,
                    fps: float = 90.0, noise: syn.NoiseModel | None = DEFAULT_NOISE,
                    offsets: np.ndarray = smpl.DEFAULT_OFFSETS, camera_fps: float = 30.0,
                    learned=None, mtype: str = "other", trackers: tuple[str, ...] = (),
                    tracker_rng: np.random.Generator | None = None, contacts: str = "estimated") -> None:
    """Add one motion (root (T, 3), SMPL local quats (T, 24, 4) at ``fps``, the fusion
    rate) to ``acc``.  The camera sees every ``fps / camera_fps``-th frame.  ``learned``:
    a loaded ``lower_body.model.LowerBodyModel`` for the learned rows (None: no such rows);
    ``trackers``: ``TRACKER_ROWS`` keys, rows of the stage with simulated trackers, drawn
    from ``tracker_rng`` (its own, so the cameras are the same with and without them);
    ``contacts``: what drives the learned rows' grounding (``[lower_body] contacts``)."""
    root = np.asarray(root, float)
    local = quat.normalize(local)
    pts, gpos, grot = syn.body_points(root, local, offsets)
    step = max(1, int(round(fps / camera_fps)))
    win = max(step, int(round(WINDOW_S * fps)))
    floor = _floor_of(gpos)
    stage = _StageFusion(fps, floor_y=floor)
    others = {"stance": _StageFusion(fps, floor_y=floor, camera=False)}
    if learned is not None:
        others["learned-devices"] = _StageFusion(fps, floor_y=floor, camera=False, learned=learned, contacts=contacts)
        others["learned+camera"] = _StageFusion(fps, floor_y=floor, learned=learned, contacts=contacts)
        others["stage+learned"] = _StageFusion(fps, floor_y=floor, learned=learned, with_camera=False,
                                               contacts=contacts)
    trk = _tracker_rows(trackers, gpos, grot, floor, tracker_rng or np.random.default_rng(0), fps)
    for name, (fusion, _) in trk.items():
        others[name] = _StageFusion(fps, floor_y=floor, trackers=fusion)
    acc.types[mtype] = acc.types.get(mtype, 0) + 1
    for s in range(0, len(root), win):
        sl = slice(s, min(len(root), s + win))
        cams = np.arange(sl.start, sl.stop, step)           # camera frames of this window
        fwd = quat.rotate(grot[s, 0], np.array([0.0, 0.0, 1.0]))
        cam = syn.random_camera(rng, gpos[s, 0], facing_yaw=float(np.arctan2(fwd[0], fwd[2])))
        world, vis = syn.observe(pts[cams], cam, rng, noise)
        in_view = _in_view(cam, gpos[cams, 0])
        sol = solver.solve(world, vis)
        est = local[cams].copy()
        for i, j in enumerate(solver.LEG_JOINTS):
            est[:, j] = sol.local[:, i]
        # Camera-only pelvis: pelvis->camera estimate brought back to the world.
        r_world = cam.rotation.T @ quat.to_matrix(sol.pelvis_camera)
        est_cam = est.copy()
        est_cam[:, 0] = quat.from_matrix(r_world)
        p_cam, _ = fk.forward_kinematics(root[cams], est_cam, offsets)
        # Fused (solver protocol): the true pelvis, through camera extrinsics learned
        # causally from the upper body (camera_legs.extrinsics), as the legs stage does.
        r_cw, _, _ = extrinsics.batch_causal(world, gpos[cams], vis)
        fused = solver.solve(world, vis, pelvis_camera=quat.mul(quat.conj(r_cw), grot[cams, 0]))
        for i, j in enumerate(solver.LEG_JOINTS):
            est[:, j] = fused.local[:, i]
        p_fus, _ = fk.forward_kinematics(root[cams], est, offsets)
        p_stage, q_stage, view_all = stage.run(root[sl], local[sl], gpos[sl], world, vis, cams - s, cam)
        _score(acc.systems.setdefault("stage", SystemAcc()), p_stage, q_stage, gpos[sl], grot[sl, 0], local[sl],
               view_all, fps, mtype, stage.feet)
        for name, sys_ in others.items():
            worn = None if name not in trk else (trk[name][1][0][sl], trk[name][1][1][sl], trk[name][1][2])
            p_o, q_o, _ = sys_.run(root[sl], local[sl], gpos[sl], world, vis, cams - s, cam, worn)
            _score(acc.systems.setdefault(name, SystemAcc()), p_o, q_o, gpos[sl], grot[sl, 0], local[sl],
                   view_all, fps, mtype, sys_.feet)
        for kind in JOINT_TYPES:
            ids = _joint_ids(kind)
            acc.pos_camera[kind].append(np.linalg.norm(p_cam[:, ids] - gpos[cams][:, ids], axis=-1)[in_view])
            acc.pos_fused[kind].append(np.linalg.norm(p_fus[:, ids] - gpos[cams][:, ids], axis=-1)[in_view])
            acc.pos_stage[kind].append(np.linalg.norm(p_stage[:, ids] - gpos[sl][:, ids], axis=-1)[view_all])
            acc.rot[kind].append(np.rad2deg(quat.geodesic_angle(est[:, ids], local[cams][:, ids]))[in_view])
            ci = [solver.LEG_JOINTS.index(j) for j in ids]
            acc.conf[kind].append(fused.confidence[:, ci][in_view])
        acc.frames += len(cams)
        acc.frames_in_view += int(in_view.sum())
    acc.motions += 1


def _tracker_rows(items: tuple[str, ...], gpos: np.ndarray, grot: np.ndarray, floor: float,
                 rng: np.random.Generator, fps: float) -> dict:
    """Row -> (its TrackerFusion, (poses (T, R, 7), valid (T, R), roles)) for one motion.

    Each motion's trackers are worn with their own mounting (the typical one moved up to
    3 cm and turned up to 20°), which a simulated T-pose calibration on the same
    (default) skeleton measures, with the same tracker noise; the rows share the draws."""
    from ..core import rig
    from ..fusion import trackers as T
    from ..sources import tracker_sim
    if not items:
        return {}
    roles = tracker_sim.ROLES
    mount = {}
    for r in roles:
        o = T.DEFAULT_OFFSETS[r]
        turn = quat.from_rotvec(rng.uniform(-1, 1, 3) * np.deg2rad(20.0) / np.sqrt(3))
        mount[r] = T.Offset(tuple(np.add(o.pos, rng.uniform(-0.03, 0.03, 3))),
                            tuple(quat.normalize(quat.mul(np.array(o.rot), turn))))
    # the calibration: a 1 s T-pose hold, facing a random way
    hmd_rot = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), rng.uniform(-np.pi, np.pi))
    tp, tr = T.tpose_body(np.zeros(3), hmd_rot, floor)
    hp, hr = rig.attach(tp[smpl.J["head"]], tr[smpl.J["head"]], rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT)
    hold = int(fps)
    cal_p, _ = tracker_sim.simulate(np.repeat(tp[None], hold, 0), np.repeat(tr[None], hold, 0), roles, rng, fps,
                                    mount)
    measured = {r: np.concatenate((np.median(cal_p[:, k, :3], axis=0), cal_p[hold // 2, k, 3:]))
                for k, r in enumerate(roles)}
    offsets = T.tpose_offsets(hp, hr, measured, floor)
    poses, valid = tracker_sim.simulate(gpos, grot, roles, rng, fps, mount)
    out = {}
    for item in items:
        name, worn = TRACKER_ROWS[item]
        k = [roles.index(r) for r in worn]
        out[name] = (T.TrackerFusion(offsets), (poses[:, k], valid[:, k], worn))
    return out


def _score(a: SystemAcc, p: np.ndarray, q: np.ndarray, gt: np.ndarray, gt_pelvis: np.ndarray, gt_local: np.ndarray,
           view: np.ndarray, fps: float, mtype: str, feet: np.ndarray | None = None) -> None:
    """Add one window of a system's output (positions (T, 24, 3), local quats (T, 24, 4));
    ``feet``: (T, 2) what the grounding did with each foot (``grounding.FOOT_STATES`` indices),
    to split the skating by it."""
    t = a.by_type.setdefault(mtype, {k: [0.0, 0.0] for k in (*JOINT_TYPES, "skate")})
    for kind in JOINT_TYPES:
        e = np.linalg.norm(p[:, _joint_ids(kind)] - gt[:, _joint_ids(kind)], axis=-1)[view]
        a.pos[kind].append(e)
        t[kind][0] += float(e.sum())
        t[kind][1] += e.size
    legs = list(smpl.LOWER_BODY)
    a.rot.append(np.rad2deg(quat.geodesic_angle(q[:, legs], gt_local[:, legs]))[view])
    a.pelvis.append(np.rad2deg(quat.geodesic_angle(q[:, 0], gt_pelvis))[view])
    for dst, src in ((a.jerk, p), (a.gt_jerk, gt)):
        js, jn = M.jerk_sum(src[:, M.LOWER_JOINTS], fps)
        dst[0] += js
        dst[1] += jn
    plant = M.planted(gt, fps) & view[:, None]
    speed = M.foot_speed(p, fps)
    a.skate.append(speed[plant])
    a.skate_gt.append(M.foot_speed(gt, fps)[plant])
    t["skate"][0] += float(a.skate[-1].sum())
    t["skate"][1] += a.skate[-1].size
    if feet is not None:
        from ..fusion.grounding import FOOT_STATES
        if not a.by_state:
            a.by_state = [[0.0, 0.0] for _ in FOOT_STATES]
        for k, acc in enumerate(a.by_state):
            m = plant & (feet == k)
            acc[0] += float(speed[m].sum())
            acc[1] += int(m.sum())


class _StageFusion:
    """What a user would see: the legs stage and the fusion stage's own code
    (``camera_legs.extrinsics`` learned online from the upper body, the legs solved relative
    to the *published* pelvis, ``fusion.lower_body``: alpha-beta prediction, per-joint
    stance fallback, the pelvis hung where the camera sees the hips, spine split, foot
    grounding), with the true upper body, at the fusion rate.  A camera frame captured
    at t reaches the fusion at t + ``LATENCY_NS``; every fusion frame in between is
    scored against the truth *at its own time*.  The floor is each motion's own (CMU
    floors differ by up to 0.3 m; SteamVR's room setup gives the user's)."""

    LATENCY_NS = 40_000_000

    def __init__(self, fps: float, floor_y: float = 0.0, camera: bool = True, learned=None,
                 trackers=None, with_camera: bool = True, contacts: str = "estimated") -> None:
        """``camera`` False: the camera never delivers (the camera-lost path); ``learned``: a
        loaded lower-body model drives the legs (``fusion.learned_legs``, ``with_camera`` as
        ``lower_body.with_camera``); ``trackers``: a ``fusion.trackers.TrackerFusion`` for the
        worn trackers ``run`` is given."""
        from ..config import FusionConfig
        from ..fusion.learned_legs import LearnedLegs
        from ..fusion.lower_body import LowerBodyFuser
        ll = LearnedLegs(None, floor_y, model=learned, with_camera=with_camera, contacts=contacts) \
            if learned is not None else None
        self.fuser = LowerBodyFuser(FusionConfig(floor_y=floor_y), None, always=True, learned=ll, trackers=trackers)
        self.camera = camera
        self.dt_ns = int(round(1e9 / fps))
        self.t0 = 10**9
        self.frame = 0
        self.feet: np.ndarray | None = None
        """(T, 2) ``grounding.FOOT_STATES`` indices of the last ``run``'s frames."""

    def run(self, root: np.ndarray, local: np.ndarray, gpos: np.ndarray, world: np.ndarray, vis: np.ndarray,
            cam_idx: np.ndarray, cam: syn.Camera,
            worn: tuple | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fused joint positions and local rotations of every frame of a window, and which
        frames to score (pelvis in view of this window's camera).  ``worn``: the trackers'
        (poses (T, R, 7), valid (T, R), roles) in this window."""
        from ..fusion.compose import ComposedPose
        from ..protocol.v1 import Flag, JointSource
        ext = extrinsics.CameraExtrinsics()
        out = np.empty(root.shape[:-1] + (24, 3))
        out_q = np.empty(root.shape[:-1] + (24, 4))
        shown_pelvis = np.empty((len(root), 4))
        feet = np.empty((len(root), 2), np.int8)
        src = np.full(24, JointSource.LEARNED_IK, np.uint8)
        pending = 0
        for i in range(len(root)):
            t = self.t0 + (self.frame + i) * self.dt_ns
            while self.camera and pending < len(cam_idx) and (self.frame + cam_idx[pending]) * self.dt_ns + self.t0 \
                    + self.LATENCY_NS <= t:
                c = int(cam_idx[pending])                       # camera frame ready now
                body = gpos[c]                                  # published body at capture time:
                ext.update(world[pending], body, vis[pending])  # its upper body is the truth here
                shown = min(c, i - 1)                           # the newest published pelvis by then
                pc = ext.pelvis_in_camera(shown_pelvis[shown]) if ext.converged and shown >= 0 else None
                sol = solver.solve(world[pending], vis[pending], pelvis_camera=pc)
                hip = ext.mid_hip_world(world[pending], body, vis[pending])
                visible = float(sol.confidence.min()) > 0.0
                self.fuser.push_legs(self.t0 + (self.frame + c) * self.dt_ns, sol.local if visible else None,
                                     sol.confidence, int(Flag.CAMERA_OK | (Flag.PERSON_VISIBLE if visible else 0)),
                                     None if hip is None else hip[0], 0.0 if hip is None else hip[1])
                pending += 1
            trk = {} if worn is None else {r: worn[0][i, k] for k, r in enumerate(worn[2]) if worn[1][i, k]}
            p = ComposedPose(t_sample=t, root=root[i], quats=local[i].astype(np.float32), src=src.copy(),
                             conf=np.ones(24), flags=0, trackers=trk)
            f = self.fuser(p)
            shown_pelvis[i] = f.quats[0]
            out_q[i] = f.quats
            out[i], _ = fk.forward_kinematics(f.root, f.quats)
            feet[i] = self.fuser.ground.foot_states()
        self.frame += len(root)
        self.feet = feet
        return out, out_q, _in_view(cam, gpos[:, 0])


def _floor_of(gpos: np.ndarray) -> float:
    """The motion's floor height: where the lower ankle sits when standing (5th
    percentile), minus the ankle's rest height above the sole."""
    from ..fusion.grounding import ANKLE_REST_HEIGHT
    low = np.minimum(gpos[:, smpl.J["left_ankle"], 1], gpos[:, smpl.J["right_ankle"], 1])
    return float(np.percentile(low, 5) - ANKLE_REST_HEIGHT)


def _in_view(cam: syn.Camera, pelvis: np.ndarray) -> np.ndarray:
    c = cam.to_camera(pelvis)
    uv = cam.project(pelvis)
    return (c[:, 2] > 0.5) & (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height)


def summarize(acc: Accumulator) -> dict:
    out: dict = {"motions": acc.motions, "frames": acc.frames, "frames_in_view": acc.frames_in_view, "joints": {}}
    for kind in JOINT_TYPES:
        pc = np.concatenate(acc.pos_camera[kind]).ravel() * 1e3 if acc.pos_camera[kind] else np.zeros(0)
        pf = np.concatenate(acc.pos_fused[kind]).ravel() * 1e3 if acc.pos_fused[kind] else np.zeros(0)
        ps = np.concatenate(acc.pos_stage[kind]).ravel() * 1e3 if acc.pos_stage[kind] else np.zeros(0)
        r = np.concatenate(acc.rot[kind]).ravel() if acc.rot[kind] else np.zeros(0)
        c = np.concatenate(acc.conf[kind]).ravel() if acc.conf[kind] else np.zeros(0)
        conf_ok = c >= 0.5
        out["joints"][kind] = {
            "pos_camera_mm": {"mean": _f(pc.mean()), "median": _f(np.median(pc)), "p95": _f(np.percentile(pc, 95))}
            if pc.size else None,
            "pos_fused_mm": {"mean": _f(pf.mean()), "median": _f(np.median(pf)), "p95": _f(np.percentile(pf, 95))}
            if pf.size else None,
            "pos_stage_mm": {"mean": _f(ps.mean()), "median": _f(np.median(ps)), "p95": _f(np.percentile(ps, 95))}
            if ps.size else None,
            "pos_fused_confident_mm": _f(pf[conf_ok].mean()) if conf_ok.any() else None,
            "confident_fraction": _f(conf_ok.mean()) if c.size else None,
            "rot_deg": {"mean": _f(r.mean()), "median": _f(np.median(r))} if r.size else None,
            "paper_mm": PAPER_MM[kind], "target_mm": TARGET_MM[kind],
        }
    return out


def summarize_systems(acc: Accumulator) -> dict:
    """Per system: position error per joint type (mm, mean / p95), leg local rotation and
    pelvis error (°), jitter (jerk ratio to the ground truth's), foot skating (cm/s, and
    the ground truth's own on the same frames), per motion type mean errors (mm)."""
    return {name: summarize_row(acc.systems[name])
            for name in [n for n in SYSTEMS + tuple(r for r, _ in TRACKER_ROWS.values()) if n in acc.systems]}


def summarize_row(a: SystemAcc) -> dict:
    """One system's row of ``summarize_systems``."""
    row: dict = {}
    for kind in JOINT_TYPES:
        e = np.concatenate(a.pos[kind]).ravel() * 1e3 if a.pos[kind] else np.zeros(0)
        row[kind] = {"mean": _f(e.mean()), "p95": _f(np.percentile(e, 95))} if e.size else None
    r = np.concatenate(a.rot).ravel() if a.rot else np.zeros(0)
    pv = np.concatenate(a.pelvis).ravel() if a.pelvis else np.zeros(0)
    sk = np.concatenate(a.skate) if a.skate else np.zeros(0)
    sg = np.concatenate(a.skate_gt) if a.skate_gt else np.zeros(0)
    row["rot_deg"] = _f(r.mean()) if r.size else None
    row["pelvis_deg"] = _f(pv.mean()) if pv.size else None
    row["jitter_ratio"] = _f((a.jerk[0] / a.jerk[1]) / (a.gt_jerk[0] / a.gt_jerk[1])) \
        if a.jerk[1] and a.gt_jerk[0] > 0 else None
    row["skate_cm_s"] = _f(100 * sk.mean()) if sk.size else None
    row["skate_gt_cm_s"] = _f(100 * sg.mean()) if sg.size else None
    score = M.user_score((row["knee"] or {}).get("mean"), (row["foot"] or {}).get("mean"), row["jitter_ratio"],
                         row["skate_cm_s"])
    row["score"] = None if score is None else _f(score)
    # per type: joint errors in mm, "skate" in cm/s over that type's truly planted foot frames
    row["by_type"] = {t: {k: (_f((1e2 if k == "skate" else 1e3) * v[0] / v[1]) if v[1] else None)
                          for k, v in d.items()}
                      | {"samples": int(d["knee"][1])} for t, d in sorted(a.by_type.items())}
    if a.by_state:
        from ..fusion.grounding import FOOT_STATES
        frames = sum(c for _, c in a.by_state)
        total = sum(v for v, _ in a.by_state)
        # where the skating is: per state of the foot, its share of the truly planted foot-frames,
        # the shown foot's mean speed there (cm/s) and its share of all the skating
        row["skate_by_state"] = {name: {"frames": round(c / frames, 4) if frames else None,
                                        "cm_s": _f(100 * v / c) if c else None,
                                        "share": round(v / total, 4) if total > 0 else None}
                                 for name, (v, c) in zip(FOOT_STATES, a.by_state, strict=True)}
    return row


def format_systems(systems: dict, types: dict[str, int]) -> str:
    nw = max([16] + [len(n) for n in systems])
    lines = ["", "systems at 90 Hz (every fusion frame with the person in view; mm mean / p95):",
             f"{'system':{nw}} {'hip':>11} {'knee':>11} {'ankle':>11} {'foot':>11} {'rot °':>6} {'pelv °':>7} "
             f"{'jitter×':>8} {'skate cm/s':>11} {'score':>10}"]
    for name, r in systems.items():
        cells = [f"{r[k]['mean']:5.1f}/{r[k]['p95']:<5.0f}" if r[k] else f"{'—':>11}" for k in JOINT_TYPES]
        lines.append(f"{name:{nw}} {' '.join(cells)} {_nan(r['rot_deg']):>6.1f} {_nan(r['pelvis_deg']):>7.1f} "
                     f"{_nan(r['jitter_ratio']):>8.2f} {_nan(r['skate_cm_s']):>5.1f} "
                     f"(gt {_nan(r['skate_gt_cm_s']):.1f}) {_nan(r.get('score')):>5.2f}")
    names = list(systems)
    lines += ["", "per motion type, knee / foot mean mm, skating cm/s (motions):",
              f"{'type':12} " + " ".join(f"{n:>22}" for n in names)]
    for t in M.MOTION_TYPES:
        if t not in types:
            continue
        cells = []
        for n in names:
            d = systems[n]["by_type"].get(t)
            cells.append(f"{_nan(d and d['knee']):6.1f}/{_nan(d and d['foot']):<6.1f}"
                         f"{_nan(d and d.get('skate')):6.1f}")
        lines.append(f"{t + f' ({types[t]})':12} " + " ".join(f"{c:>22}" for c in cells))
    by_state = [n for n in names if systems[n].get("skate_by_state")]
    if by_state:
        lines += ["", "where the skating is: the grounding's foot on the truly planted foot-frames, "
                  "share of the frames / cm/s / share of the skating:",
                  f"{'foot':20} " + " ".join(f"{n:>22}" for n in by_state)]
        for st in systems[by_state[0]]["skate_by_state"]:
            cells = []
            for n in by_state:
                d = systems[n]["skate_by_state"][st]
                cells.append(f"{_nan(d['frames']):5.3f} {_nan(d['cm_s']):7.1f} {_nan(d['share']):5.3f}")
            lines.append(f"{st:20} " + " ".join(f"{c:>22}" for c in cells))
    lines.append("stance = camera lost (today's standing fallback); learned-devices = the learned lower body, "
                 "camera masked; stage = today's camera legs stage; learned+camera = the learned lower body "
                 "with the camera legs (fresh confident joints blended with the stage's prediction); "
                 "stage+learned = the camera stage with the learned legs in place of its stance; "
                 "all through grounding.  jitter× = mean jerk / the ground truth's.  score = ½ (knee / 65 + "
                 "foot / 95 mm) + jitter / 1.5 + skating / 8 cm/s (3 = every target met; lower is better).")
    with_cam = {n: systems[n]["score"] for n in ("stage+learned", "learned+camera")
                if n in systems and systems[n].get("score") is not None}
    if len(with_cam) == 2:
        best = min(with_cam, key=lambda n: with_cam[n])
        flag = str(best == "learned+camera").lower()
        lines.append(f"default by score: {best} ({with_cam[best]:.2f} against "
                     f"{max(with_cam.values()):.2f}; [lower_body] with_camera = {flag})")
    if any(n in systems for n, _ in TRACKER_ROWS.values()):
        lines.append("+ trackers = the stage with simulated Vive trackers (2 mm / 0.5° jitter, 100 ms dropouts, "
                     "mountings measured by a simulated T-pose calibration).")
    return "\n".join(lines)


def _f(x: float) -> float:
    return round(float(x), 2)


def _nan(x: float | None) -> float:
    return float("nan") if x is None else float(x)


def format_table(summary: dict) -> str:
    lines = [f"legs eval: {summary['motions']} motions, {summary['frames']} frames "
             f"({summary['frames_in_view']} with the person in view)",
             f"{'joint':6} {'camera mm':>10} {'fused mm':>9} {'p95':>6} {'stage mm':>9} {'conf.mm':>8} "
             f"{'conf%':>6} {'rot °':>6} {'paper mm':>9} {'target':>7}"]
    for kind, j in summary["joints"].items():
        if j["pos_fused_mm"] is None:
            continue
        lines.append(f"{kind:6} {j['pos_camera_mm']['mean']:>10.1f} {j['pos_fused_mm']['mean']:>9.1f} "
                     f"{j['pos_fused_mm']['p95']:>6.0f} {_nan((j.get('pos_stage_mm') or {}).get('mean')):>9.1f} "
                     f"{_nan(j['pos_fused_confident_mm']):>8.1f} "
                     f"{100 * (j['confident_fraction'] or 0):>6.1f} {j['rot_deg']['mean']:>6.1f} "
                     f"{_nan(j['paper_mm']):>9.0f} {_nan(j['target_mm']):>7.0f}")
    lines.append("paper: real camera, different protocol — not directly comparable. "
                 "camera = pelvis orientation from landmarks; fused = true pelvis orientation; "
                 "stage = legs stage + fusion stage code at 90 Hz: camera at 30 fps, estimates 40 ms after capture, "
                 "every fusion frame scored at its own time; pelvis hung where the camera sees the hips, "
                 "feet grounded on the motion's floor; the true upper body.")
    return "\n".join(lines)


def test_sequences(data: Path, limit: int | None = None, fps: float = 90.0, split: SplitFile | None = None,
                   options: ImportOptions | None = None) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """(motion id, root, local) of a folder's test motions (``training.split``, as `eval ik`:
    CMU's test subjects 01–30, HDM05's held-out actor, every motion of other folders; with
    ``split`` its test motions), one per motion id (the CMU copy holds some motions in
    several file formats)."""
    from ..mocap.loader import DEFAULT_IMPORT, LoadReport, discover, load_all
    from ..training.split import record_roles
    data = Path(data)
    refs = discover(data)
    roles = record_roles([r.record(data) for r in refs], "eval", split)
    report = LoadReport()
    seen: set[str] = set()
    for m in load_all(data, target_fps=fps, report=report, options=options or DEFAULT_IMPORT,
                      refs=[r for r, role in zip(refs, roles, strict=True) if role == "test"]):
        if m.ref.motion_id in seen:
            continue
        seen.add(m.ref.motion_id)
        yield m.ref.motion_id, m.data.root, m.data.local
        if limit is not None and len(seen) >= limit:
            break
    if report.skipped:
        log.warning("skipped %d files: %s", len(report.skipped), "; ".join(f"{f}: {why}" for f, why in report.skipped))


def run(sequences: Iterable[tuple[str, np.ndarray, np.ndarray]], seed: int = 0,
        noise: syn.NoiseModel | None = DEFAULT_NOISE, fps: float = 90.0, learned=None,
        descriptions: dict[str, str] | None = None, trackers: tuple[str, ...] = (), views: bool = False,
        contacts: str = "estimated") -> dict:
    """``learned``: a loaded lower-body model (adds its rows); ``descriptions``: motion id →
    CMU description, for the per-type breakdown; ``trackers``: ``TRACKER_ROWS`` keys;
    ``views``: add the several-cameras rows (``evaluation.legs_views``, own random draws)."""
    from . import legs_views
    rng = np.random.default_rng(seed)
    tracker_rng = np.random.default_rng([seed, 1])
    views_rng = np.random.default_rng([seed, 2])
    acc = Accumulator()
    views_acc: dict[str, SystemAcc] = {}
    for mid, root, local in sequences:
        mtype = M.motion_type((descriptions or {}).get(mid, ""))
        evaluate_motion(root, local, rng, acc, fps=fps, noise=noise, learned=learned, mtype=mtype,
                        trackers=trackers, tracker_rng=tracker_rng, contacts=contacts)
        if views:
            legs_views.evaluate_motion(root, local, views_rng, views_acc, fps=fps, mtype=mtype, learned=learned,
                                       noise=legs_views.VIEW_NOISE if noise is not None else None)
    out = summarize(acc)
    out["systems"] = summarize_systems(acc)
    if views:
        out["cameras"] = legs_views.summarize(views_acc)
    out["motion_types"] = dict(acc.types)
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", type=Path, default=Path("../shared/data/cmu"),
                   help="mocap folder (CMU: test subjects 01–30; HDM05: the held-out actor; see --split)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--limit", type=int, default=None, help="at most this many motions")
    p.add_argument("--noise", choices=("realistic", "none"), default="realistic",
                   help="landmark error model (none = exact landmarks, a solver self-check)")
    p.add_argument("--out", type=Path, default=Path("out/eval"), help="folder for eval_legs.json")
    p.add_argument("--model", default="lower_body.onnx",
                   help="learned lower-body model for the learned rows ('' = leave them out); a bare name is "
                        "looked up in $VIRTOOAIR_MODELS, else models/")
    p.add_argument("--views", choices=("all", "none"), default="all",
                   help="rows with 1 and 2 virtual cameras (front, + side 90°, + 45°), each with its own occlusion "
                        "(evaluation.legs_views); none = leave them out")
    p.add_argument("--contacts", choices=("estimated", "learned"), default=None,
                   help="what drives the learned rows' foot grounding (default: [lower_body] contacts)")
    p.add_argument("--trackers", default="", type=_tracker_items,
                   help="add rows with simulated Vive trackers: 'hip' (+ hip tracker) or 'hip,feet' (also + hip "
                        "and foot trackers)")


def _tracker_items(text: str) -> tuple[str, ...]:
    items = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [x for x in items if x not in TRACKER_ROWS]
    if bad:
        raise argparse.ArgumentTypeError(f"{','.join(bad)}: use hip or hip,feet")
    if "feet" in items and "hip" not in items:
        raise argparse.ArgumentTypeError("feet comes with the hip tracker: use hip,feet")
    return items


def main(args: argparse.Namespace) -> int:
    if not Path(args.data).is_dir():
        print(f"eval legs: mocap folder {args.data} does not exist (pass --data DIR)")
        return exit_codes.CONFIG
    from ..config import LowerBodyConfig
    t0 = time.perf_counter()
    noise = None if args.noise == "none" else syn.NoiseModel()
    learned = None
    if getattr(args, "model", ""):
        from ..learned_legs.model import LowerBodyModel, LowerBodyModelError
        from ..model_files import model_path
        try:
            learned = LowerBodyModel(model_path(args.model))
        except LowerBodyModelError as e:
            print(f"eval legs: {e}")
            return 2
    from ..commands.train import import_options
    try:
        options, split = import_options(args) if hasattr(args, "split") else (None, None)
    except ValueError as e:
        print(f"eval legs: {e}")
        return exit_codes.CONFIG
    summary = run(test_sequences(Path(args.data), args.limit, split=split, options=options), seed=args.seed,
                  noise=noise, learned=learned, descriptions=M.read_descriptions(Path(args.data)),
                  trackers=getattr(args, "trackers", ()), views=getattr(args, "views", "none") == "all",
                  contacts=getattr(args, "contacts", None) or LowerBodyConfig().contacts)
    if summary["motions"] == 0:
        print(f"eval legs: no usable test motions under {args.data}")
        return exit_codes.FAIL
    summary["noise"] = args.noise
    summary["contacts"] = getattr(args, "contacts", None) or LowerBodyConfig().contacts
    summary["seconds"] = round(time.perf_counter() - t0, 1)
    print(format_table(summary))
    print(format_systems(summary["systems"], summary["motion_types"]))
    if "cameras" in summary:
        from .legs_views import format_rows
        print(format_rows(summary["cameras"]))
    args.out.mkdir(parents=True, exist_ok=True)
    out = args.out / "eval_legs.json"
    out.write_text(json.dumps(summary, indent=2))
    print(f"\nwrote {out}")
    return 0
