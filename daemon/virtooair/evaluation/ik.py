"""Table 1 of the paper on the CMU test subjects: upper-body IK methods side by side.

Every method sees the same frames and the same virtual Vive signals; spine3 is aligned
to ground truth (paper §4).  Metrics over neck, head, collars, shoulders, elbows and
wrists: MPJPE (mm, joint positions) and MPJRE (degrees, eq. 1 on local rotations).
Time per frame: wall time of the method's single-frame call (mean and p99, this machine).
The root table compares spine3 position/rotation from the learned models with the
head-rotation heuristic (spine3 turned like the head, neck straight).

``evaluate_scaled`` replays the same motions with differently built people: every test
motion gets its own body with each limb scaled by U(1 − spread, 1 + spread)
(``training.body``); the devices follow that body, and each body is calibrated as a live
user is: ``calibration.measure`` on the virtual devices of that body holding a still T-pose
on the floor (``calibrate``), its arm span and head height carried as float32 the way a
tracker sample carries them.  The learned + CCD rows then solve on the skeleton that
calibration gives (``core.body_scale``, as the live stage does); the analytic baselines
keep the default body, and a "default body" row shows the learned + CCD solve without the
calibrated skeleton (what the live stage did before issue 28).  Rotation errors compare
like with like (the pose is the same); position errors place the predicted rotations on
the true body.
"""
from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import calibration
from ..core import body_scale, fk, quat, smpl
from ..ik import ccd
from ..ik import chain as ch
from ..ik.baselines import fabrik, limb
from ..mocap.loader import DEFAULT_IMPORT, GENERIC_SUBJECT_BASE, ImportOptions
from ..training import body, dataset
from ..training.dataset import IKData, Signals, virtual_vive
from ..training.split import SplitFile, frames_with, motion_roles
from ..upper_body import assemble as asm
from ..upper_body import chest
from ..upper_body.features import build_inputs, default_arm_span, stack_window
from ..upper_body.onnx_model import IKModel

J = smpl.J


@dataclass
class Row:
    method: str
    mpjpe_mm: float
    mpjre_deg: float
    ms_mean: float
    ms_p99: float
    per_joint_mpjpe_mm: dict[str, float]
    per_joint_mpjre_deg: dict[str, float]
    note: str = ""
    # motion class (HDM05's, where the data has them) → (MPJPE mm, MPJRE °, frames)
    per_class: dict[str, tuple[float, float, int]] = field(default_factory=dict)


class _Frame:
    """One test frame's inputs, handed to a method."""

    def __init__(self, sig: Signals, i: int, span: float, sk: asm.Skeleton = asm.DEFAULT_SKELETON) -> None:
        self.index = i
        self.span = span                    # the arm span calibration reports for this person
        self.sk = sk                        # the skeleton that person's calibration gives
        self.hmd_pos, self.hmd_rot = sig.hmd_pos[i], sig.hmd_rot[i]
        self.ctrl_pos, self.ctrl_rot = sig.ctrl_pos[i], sig.ctrl_rot[i]
        self.s3_pos, self.s3_rot = sig.gpos[i, J["spine3"]], sig.grot[i, J["spine3"]]
        self.t = asm.device_targets(self.hmd_pos, self.hmd_rot, self.ctrl_pos, self.ctrl_rot)


Method = Callable[[_Frame, np.ndarray | None], asm.UpperBody]   # (frame, previous local or None)


def _aim_neck(ub: asm.UpperBody, t: asm.Targets, solve: ccd.Solve = ccd.solve) -> None:
    r = solve(asm.NECK, ub.spine3_pos, ub.spine3_rot, ub.local[[J["neck"]]], t.head_pos, max_iter=1)
    ub.local[J["neck"]] = r.local[0]


def _solver_method(kind: str, solve: ccd.Solve = ccd.solve) -> Method:
    """Limb / CCD / FABRIK on both arms (+ a one-joint aim of the neck at the head)."""
    def run(f: _Frame, prev: np.ndarray | None) -> asm.UpperBody:
        local = quat.identity((smpl.NUM_JOINTS,))
        if prev is not None and kind != "limb":
            local[:] = prev                                 # warm start from the last frame
        else:
            for c in asm.ARMS.values():
                local[list(c.joints)] = ch.rest_bent(c)
        ub = asm.UpperBody(f.s3_pos, f.s3_rot, local)
        _aim_neck(ub, f.t, solve)
        for side, c in asm.ARMS.items():
            idx = list(c.joints)
            if kind == "limb":
                r = limb.solve(c, side, f.s3_pos, f.s3_rot, local[idx], f.t.wrist_pos[side])
            elif kind == "ccd":
                r = solve(c, f.s3_pos, f.s3_rot, local[idx], f.t.wrist_pos[side])
            else:
                r = fabrik.solve(c, f.s3_pos, f.s3_rot, local[idx], f.t.wrist_pos[side])
            local[idx] = r.local
        return asm.finish(ub, f.t)
    return run


def _learned_method(model: IKModel, with_ccd: bool, windows: np.ndarray | None = None,
                    span_reach: bool = False, solve: ccd.Solve = ccd.solve, default_body: bool = False) -> Method:
    """``windows``: a window model's inputs per evaluated frame (``window_inputs``).
    CCD solves on the frame's calibrated skeleton (the live stage's), or with
    ``default_body`` on the default one.  ``span_reach``: the default body, CCD aiming at
    the wrist targets pulled toward spine3 by default span / calibrated span — the issue 17
    approximation of solving at the user's scale (evaluation only)."""
    default_span = default_arm_span()

    def run(f: _Frame, prev: np.ndarray | None) -> asm.UpperBody:
        x, h = model.build_inputs(f.hmd_pos, f.hmd_rot, f.ctrl_pos, f.ctrl_rot, f.span)
        q = model.predict(x if windows is None else windows[f.index])
        sk = asm.DEFAULT_SKELETON if default_body or span_reach else f.sk
        ub = asm.from_network(q, h, f.t, spine3_rot=f.s3_rot, spine3_pos=f.s3_pos, sk=sk)
        if not with_ccd:
            return ub
        t = f.t
        if span_reach:
            k = default_span / f.span
            t = asm.Targets(t.head_pos, t.head_rot, {s: f.s3_pos + (w - f.s3_pos) * k for s, w in t.wrist_pos.items()},
                            t.wrist_rot, t.heading)
        return asm.refine(ub, t, solve=solve, sk=sk, swivel_weights=model.swivel)
    return run


def test_data(data_dir: Path, cache: Path, subjects: str = "1-30", options: ImportOptions = DEFAULT_IMPORT,
              split: SplitFile | None = None) -> IKData:
    """The frames to evaluate: with a split file its test motions; else CMU-named motions of
    ``subjects`` and the test motions of other folders (``training.split``: HDM05's held-out
    actor, every motion of a folder without a default split)."""
    data = dataset.load_cached(data_dir, cache, options=options)
    if split is not None:
        return frames_with(data, motion_roles(data, "eval", split), "test")
    want = dataset.parse_subjects(subjects)
    roles = motion_roles(data, "eval")
    keep = [i for i, rec in enumerate(data.meta["motions"])
            if (roles[i] == "test" if not rec.get("cmu", True) else int(rec["subject"]) in want)]
    return data.subset(np.isin(data.motion, keep))


def _upper_fk(s3p: np.ndarray, s3r: np.ndarray, local: np.ndarray, offsets: np.ndarray | None) -> np.ndarray:
    """``asm.upper_fk`` on the given bodies (None: the default one)."""
    if offsets is None:
        return asm.upper_fk(s3p, s3r, local)
    loc = np.array(local, dtype=np.float64, copy=True)
    loc[:, 0] = s3r
    loc[:, [J["spine1"], J["spine2"], J["spine3"]]] = quat.identity()
    lift = offsets[:, J["spine1"]] + offsets[:, J["spine2"]] + offsets[:, J["spine3"]]
    return fk.forward_kinematics(s3p - quat.rotate(s3r, lift), loc, offsets)[0]


def _metrics(pred_local: np.ndarray, data: IKData, sig: Signals,
             offsets: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    s3p, s3r = sig.gpos[:, J["spine3"]], sig.grot[:, J["spine3"]]
    pos = _upper_fk(s3p, s3r, pred_local, offsets)
    idx = list(asm.EVAL_INDICES)
    pe = np.linalg.norm(pos[:, idx] - sig.gpos[:, idx], axis=-1) * 1000.0
    re = np.rad2deg(quat.geodesic_angle(pred_local[:, idx], data.local[:, idx]))
    return pe, re


def run_method(name: str, method: Method, data: IKData, sig: Signals, note: str = "",
               spans: np.ndarray | None = None, offsets: np.ndarray | None = None,
               skeletons: list[asm.Skeleton] | None = None) -> Row:
    """``skeletons``: each frame's calibrated skeleton (None: the default body's)."""
    n = len(data)
    spans = np.full(n, default_arm_span()) if spans is None else spans
    out = np.empty((n, smpl.NUM_JOINTS, 4))
    times = np.empty(n)
    prev = None
    for i in range(n):
        if i > 0 and data.motion[i] != data.motion[i - 1]:
            prev = None
        f = _Frame(sig, i, float(spans[i]), asm.DEFAULT_SKELETON if skeletons is None else skeletons[i])
        t0 = time.perf_counter()
        ub = method(f, prev)
        times[i] = time.perf_counter() - t0
        out[i] = ub.local
        prev = ub.local
    pe, re = _metrics(out, data, sig, offsets)
    return Row(name, float(pe.mean()), float(re.mean()), float(times.mean() * 1e3),
               float(np.percentile(times, 99) * 1e3),
               {j: float(v) for j, v in zip(asm.EVAL_JOINTS, pe.mean(axis=0), strict=True)},
               {j: float(v) for j, v in zip(asm.EVAL_JOINTS, re.mean(axis=0), strict=True)}, note,
               _per_class(data, pe, re))


def _per_class(data: IKData, pe: np.ndarray, re: np.ndarray) -> dict[str, tuple[float, float, int]]:
    """Errors per frame (N, joints) → per motion class; {} when the motions have none."""
    recs = data.meta.get("motions", [])
    if len(recs) != len(data.motion_ids) or not any(r.get("motion_class") for r in recs):
        return {}
    cls = np.array([str(recs[m].get("motion_class") or "(none)") for m in data.motion])
    return {c: (float(pe[cls == c].mean()), float(re[cls == c].mean()), int((cls == c).sum()))
            for c in sorted(set(cls.tolist()))}


def window_inputs(model: IKModel, full: IKData, sig: Signals | None = None,
                  spans: np.ndarray | None = None) -> np.ndarray:
    """A window model's inputs for every frame of ``full`` (all frames of each motion at
    the data rate, before any stride), from the same per-frame builder."""
    fps = float(full.meta.get("fps", 30.0))
    step = int(round(model.window_dt_s * fps))
    if step < 1 or abs(step / fps - model.window_dt_s) > 1e-3:
        raise ValueError(f"{model.path}: window step {model.window_dt_s} s is not a whole number of "
                         f"frames at the data's {fps:g} fps")
    sig = sig or full.signals()
    x, _ = build_inputs(sig.hmd_pos, sig.hmd_rot, sig.ctrl_pos[:, 0], sig.ctrl_pos[:, 1],
                        default_arm_span() if spans is None else spans, model.input_frame)
    return stack_window(x, full.motion, model.window, step)


def root_rows(models: dict[str, IKModel], data: IKData, sig: Signals,
              windows: dict[str, np.ndarray] | None = None, spans: np.ndarray | None = None,
              fps: float = dataset.DEFAULT_FPS) -> list[dict]:
    """spine3 position (mm) and rotation (deg) error: learned models (each also with the live
    solver's chest smoothing, frames ``fps`` apart) vs head heuristic."""
    s3p, s3r = sig.gpos[:, J["spine3"]], sig.grot[:, J["spine3"]]
    t = asm.device_targets(sig.hmd_pos, sig.hmd_rot, sig.ctrl_pos, sig.ctrl_rot)
    rows = []
    for name, model in models.items():
        x, h = model.build_inputs(sig.hmd_pos, sig.hmd_rot, sig.ctrl_pos, sig.ctrl_rot,
                                  default_arm_span() if spans is None else spans)
        if windows and name in windows:
            x = windows[name]
        q = model.predict(x).astype(np.float64)
        rot = quat.normalize(quat.mul(h, q[:, 0]))
        pos = asm.spine3_from_head(t.head_pos, rot, q[:, 1])
        rows.append(_root_row(name, pos, rot, s3p, s3r))
        rot, neck = smoothed_chest(rot, q[:, 1], sig.hmd_rot, data.motion, fps)
        pos = asm.spine3_from_head(t.head_pos, rot, neck)
        rows.append(_root_row(f"{name} + chest smoothing", pos, rot, s3p, s3r))
    # Heuristic: spine3 turned like the head, neck straight.
    rot = t.head_rot
    pos = asm.spine3_from_head(t.head_pos, rot, quat.identity((len(data),)))
    rows.append(_root_row("head-rotation heuristic", pos, rot, s3p, s3r))
    return rows


def smoothed_chest(rot: np.ndarray, neck: np.ndarray, hmd_rot: np.ndarray, motion: np.ndarray, fps: float,
                   tau_s: float = chest.TAU_S) -> tuple[np.ndarray, np.ndarray]:
    """The network's spine3 and neck (N, 4 each) as the live solver shows them
    (``upper_body.chest``), each motion's frames in order at ``fps`` from a fresh filter.  The
    evaluation's random yaw per frame does not matter: the filter runs relative to the
    headset's heading, which turns with the frame, and the neck is local to spine3."""
    out, out_neck = np.empty_like(rot), np.empty_like(neck)
    for m in np.unique(motion):
        c = chest.Chest(tau_s)
        for k, i in enumerate(np.flatnonzero(motion == m).tolist()):
            out[i], out_neck[i] = c.smooth(tuple(rot[i].tolist()), tuple(neck[i].tolist()),
                                           tuple(hmd_rot[i].tolist()), int(round(k * 1e9 / fps)))
    return out, out_neck


def _root_row(name: str, pos: np.ndarray, rot: np.ndarray, gp: np.ndarray, gr: np.ndarray) -> dict:
    return {"method": name, "spine3_pos_mm": float(np.linalg.norm(pos - gp, axis=-1).mean() * 1000),
            "spine3_mpjre_deg": float(np.rad2deg(quat.geodesic_angle(rot, gr)).mean())}


def evaluate(data: IKData, models: dict[str, Path], best: str, paper: str = "paper", stride: int = 1,
             bodies: np.ndarray | None = None, solve: ccd.Solve = ccd.solve) -> dict:
    """Full Table 1 + root table as a JSON-able dict.  ``models``: name → ONNX path.

    ``stride`` > 1 evaluates every stride-th frame (window models still see their past
    frames at the data rate).  ``bodies`` (N, 24, 3): each frame's true body (rest
    offsets; default: the SMPL default body).  ``solve``: the CCD (``ccd.solve`` or the
    compiled ``native.upper.CompiledCCD.solve``)."""
    loaded = {k: IKModel(p) for k, p in models.items()}
    keep = np.arange(len(data)) % max(1, stride) == 0
    full_sig = virtual_vive(data.root, data.local, bodies) if bodies is not None else data.signals()
    full_spans = body.arm_span(bodies) if bodies is not None else None
    windows = {k: window_inputs(m, data, full_sig, full_spans)[keep] for k, m in loaded.items() if m.window > 1}
    if stride > 1:
        data = data.subset(keep)
        bodies = bodies[keep] if bodies is not None else None
    sig = virtual_vive(data.root, data.local, bodies) if bodies is not None else data.signals()
    spans = body.arm_span(bodies) if bodies is not None else None
    skeletons = calibrated_skeletons(bodies) if bodies is not None else None
    fps = float(data.meta.get("fps", dataset.DEFAULT_FPS)) / max(1, stride)     # the evaluated frames' rate

    def row(name: str, method: Method, note: str = "") -> Row:
        return run_method(name, method, data, sig, note, spans, bodies, skeletons)
    rows = [
        row("Limb (analytic two-bone)", _solver_method("limb", solve),
            "closed form; pole down/back/out in the torso frame"),
        row("CCD", _solver_method("ccd", solve),
            f"tol {ccd.DEFAULT_TOL * 1e3:g} mm, ≤ {ccd.DEFAULT_MAX_ITER} sweeps, warm start"),
        row("FABRIK", _solver_method("fabrik", solve),
            f"tol {fabrik.DEFAULT_TOL * 1e3:g} mm, ≤ {fabrik.DEFAULT_MAX_ITER} passes, warm start"),
        row(f"learned ({paper})", _learned_method(loaded[paper], False, windows.get(paper))),
        row(f"learned ({paper}) + CCD", _learned_method(loaded[paper], True, windows.get(paper), solve=solve)),
    ]
    if best != paper:
        rows.append(row(f"best ({best})", _learned_method(loaded[best], False, windows.get(best))))
        rows.append(row(f"best ({best}) + CCD", _learned_method(loaded[best], True, windows.get(best), solve=solve)))
    if bodies is not None:
        rows.append(row(f"best ({best}) + CCD, reach ÷ span", _learned_method(loaded[best], True, windows.get(best),
                                                                             span_reach=True, solve=solve),
                        "default body, wrist targets scaled toward spine3 by default/calibrated span (not live)"))
        rows.append(row(f"best ({best}) + CCD, default body", _learned_method(loaded[best], True, windows.get(best),
                                                                             solve=solve, default_body=True),
                        "CCD on the default skeleton, as live before issue 28"))
    return {"frames": len(data), "motions": int(len(np.unique(data.motion))),
            "subjects": sorted(int(s) for s in np.unique(data.subject)), "people": _people(data),
            "joints": list(asm.EVAL_JOINTS),
            "table1": [r.__dict__ for r in rows], "root": root_rows(loaded, data, sig, windows, spans, fps),
            "stride": stride, "models": {k: str(p) for k, p in models.items()}}


def _people(data: IKData) -> dict[str, str]:
    """Subject number → the person's name where the data knows it (HDM05 actors)."""
    recs = data.meta.get("motions", [])
    used = {int(m) for m in np.unique(data.motion)}
    return {str(r["subject"]): str(r["person"]) for i, r in enumerate(recs)
            if i in used and r.get("person") and "subject" in r}


def calibrate(b: np.ndarray) -> calibration.Calibration:
    """What ``calibration.measure`` reads on body ``b`` (24, 3) holding a still T-pose,
    standing on the floor (``core.body_scale.standing_pelvis_height``): its virtual
    headset and controllers."""
    root = np.array([[0.0, float(body_scale.standing_pelvis_height(b)), 0.0]])
    sig = virtual_vive(root, quat.identity((1, smpl.NUM_JOINTS)), b[None])
    return calibration.measure(sig.hmd_pos, sig.ctrl_pos[:, 0], sig.ctrl_pos[:, 1], source="evaluation T-pose")


def calibrated_skeleton(b: np.ndarray) -> asm.Skeleton:
    """The skeleton the live solver takes for the person with body ``b``: ``calibrate``,
    the values as float32 as a tracker sample carries them, ``body_scale.from_calibration``."""
    cal = calibrate(b)
    return asm.skeleton(body_scale.from_calibration(float(np.float32(cal.arm_span)),
                                                    float(np.float32(cal.head_height))))


def calibrated_skeletons(bodies: np.ndarray) -> list[asm.Skeleton]:
    """``calibrated_skeleton`` of every frame's body (N, 24, 3), once per distinct body."""
    flat = bodies.reshape(len(bodies), -1)
    uniq, inv = np.unique(flat, axis=0, return_inverse=True)
    sks = [calibrated_skeleton(u.reshape(smpl.NUM_JOINTS, 3)) for u in uniq]
    return [sks[k] for k in np.asarray(inv).reshape(-1)]


def test_bodies(data: IKData, spread: float, seed: int = 0) -> np.ndarray:
    """One random body per motion (``training.body.random_bodies``, seeded per motion id so
    a motion's body does not depend on which others are evaluated), per frame (N, 24, 3)."""
    return body.per_motion(data.motion_ids, data.motion, spread, seed)


def evaluate_scaled(data: IKData, models: dict[str, Path], best: str, paper: str = "paper", stride: int = 1,
                    spread: float = 0.15, seed: int = 0, solve: ccd.Solve = ccd.solve) -> dict:
    """``evaluate`` on bodies scaled ±``spread`` per limb (one per motion); adds the arm
    spans calibration would report (min / median / max)."""
    bodies = test_bodies(data, spread, seed)
    res = evaluate(data, models, best, paper, stride, bodies, solve)
    spans = body.arm_span(bodies[np.unique(data.motion, return_index=True)[1]])
    res.update(spread=spread, seed=seed, arm_span_m=[float(spans.min()), float(np.median(spans)), float(spans.max())])
    res["uniform"] = uniform_rows(data, models[best], best, stride, solve=solve)
    return res


def uniform_rows(data: IKData, model: Path, name: str, stride: int = 1,
                 scales: tuple[float, ...] = (0.85, 1.15), solve: ccd.Solve = ccd.solve) -> list[dict]:
    """The best model + CCD on people built like the default body but ``scales`` times its
    size (every limb alike), as live (their calibrated skeleton) and with the span-scaled reach."""
    m = IKModel(model)
    sub = data.subset(np.arange(len(data)) % max(1, stride) == 0) if stride > 1 else data
    out = []
    for sc in scales:
        b = np.broadcast_to(body.scaled(np.full(len(body.LIMB_GROUPS), sc)), (len(sub), smpl.NUM_JOINTS, 3)).copy()
        sig = virtual_vive(sub.root, sub.local, b)
        spans = body.arm_span(b)
        sks = [calibrated_skeleton(b[0])] * len(sub)
        for reach in (False, True):
            if m.window > 1:
                continue            # window inputs per body are not built here
            r = run_method(f"best ({name}) + CCD" + (", reach ÷ span" if reach else ""),
                           _learned_method(m, True, None, reach, solve), sub, sig, "", spans, b, sks)
            out.append({"scale": sc, "arm_span_m": float(spans[0]), **r.__dict__})
    return out


def markdown(res: dict) -> str:
    every = f" (every {res['stride']}-th frame)" if res.get("stride", 1) > 1 else " (all frames)"
    cmu = [s for s in res["subjects"] if s < GENERIC_SUBJECT_BASE]
    people = res.get("people", {})
    named = [f"{people[str(s)]} ({s})" for s in res["subjects"] if str(s) in people]
    others = len(res["subjects"]) - len(cmu) - len(named)
    who = ", ".join([f"subjects {', '.join(str(s) for s in cmu)}"] * bool(cmu)
                    + [f"{'actor' if len(named) == 1 else 'actors'} {', '.join(named)}"] * bool(named)
                    + [f"{others} other {'person' if others == 1 else 'people'} (one per folder)"] * bool(others))
    lines = [f"Test frames: {res['frames']}{every} from {res['motions']} motions, {who} "
             "(spine3 aligned to ground truth).", ""]
    lines += _tables(res)
    sc = res.get("scaled")
    if sc:
        lo, med, hi = sc["arm_span_m"]
        lines += ["", f"### Same motions on bodies scaled ±{100 * sc['spread']:g} % per limb", "",
                  f"One body per motion, every limb group scaled by U({1 - sc['spread']:g}, {1 + sc['spread']:g}) "
                  f"(seed {sc['seed']}); calibrated arm spans {lo:.2f} / {med:.2f} / {hi:.2f} m (min / median / max; "
                  f"default body {default_arm_span():.2f} m); each body calibrated from its T-pose, the learned "
                  "+ CCD rows solve on the skeleton that calibration gives (the analytic baselines on the default "
                  "body).", ""]
        lines += _tables(sc)
        if sc.get("uniform"):
            lines += ["", "People built like the default body at another size (every limb alike):", "",
                      "| Size | arm span (m) | Method | MPJPE (mm) | MPJRE (°) |", "|---:|---:|---|---:|---:|"]
            for r in sc["uniform"]:
                lines.append(f"| ×{r['scale']:g} | {r['arm_span_m']:.2f} | {r['method']} | {r['mpjpe_mm']:.1f} | "
                             f"{r['mpjre_deg']:.1f} |")
    return "\n".join(lines) + "\n"


def _tables(res: dict) -> list[str]:
    lines = ["| Method | MPJPE (mm) | MPJRE (°) | ms/frame (mean) | ms/frame (p99) | notes |",
             "|---|---:|---:|---:|---:|---|"]
    for r in res["table1"]:
        lines.append(f"| {r['method']} | {r['mpjpe_mm']:.1f} | {r['mpjre_deg']:.1f} | {r['ms_mean']:.3f} | "
                     f"{r['ms_p99']:.3f} | {r['note']} |")
    lines += ["", "| Root (spine3) | position error (mm) | MPJRE (°) |", "|---|---:|---:|"]
    for r in res["root"]:
        lines.append(f"| {r['method']} | {r['spine3_pos_mm']:.1f} | {r['spine3_mpjre_deg']:.1f} |")
    lines += ["", "Per-joint MPJRE (°):", "",
              "| Method | " + " | ".join(res["joints"]) + " |", "|---|" + "---:|" * len(res["joints"])]
    for r in res["table1"]:
        cells = " | ".join(f"{r['per_joint_mpjre_deg'][j]:.1f}" for j in res["joints"])
        lines.append(f"| {r['method']} | {cells} |")
    lines += ["", "Per-joint MPJPE (mm):", "",
              "| Method | " + " | ".join(res["joints"]) + " |", "|---|" + "---:|" * len(res["joints"])]
    for r in res["table1"]:
        cells = " | ".join(f"{r['per_joint_mpjpe_mm'][j]:.1f}" for j in res["joints"])
        lines.append(f"| {r['method']} | {cells} |")
    classes = sorted({c for r in res["table1"] for c in r.get("per_class", {})})
    if classes:
        lines += ["", "Per motion class, MPJRE (°) / MPJPE (mm):", "",
                  "| Motion class | frames | " + " | ".join(r["method"] for r in res["table1"]) + " |",
                  "|---|---:|" + "---:|" * len(res["table1"])]
        for c in classes:
            frames = next(r["per_class"][c][2] for r in res["table1"] if c in r.get("per_class", {}))
            cells = " | ".join(f"{r['per_class'][c][1]:.1f} / {r['per_class'][c][0]:.1f}" if c in r.get("per_class", {})
                               else "" for r in res["table1"])
            lines.append(f"| {c} | {frames} | {cells} |")
    return lines


def terminal(res: dict) -> str:
    parts = [res] + ([res["scaled"]] if res.get("scaled") else [])
    w = max(len(r["method"]) for p in parts for r in p["table1"] + p["root"] + p.get("uniform", [])) + 8
    out = []
    for part, title in ((res, ""), (res.get("scaled"), "bodies scaled ±{:g} % per limb")):
        if not part:
            continue
        if title:
            out += ["", title.format(100 * part["spread"])]
        out.append(f"{'method':<{w}}{'MPJPE mm':>10}{'MPJRE °':>10}{'ms mean':>10}{'ms p99':>10}")
        for r in part["table1"]:
            out.append(f"{r['method']:<{w}}{r['mpjpe_mm']:>10.1f}{r['mpjre_deg']:>10.1f}{r['ms_mean']:>10.3f}"
                       f"{r['ms_p99']:>10.3f}")
        out += ["", f"{'root (spine3)':<{w}}{'pos mm':>10}{'MPJRE °':>10}"]
        for r in part["root"]:
            out.append(f"{r['method']:<{w}}{r['spine3_pos_mm']:>10.1f}{r['spine3_mpjre_deg']:>10.1f}")
        for r in part.get("uniform", []):
            out.append(f"{'×' + format(r['scale'], 'g') + ' ' + r['method']:<{w}}{r['mpjpe_mm']:>10.1f}"
                       f"{r['mpjre_deg']:>10.1f}")
    return "\n".join(out)


def write(res: dict, out_dir: Path) -> tuple[Path, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    j, m = out_dir / "eval_ik.json", out_dir / "eval_ik.md"
    j.write_text(json.dumps(res, indent=1))
    m.write_text(markdown(res))
    return j, m
