"""Upper-body stage benchmarks: the IK network, CCD, one whole solve, and the live
daemon (sample → upper-body result → published at 90 Hz with every stage running).

Baselines in the same run: CCD from a relaxed start pose (what the network saves it),
and the daemon without the learned upper body (ground truth published straight from the
sample) for the end-to-end latency (``bench.hot_path``).
"""
from __future__ import annotations

import time

import numpy as np

from .. import native
from ..ik import ccd
from ..ik import chain as ch
from ..model_files import model_path
from ..native.upper import CompiledCCD
from ..shm import layouts
from ..sources.driver_synthetic import sample_records
from ..upper_body import assemble
from ..upper_body.onnx_model import IKModel
from ..upper_body.solver import UpperBodySolver
from . import BenchOptions, Result, hot_path

G_NET = "upper body: IK network (onnxruntime, 1 thread, batch 1)"
G_CCD = "upper body: CCD per arm (from the network's pose)"
G_SOLVE = "upper body: one sample in-process (inputs + network + assembly + CCD)"


def _samples(n: int, seed: int = 0) -> list[np.ndarray]:
    return sample_records(n, seed)


def bench_network(model: IKModel, recs: list[np.ndarray]) -> list[Result]:
    xs = [model.build_inputs(r["dev_pos"][0], r["dev_rot"][0], r["dev_pos"][1:3], r["dev_rot"][1:3],
                             float(r["arm_span"]))[0].reshape(1, -1) for r in recs]
    raw, pred = np.empty(len(xs)), np.empty(len(xs))
    for i, x in enumerate(xs):
        t0 = time.perf_counter_ns()
        model.run(x)
        t1 = time.perf_counter_ns()
        model.predict(x[0])
        t2 = time.perf_counter_ns()
        raw[i], pred[i] = (t1 - t0) * 1e-3, (t2 - t1) * 1e-3
    p50 = float(np.median(raw))
    return [Result(G_NET, "session.run (10 → 32)", "us", raw, target="p50 <= 30 us", target_ok=p50 <= 30.0),
            Result(G_NET, "predict (+ checks, reshape)", "us", pred)]


def _compiled():
    """The compiled library, or None with the reason (the compiled rows are then empty)."""
    lib = native.load("auto")
    return lib, (None if lib is not None else native.unavailable_reason())


def bench_ccd(model: IKModel, recs: list[np.ndarray]) -> list[Result]:
    """CCD per arm from the network's pose: the Python reference and the compiled one on the
    same arms (and the Python one from a relaxed pose, what the network saves)."""
    lib, why = _compiled()
    cc = CompiledCCD(lib) if lib is not None else None
    t_net, t_c, t_rest, res_net, res_rest, it_net = [], [], [], [], [], []
    unconverged = unreachable = 0
    max_diff = 0.0
    for r in recs:
        x, h = model.build_inputs(r["dev_pos"][0], r["dev_rot"][0], r["dev_pos"][1:3], r["dev_rot"][1:3],
                                  float(r["arm_span"]))
        t = assemble.device_targets(r["dev_pos"][0], r["dev_rot"][0], r["dev_pos"][1:3], r["dev_rot"][1:3])
        ub = assemble.from_network(model.predict(x), h, t)
        for side, c in assemble.ARMS.items():
            idx = list(c.joints)
            t0 = time.perf_counter_ns()
            a = ccd.solve(c, ub.spine3_pos, ub.spine3_rot, ub.local[idx], t.wrist_pos[side])
            t1 = time.perf_counter_ns()
            b = ccd.solve(c, ub.spine3_pos, ub.spine3_rot, ch.rest_bent(c), t.wrist_pos[side])
            t2 = time.perf_counter_ns()
            t_net.append((t1 - t0) * 1e-3)
            t_rest.append((t2 - t1) * 1e-3)
            if cc is not None:
                t3 = time.perf_counter_ns()
                k = cc.solve(c, ub.spine3_pos, ub.spine3_rot, ub.local[idx], t.wrist_pos[side])
                t_c.append((time.perf_counter_ns() - t3) * 1e-3)
                max_diff = max(max_diff, float(np.max(np.abs(k.local - a.local))))
            if a.reachable:                  # out of reach: straightened, residual = the gap
                res_net.append(a.residual * 1e3)
            if b.reachable:
                res_rest.append(b.residual * 1e3)
            it_net.append(a.iterations)
            unconverged += a.reachable and not a.converged
            unreachable += not a.reachable
    t_net_a, t_c_a = np.array(t_net), np.array(t_c)
    rn = np.array(res_net)
    extra = {"iterations_median": float(np.median(it_net)), "iterations_max": int(np.max(it_net)),
             "not_converged": int(unconverged), "unreachable": int(unreachable), "arms": len(t_net)}
    # The target is the live path's: the compiled CCD when it is there.
    live = t_c_a if cc is not None else t_net_a
    target_ok = float(np.percentile(live, 99)) <= 100.0
    info = {"max_abs_diff_vs_python": max_diff} if cc is not None else {"unavailable": why}
    compiled = Result(G_CCD, "CCD from the network's pose, compiled", "us", t_c_a,
                      baseline="CCD from the network's pose", extra=info)
    if cc is not None:
        compiled.target, compiled.target_ok = "p99 <= 100 us", target_ok
    python = Result(G_CCD, "CCD from the network's pose", "us", t_net_a, baseline="CCD from a relaxed pose",
                    extra=extra)
    if cc is None:
        python.target, python.target_ok = "p99 <= 100 us", target_ok
    return [
        python, compiled,
        Result(G_CCD, "CCD from a relaxed pose", "us", np.array(t_rest)),
        Result(G_CCD, "final residual, reachable (network start)", "mm", rn, target="<= 1 mm when reachable",
               target_ok=bool(np.mean(rn <= 1.0) >= 0.99)),
        Result(G_CCD, "final residual, reachable (relaxed start)", "mm", np.array(res_rest)),
    ]


def bench_solve(model: IKModel, recs: list[np.ndarray]) -> list[Result]:
    """One whole solve (checks, inputs, network, assembly, CCD, the POSE record), the Python
    reference and the compiled path alternating sample by sample (same machine state)."""
    lib, why = _compiled()
    solvers = {"python": UpperBodySolver(model)}
    if lib is not None:
        solvers["compiled"] = UpperBodySolver(model, native=lib)
    outs = {k: np.zeros((), layouts.POSE) for k in solvers}
    for r in recs[:30]:
        for k, s in solvers.items():
            s.solve(r, outs[k])
    ts = {k: np.empty(len(recs)) for k in solvers}
    same = True
    for i, r in enumerate(recs):
        for k, s in solvers.items():
            t0 = time.perf_counter_ns()
            s.solve(r, outs[k])
            ts[k][i] = (time.perf_counter_ns() - t0) * 1e-3
        if lib is not None:
            same = same and outs["python"].tobytes() == outs["compiled"].tobytes()
    python = Result(G_SOLVE, "solve (whole upper body)", "us", ts["python"])
    if lib is None:
        return [python, Result(G_SOLVE, "solve (whole upper body), compiled", "us", np.array([]),
                               target="p50 <= 50 us", target_ok=False, extra={"unavailable": why})]
    p50 = float(np.median(ts["compiled"]))
    return [python, Result(G_SOLVE, "solve (whole upper body), compiled", "us", ts["compiled"],
                           target="p50 <= 50 us", target_ok=p50 <= 50.0, baseline="solve (whole upper body)",
                           extra={"records_equal_python": same}),
            _bench_calibrated(model, lib, recs)]


CALIBRATED = (1.75, 1.80)
"""A user's calibration (arm span, head height, m) for the scaled-skeleton row."""


def _bench_calibrated(model: IKModel, lib, recs: list[np.ndarray]) -> Result:
    """The compiled solve of a calibrated user (issue 28: the user's skeleton; the kernel
    sets it on the first sample, then only compares the calibration's bits), alternating
    sample by sample with the uncalibrated compiled solve (same machine state)."""
    solver, plain = UpperBodySolver(model, native=lib), UpperBodySolver(model, native=lib)
    out = np.zeros((), layouts.POSE)
    cal = []
    for r in recs:
        c = r.copy()
        c["arm_span"], c["head_height"] = CALIBRATED
        cal.append(c)
    for r, c in zip(recs[:30], cal[:30], strict=True):
        plain.solve(r, out)
        solver.solve(c, out)
    ts, tp = np.empty(len(cal)), np.empty(len(cal))
    for i, (r, c) in enumerate(zip(recs, cal, strict=True)):
        t0 = time.perf_counter_ns()
        plain.solve(r, out)
        t1 = time.perf_counter_ns()
        solver.solve(c, out)
        ts[i], tp[i] = (time.perf_counter_ns() - t1) * 1e-3, (t1 - t0) * 1e-3
    p50 = float(np.median(ts))
    sk = solver.skeleton_of(float(np.float32(CALIBRATED[0])), float(np.float32(CALIBRATED[1])))
    return Result(G_SOLVE, "solve (whole upper body), compiled, calibrated user", "us", ts,
                  target="p50 <= 40 us", target_ok=p50 <= 40.0, baseline="solve (whole upper body), compiled",
                  extra={"arm_span_m": CALIBRATED[0], "head_height_m": CALIBRATED[1],
                         "height_scale": sk.scale.height, "arm_scale": sk.scale.arm,
                         "uncalibrated_p50_us_same_loop": float(np.median(tp))})


def bench_live(secs: float) -> list[Result]:
    """The live daemons: the ground-truth-only baseline, then the learned upper body on
    devices-only samples in each topology, Python and compiled (``bench.hot_path``)."""
    return hot_path.live_ab(secs)


def run(opts: BenchOptions) -> list[Result]:
    path = model_path("ik_upper.onnx")
    model = IKModel(path, warmup=200)
    n = 300 if opts.quick else min(opts.samples, 1500)
    recs = _samples(n)
    results = bench_network(model, recs)
    results += bench_ccd(model, recs[: max(50, n // 3)])
    results += bench_solve(model, recs)
    results += bench_live(5.0 if opts.quick else opts.seconds)
    return results
