"""Upper-body IK per-frame costs (the live upper-body stage's compute, no rings): the
ONNX network (1 intra-op thread), CCD per arm — the scalar solver beside the original
numpy one (``ik.ccd_reference``) on the same starts and targets — the whole CCD
refinement of a frame (neck + both arms + wrist/head assembly), and inputs → network →
assembly → CCD.

Frames: the daemon's procedural motion (``sources.synthetic_motion``: walking, turning,
reaching, waving) at random times with a random heading, turned into virtual Vive
signals by the training rig (``ik.dataset.virtual_vive``); CCD starts from the network's
pose, as live.  Residuals and sweep counts go into the JSON next to the timings.
"""
from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core import quat
from ..ik import ccd
from ..ik.baselines import ccd_reference
from ..sources.synthetic_motion import CYCLE_S, SyntheticMotion
from ..training.dataset import virtual_vive
from ..upper_body import assemble as asm
from ..upper_body.features import build_inputs, default_arm_span
from . import BenchOptions, Result

GROUP = "upper-body IK (one frame, 1 thread)"
MODEL = Path(__file__).resolve().parents[3] / "models" / "ik_upper.onnx"
PAPER = MODEL.with_name("ik_upper_paper.onnx")
_UP = np.array([0.0, 1.0, 0.0])


def _signals(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    root, local = SyntheticMotion(seed).pose(rng.uniform(0.0, 2 * CYCLE_S, n))
    yaw = quat.from_axis_angle(_UP, rng.uniform(-np.pi, np.pi, n))
    local = local.copy()
    local[:, 0] = quat.mul(yaw, local[:, 0])
    return virtual_vive(quat.rotate(yaw, root), local)


def _stats(x: Sequence[float]) -> dict:
    a = np.asarray(x, dtype=np.float64)
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


def run(opts: BenchOptions) -> list[Result]:
    from ..upper_body.onnx_model import IKModel, IKModelError
    n = 300 if opts.quick else opts.samples
    n_ref = min(n, 100 if opts.quick else 400)        # the numpy reference is ~30x slower
    sig = _signals(n)
    span = default_arm_span()
    try:
        model: IKModel | None = IKModel(MODEL, warmup=200)
    except IKModelError as e:
        model, missing = None, str(e)
    try:
        paper: IKModel | None = IKModel(PAPER, warmup=200)
    except IKModelError:
        paper = None
    net_t: list[float] = []
    paper_t: list[float] = []
    starts = []
    for i in range(n):
        x, h = model.build_inputs(sig.hmd_pos[i], sig.hmd_rot[i], sig.ctrl_pos[i], sig.ctrl_rot[i], span) \
            if model is not None else build_inputs(sig.hmd_pos[i], sig.hmd_rot[i], sig.ctrl_pos[i, 0],
                                                   sig.ctrl_pos[i, 1], span, "world")
        t = asm.device_targets(sig.hmd_pos[i], sig.hmd_rot[i], sig.ctrl_pos[i], sig.ctrl_rot[i])
        if model is not None:
            x1 = np.ascontiguousarray(x.reshape(1, -1))
            calls = [(model, x1, net_t)]
            if paper is not None:                       # interleaved, order alternating: same machine state
                xp = x1 if (paper.input_frame, paper.hands) == (model.input_frame, model.hands) else \
                    np.ascontiguousarray(paper.build_inputs(sig.hmd_pos[i], sig.hmd_rot[i], sig.ctrl_pos[i],
                                                            sig.ctrl_rot[i], span)[0].reshape(1, -1))
                calls.append((paper, xp, paper_t))
            for m, xi, times in (calls if i % 2 == 0 else calls[::-1]):
                t0 = time.perf_counter()
                m.run(xi)                               # the session call itself
                times.append((time.perf_counter() - t0) * 1e6)
            q = model.predict(x)
        else:                                           # no model: start from the rest pose
            q = np.tile(quat.identity(), (8, 1))
        starts.append((asm.from_network(q, h, t), t, x, h))

    arm_t: dict[str, list[float]] = {"fast": [], "ref": []}
    res: dict[str, list[float]] = {"fast": [], "ref": []}
    far: dict[str, list[float]] = {"fast": [], "ref": []}        # residuals of out-of-reach targets
    sweeps: dict[str, list[int]] = {"fast": [], "ref": []}
    for k, (ub, t, _, _) in enumerate(starts):
        for side, c in asm.ARMS.items():
            idx = list(c.joints)
            for name, mod in (("fast", ccd), ("ref", ccd_reference)):
                if name == "ref" and k >= n_ref:
                    continue
                t0 = time.perf_counter()
                r = mod.solve(c, ub.spine3_pos, ub.spine3_rot, ub.local[idx], t.wrist_pos[side])
                arm_t[name].append((time.perf_counter() - t0) * 1e6)
                (res if r.reachable else far)[name].append(r.residual * 1e3)
                sweeps[name].append(r.iterations)
    frame_t, full_t = [], []
    for ub, t, _, _ in starts:
        work = asm.UpperBody(ub.spine3_pos, ub.spine3_rot, ub.local.copy())
        t0 = time.perf_counter()
        asm.refine(work, t)
        frame_t.append((time.perf_counter() - t0) * 1e6)
    if model is not None:
        for i in range(n):
            t0 = time.perf_counter()
            x, h = model.build_inputs(sig.hmd_pos[i], sig.hmd_rot[i], sig.ctrl_pos[i], sig.ctrl_rot[i], span)
            q = model.predict(x)
            t = asm.device_targets(sig.hmd_pos[i], sig.hmd_rot[i], sig.ctrl_pos[i], sig.ctrl_rot[i])
            asm.refine(asm.from_network(q, h, t), t)
            full_t.append((time.perf_counter() - t0) * 1e6)

    def ccd_extra(name: str) -> dict:
        return {"residual_mm": _stats(res[name]) if res[name] else {}, "sweeps": _stats(sweeps[name]),
                "unconverged": int(np.sum(np.asarray(res[name]) > ccd.DEFAULT_TOL * 1e3)),
                "out_of_reach": len(far[name]), "out_of_reach_residual_mm": _stats(far[name]) if far[name] else {},
                "start": "network pose" if model else "rest pose (model missing)",
                "tol_mm": ccd.DEFAULT_TOL * 1e3, "max_sweeps": ccd.DEFAULT_MAX_ITER}

    fast_p99 = float(np.percentile(arm_t["fast"], 99))
    out = [
        Result(GROUP, "network (onnxruntime run, 1 thread)", "us", np.asarray(net_t),
               target="p50 <= 30 us, p99 <= 50 us",
               target_ok=bool(np.median(net_t) <= 30 and np.percentile(net_t, 99) <= 50) if net_t else None,
               baseline="network, paper model (onnxruntime run)" if paper_t else None,
               extra={"model": str(MODEL), "variant": model.variant} if model else {"missing": missing}),
        Result(GROUP, "network, paper model (onnxruntime run)", "us", np.asarray(paper_t),
               extra={"model": str(PAPER)}),
        Result(GROUP, "CCD one arm (scalar)", "us", np.asarray(arm_t["fast"]), target="p99 <= 100 us",
               target_ok=fast_p99 <= 100.0, baseline="CCD one arm (numpy reference)", extra=ccd_extra("fast")),
        Result(GROUP, "CCD one arm (numpy reference)", "us", np.asarray(arm_t["ref"]), extra=ccd_extra("ref")),
        Result(GROUP, "refine: neck + 2 arms CCD + assembly", "us", np.asarray(frame_t)),
        Result(GROUP, "inputs -> network -> assembly -> CCD", "us", np.asarray(full_t),
               target="p99 <= 1000 us (whole sample -> published budget)",
               target_ok=bool(np.percentile(full_t, 99) <= 1000) if full_t else None),
    ]
    return out
