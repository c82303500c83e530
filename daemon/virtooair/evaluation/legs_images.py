"""`virtooair eval legs --images DIR`: the per-frame camera path on still photographs
with 3-D ground truth, per pose model (lite / full / heavy) side by side.

Per image and model: the person detector (the detection nearest the file's ``center``
when given, else the best), its ROI, the landmark model, the lower-body solver
(camera_legs.solver) — what the legs stage does on a frame where tracking (re)starts — and
the solved legs posed on the SMPL rest skeleton in the camera's axes, hip-centred.

Metrics (ground truth: pose_npz; joint orders: joint_orders):

* detection rate: images where the detector found a person and the landmark model's
  pose flag confirmed it;
* direction errors (°) of each thigh (hip -> knee), shin (knee -> ankle) and foot
  (heel -> toe, or ankle -> toe without heels; only where the ground truth has toes),
  after one rotation fit on the hips and shoulders (the landmarks', hip-centred, onto
  the ground truth's): the camera-space leg directions an avatar would show, free of
  the ground truth's own camera frame;
* PA-MPJPE (mm) of the hips, knees and ankles: of the solved legs (SMPL proportions) and,
  to separate the pose model from the solver, of the landmarks themselves;
* ms per image: detector + landmarks + solver, one intra-op thread.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import exit_codes
from ..camera_legs import landmarks as lm
from ..camera_legs import solver
from ..core import fk, quat, smpl
from . import joint_orders as jo
from . import pose_metrics as pm
from . import pose_npz

SIDES = {"l": "left", "r": "right"}
SEGMENTS = ("thigh", "shin", "foot")
PA_JOINTS = ("hip", "knee", "ankle")
OUT_FILE = "eval_legs_images.json"


@dataclass
class Estimate:
    """One model's output on one image, hip-centred, in the camera's axes."""
    legs: dict[str, np.ndarray]        # "l_hip" ... "r_toe" of the solved, posed legs
    landmarks: dict[str, np.ndarray]   # the same names + shoulders, straight from the model
    ms: float


@dataclass
class ModelScores:
    """What one model scored over a folder (per-image values, summarised by ``summary``)."""
    images: int = 0
    detected: int = 0
    no_fit: int = 0
    angles: dict[str, list[float]] = field(default_factory=lambda: {s: [] for s in SEGMENTS})
    pa_solver_mm: list[float] = field(default_factory=list)
    pa_landmarks_mm: list[float] = field(default_factory=list)
    ms: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        def stats(v: list[float]) -> dict[str, Any]:
            a = np.asarray([x for x in v if math.isfinite(x)])
            return {"n": int(a.size), "mean": float(a.mean()) if a.size else None,
                    "median": float(np.median(a)) if a.size else None}
        ms = np.asarray(self.ms)
        return {"images": self.images, "detected": self.detected,
                "detection_rate": self.detected / self.images if self.images else None,
                "no_rotation_fit": self.no_fit,
                "angle_deg": {s: stats(v) for s, v in self.angles.items()},
                "pa_mpjpe_mm": {"solver": stats(self.pa_solver_mm), "landmarks": stats(self.pa_landmarks_mm)},
                "ms_per_image": {"p50": float(np.median(ms)) if ms.size else None,
                                 "mean": float(ms.mean()) if ms.size else None}}


# ---------------------------------------------------------------- the camera path
def posed_legs(sol: solver.LegSolution) -> dict[str, np.ndarray]:
    """The solved leg rotations posed on the SMPL rest skeleton with the landmarks' pelvis
    orientation: hips, knees, ankles, heels and toes in the camera's axes, mid-hip at 0."""
    local = quat.identity((smpl.NUM_JOINTS,))
    local[0] = sol.pelvis_camera
    for i, j in enumerate(solver.LEG_JOINTS):
        local[j] = sol.local[i]
    gpos, grot = fk.forward_kinematics(np.zeros(3), local)
    out: dict[str, np.ndarray] = {}
    for s, side in SIDES.items():
        rest = lm.rest_points(side)
        a = smpl.J[f"{side}_ankle"]
        for name in ("hip", "knee", "ankle"):
            out[f"{s}_{name}"] = gpos[smpl.J[f"{side}_{name}"]]
        for name in ("heel", "toe"):
            out[f"{s}_{name}"] = gpos[a] + quat.rotate(grot[a], rest[name] - rest["ankle"])
    mid = 0.5 * (out["l_hip"] + out["r_hip"])
    return {k: v - mid for k, v in out.items()}


def landmark_points(world: np.ndarray) -> dict[str, np.ndarray]:
    """Leg landmarks and shoulders of BlazePose world landmarks (33, 3) under the joint
    names of joint_orders, mid-hip at 0."""
    out = {}
    for s, side in SIDES.items():
        for name, i in lm.SIDES[side].items():     # hip, knee, ankle, heel, toe
            out[f"{s}_{name}"] = world[i]
    out["l_shoulder"], out["r_shoulder"] = world[lm.LEFT_SHOULDER], world[lm.RIGHT_SHOULDER]
    mid = 0.5 * (out["l_hip"] + out["r_hip"])
    return {k: np.asarray(v, np.float64) - mid for k, v in out.items()}


class ImageLegs:
    """The per-frame camera path on one still image with one pose model (a BlazePose)."""

    def __init__(self, pose: Any) -> None:
        from ..camera_legs.vision.roi import RotatedRect  # cv2: imported only when evaluating
        self.pose = pose
        # The first inferences of a session allocate its buffers: keep them out of the timings.
        blank = np.zeros((256, 256, 3), np.uint8)
        pose.detect(blank)
        pose.landmarks(blank, RotatedRect(128.0, 128.0, 200.0, 200.0))

    def __call__(self, image: np.ndarray, center: np.ndarray | None = None) -> Estimate | None:
        t0 = time.perf_counter()
        dets = self.pose.detect(image)
        if not dets:
            return None
        if center is not None:
            det = min(dets, key=lambda d: float(np.linalg.norm(d.keypoints[0] - center)))
        else:
            det = max(dets, key=lambda d: d.score)
        res = self.pose.landmarks(image, self.pose.roi_from_detection(det))
        if not res.present:
            return None
        sol = solver.solve(res.world, res.visibility)
        ms = (time.perf_counter() - t0) * 1e3
        return Estimate(posed_legs(sol), landmark_points(res.world), ms)


# ---------------------------------------------------------------- scoring
def _centred(joints: dict[str, np.ndarray]) -> dict[str, np.ndarray] | None:
    if "l_hip" not in joints or "r_hip" not in joints:
        return None
    mid = 0.5 * (joints["l_hip"] + joints["r_hip"])
    return {k: v - mid for k, v in joints.items()}


FIT_JOINTS = ("l_hip", "r_hip", "l_shoulder", "r_shoulder")


def _seg(pts: dict[str, np.ndarray], side: str, a: str, b: str) -> np.ndarray:
    return pts[f"{side}_{b}"] - pts[f"{side}_{a}"]


def score(est: Estimate, gt_joints: dict[str, np.ndarray], acc: ModelScores) -> None:
    """Add one detected image's errors to ``acc``."""
    gt = _centred(gt_joints)
    if gt is None or not all(k in gt for k in FIT_JOINTS):
        acc.no_fit += 1
        return
    r = pm.fit_rotation(np.stack([est.landmarks[k] for k in FIT_JOINTS]), np.stack([gt[k] for k in FIT_JOINTS]))
    legs = {k: r @ v for k, v in est.legs.items()}
    for s in SIDES:
        for name, (a, b) in (("thigh", ("hip", "knee")), ("shin", ("knee", "ankle"))):
            if f"{s}_{a}" in gt and f"{s}_{b}" in gt:
                acc.angles[name].append(pm.angle_deg(_seg(legs, s, a, b), _seg(gt, s, a, b)))
        if f"{s}_toe" in gt:
            a = "heel" if f"{s}_heel" in gt else ("ankle" if f"{s}_ankle" in gt else "")
            if a:
                acc.angles["foot"].append(pm.angle_deg(_seg(legs, s, a, "toe"), _seg(gt, s, a, "toe")))
    names = [f"{s}_{j}" for s in SIDES for j in PA_JOINTS if f"{s}_{j}" in gt]
    if len(names) >= 4:
        g = np.stack([gt[k] for k in names])
        acc.pa_solver_mm.append(1e3 * pm.pa_mpjpe(np.stack([legs[k] for k in names]), g))
        acc.pa_landmarks_mm.append(1e3 * pm.pa_mpjpe(np.stack([est.landmarks[k] for k in names]), g))


def evaluate(gt: pose_npz.GroundTruth, models: dict[str, Callable[..., Estimate | None]],
             read: Callable[[Path], np.ndarray | None] | None = None) -> dict[str, Any]:
    """Every sample through every model; images that cannot be read are reported and
    left out for all models alike."""
    if read is None:
        import cv2

        def read(p: Path) -> np.ndarray | None:
            return cv2.imread(str(p), cv2.IMREAD_COLOR)
    problems = list(gt.problems)
    scores = {name: ModelScores() for name in models}
    for sample in gt.samples:
        where = f"{sample.source}: key 'imgname' -> {sample.image.name}"
        if not sample.image.is_file():
            problems.append(f"{where}: no such file ({sample.image})")
            continue
        image = read(sample.image)
        if image is None or image.ndim != 3 or image.shape[2] != 3 or min(image.shape[:2]) < 16:
            problems.append(f"{where}: not a readable colour image")
            continue
        for name, run in models.items():
            acc = scores[name]
            acc.images += 1
            est = run(image, sample.center)
            if est is None:
                continue
            acc.detected += 1
            acc.ms.append(est.ms)
            score(est, sample.joints, acc)
    return {"files": gt.files, "samples": len(gt.samples), "problems": problems,
            "models": {n: s.summary() for n, s in scores.items()}}


# ---------------------------------------------------------------- report
def _fmt(v: float | None, unit: str = "", digits: int = 1) -> str:
    return "—" if v is None else f"{v:.{digits}f}{unit}"


def format_table(res: dict[str, Any]) -> str:
    names = list(res["models"])
    ms = res["models"]
    width = 24
    lines = [f"eval legs --images: {res['samples']} images from {res['files']} .npz file(s), "
             f"{len(res['problems'])} problem(s)",
             f"{'':<{width}}" + "".join(f"{n:>16}" for n in names)]

    def row(label: str, cells: list[str]) -> None:
        lines.append(f"{label:<{width}}" + "".join(f"{c:>16}" for c in cells))
    row("images", [str(ms[n]["images"]) for n in names])
    row("detection rate", [_fmt(None if ms[n]["detection_rate"] is None else 100 * ms[n]["detection_rate"], " %")
                           for n in names])
    for s in SEGMENTS:
        row(f"{s} angle mean / med", [f"{_fmt(ms[n]['angle_deg'][s]['mean'])} / "
                                      f"{_fmt(ms[n]['angle_deg'][s]['median'])}°" for n in names])
    for k, label in (("solver", "PA-MPJPE legs (mm)"), ("landmarks", "PA-MPJPE landmarks (mm)")):
        row(label, [f"{_fmt(ms[n]['pa_mpjpe_mm'][k]['mean'], '', 0)} / {_fmt(ms[n]['pa_mpjpe_mm'][k]['median'], '', 0)}"
                    for n in names])
    row("ms per image p50", [_fmt(ms[n]["ms_per_image"]["p50"]) for n in names])
    lines.append("(angles after one rotation fit on hips + shoulders; PA-MPJPE of hips, knees, ankles: mean / median)")
    for p in res["problems"]:
        lines.append(f"  problem: {p}")
    return "\n".join(lines)


# ---------------------------------------------------------------- CLI
def _models_list(text: str) -> tuple[str, ...]:
    from ..camera_legs.vision.blazepose import ALL_MODELS
    items = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [x for x in items if x not in ALL_MODELS]
    if bad or not items:
        raise argparse.ArgumentTypeError(f"{','.join(bad) or text!r}: use a subset of {','.join(ALL_MODELS)}")
    return items


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--images", type=Path, default=None,
                   help="evaluate the camera path on still images instead: DIR of .npz ground truth (imgname, S) "
                        f"and the images they name; writes OUT/{OUT_FILE}")
    p.add_argument("--joints", default="h36m",
                   help="joint order of S with --images: h36m, mpi_inf_3dhp or a .json list of names")
    p.add_argument("--models", default="lite,full,heavy", type=_models_list,
                   help="pose models to compare with --images (comma-separated; <model>_int8: a file made by "
                        "models/convert_blazepose.py --int8 --ship)")


def main(args: argparse.Namespace) -> int:
    root: Path = args.images
    if not root.is_dir():
        print(f"eval legs --images: {root} is not a folder")
        return exit_codes.CONFIG
    try:
        order = jo.resolve(args.joints)
    except jo.JointOrderError as e:
        print(f"eval legs --joints: {e}")
        return exit_codes.CONFIG
    from ..camera_legs.vision.blazepose import BlazePose, ModelMissingError
    t0 = time.perf_counter()
    models: dict[str, Callable[..., Estimate | None]] = {}
    load_problems = []
    for name in args.models:
        try:
            models[name] = ImageLegs(BlazePose(intra_op_threads=1, model=name))
        except (ModelMissingError, OSError) as e:
            load_problems.append(f"model {name}: {e}")
    if not models:
        print("eval legs --images: no pose model could be loaded: " + "; ".join(load_problems))
        return exit_codes.CONFIG
    res = evaluate(pose_npz.read_dir(root, order), models)
    res["problems"] = load_problems + res["problems"]
    res["joints"] = args.joints
    res["seconds"] = round(time.perf_counter() - t0, 1)
    print(format_table(res))
    args.out.mkdir(parents=True, exist_ok=True)
    out = args.out / OUT_FILE
    out.write_text(json.dumps(res, indent=2))
    print(f"\nwrote {out}")
    if not any(m["detected"] for m in res["models"].values()):
        return exit_codes.FAIL
    return 0
