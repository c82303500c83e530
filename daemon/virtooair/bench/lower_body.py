"""Learned lower body benchmarks, A/B in one run: the model alone (onnxruntime, 1 thread,
batch 1), one fusion frame in-process with and without it, and the live daemon's
sample → published latency on devices-only samples with and without it."""
from __future__ import annotations

import time

import numpy as np

from ..config import FusionConfig
from ..core import quat, smpl
from ..fusion.compose import ComposedPose
from ..fusion.learned_legs import LearnedLegs
from ..fusion.lower_body import LEG, LowerBodyFuser
from ..learned_legs.model import LowerBodyModel, LowerBodyModelError
from ..model_files import model_path
from ..protocol.v1 import Flag, JointSource
from . import BenchOptions, Result
from .pipeline import collect, start_daemon, stop_daemon

G_MODEL = "lower body: learned model (onnxruntime, 1 thread, batch 1)"
G_FRAME = "lower body: one fusion frame in-process (legs, pelvis, spine, grounding)"
G_LIVE = "lower body: live daemon at 90 Hz (synthetic source, devices only)"
G_COMPILED = ("lower body: devices-only fusion of one sample, Python vs compiled "
              "(compose_upper + fuser, the model run excluded)")


def _poses(n: int) -> list[ComposedPose]:
    """A walking upper body: the torso turns and bobs, the arms swing."""
    t = np.arange(n) / 90.0
    out = []
    src = np.full(24, JointSource.LEARNED_IK, np.uint8)
    src[LEG] = JointSource.FALLBACK
    for i in range(n):
        q = quat.identity((24,))
        q[0] = quat.from_axis_angle([0, 1.0, 0], 0.3 * t[i])
        q[smpl.J["left_shoulder"]] = quat.from_axis_angle([1.0, 0, 0], 0.4 * np.sin(5.6 * t[i]))
        q[smpl.J["right_shoulder"]] = quat.from_axis_angle([1.0, 0, 0], -0.4 * np.sin(5.6 * t[i]))
        root = np.array([0.1 * np.sin(0.3 * t[i]), 0.95 + 0.02 * np.sin(11.2 * t[i]), 0.2 * t[i]])
        out.append(ComposedPose(t_sample=10**9 + int(round(t[i] * 1e9)), root=root, quats=q.astype(np.float32),
                                src=src.copy(), conf=np.ones(24), flags=int(Flag.HMD_TRACKED)))
    return out


def bench_model(model: LowerBodyModel, poses: list[ComposedPose]) -> list[Result]:
    ll = LearnedLegs(None, model=model)
    xs = [ll.inputs(p.t_sample, p.root, p.quats.astype(np.float64))[0] for p in poses]
    ts = np.empty(len(xs))
    h = model.initial_state()
    for i, x in enumerate(xs):
        t0 = time.perf_counter_ns()
        if model.stateful:            # a recurrent model: one step, its state fed back (as the fusion runs it)
            _, h = model.step(x, h)
        else:
            model.run(x)
        ts[i] = (time.perf_counter_ns() - t0) * 1e-3
    p50 = float(np.median(ts))
    name = "model.step (state fed back)" if model.stateful else "model.run"
    return [Result(G_MODEL, name, "us", ts, target="p50 <= 100 us", target_ok=p50 <= 100.0)]


def bench_frame(model: LowerBodyModel, poses: list[ComposedPose]) -> list[Result]:
    out = []
    for name, learned in (("today (camera filter + stance)", None),
                          ("learned lower body", LearnedLegs(None, model=model))):
        f = LowerBodyFuser(FusionConfig(), None, always=True, learned=learned)
        for p in poses[:30]:
            f(p)
        ts = np.empty(len(poses) - 30)
        for i, p in enumerate(poses[30:]):
            t0 = time.perf_counter_ns()
            f(p)
            ts[i] = (time.perf_counter_ns() - t0) * 1e-3
        out.append(Result(G_FRAME, name, "us", ts,
                          baseline=None if learned is None else "today (camera filter + stance)"))
    return out


def _devices_only(n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(sample, upper-body record) pairs of the synthetic source without ground truth, 90 Hz
    sample times; the upper body by the learned solver, as the fusion stage receives it."""
    from ..shm import layouts
    from ..sources.driver_synthetic import SyntheticSource
    from ..upper_body.onnx_model import IKModel
    from ..upper_body.solver import UpperBodySolver
    src = SyntheticSource(0, ground_truth=False)
    solver = UpperBodySolver(IKModel(model_path("ik_upper.onnx"), threads=1))
    out = []
    for i in range(n):
        r = np.zeros((), layouts.TRACKER_SAMPLE)
        src.read(r, 0)
        src.idle()
        r["t_sample"] = 10**9 + int(i * 1e9 / 90)
        up = np.zeros((), layouts.POSE)
        solver.solve(r, up)
        out.append((r, up))
    return out


class _TimedModel:
    """The model with its run time kept, so the frame time can leave it out (it is the
    same network either way and measured in its own group)."""

    def __init__(self, model: LowerBodyModel) -> None:
        self.model, self.ns = model, 0

    def run(self, x: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter_ns()
        y = self.model.run(x)
        self.ns += time.perf_counter_ns() - t0
        return y


def bench_compiled(model: LowerBodyModel, n: int) -> list[Result]:
    """The 90 Hz fusion arithmetic on the Python reference and on the C library, one run."""
    from .. import native
    from ..fusion.compose import compose_upper
    lib = native.load("auto")
    if lib is None:
        return [Result(G_COMPILED, f"skipped: {native.unavailable_reason()}", "us", np.zeros(0))]
    pairs = _devices_only(n)
    out = []
    for name, nat in (("Python reference", None), ("compiled (C)", lib)):
        timed = _TimedModel(model)
        f = LowerBodyFuser(FusionConfig(), None, learned=LearnedLegs(None, model=timed, native=nat), native=nat)  # type: ignore[arg-type]
        ts = np.empty(len(pairs))
        for i, (r, up) in enumerate(pairs):
            timed.ns = 0
            t0 = time.perf_counter_ns()
            f(compose_upper(r, up, native=nat))
            ts[i] = (time.perf_counter_ns() - t0 - timed.ns) * 1e-3
        ts = ts[min(100, len(ts) // 4):]
        p50 = float(np.median(ts))
        out.append(Result(G_COMPILED, name, "us", ts, baseline=None if nat is None else "Python reference",
                          target="" if nat is None else "p50 <= 60 us",
                          target_ok=None if nat is None else p50 <= 60.0))
    return out


def bench_live(secs: float) -> list[Result]:
    out = []
    for name, extra in (("sample -> published, today", ["--set", "lower_body.enabled=false"]),
                        ("sample -> published, learned lower body", ["--set", "lower_body.enabled=true"])):
        proc, zport, _, _ = start_daemon(["--set", "source.synthetic.ground_truth=false", *extra])
        try:
            pub, _, gaps, n = collect(zport, secs, warmup=4.0)
        finally:
            stop_daemon(proc)
        out.append(Result(G_LIVE, name, "ms", pub, extra={"seq_gaps": gaps, "frames_per_s": n / secs},
                          baseline=None if not extra else "sample -> published, today"))
    return out


def run(opts: BenchOptions) -> list[Result]:
    try:
        model = LowerBodyModel(model_path("lower_body.onnx"), warmup=200)
    except LowerBodyModelError as e:
        return [Result(G_MODEL, f"skipped: {e}", "us", np.zeros(0))]
    n = 330 if opts.quick else min(opts.samples, 2000)
    poses = _poses(n)
    return (bench_model(model, poses) + bench_frame(model, poses) + bench_compiled(model, n)
            + bench_live(5.0 if opts.quick else opts.seconds))
