"""Upper-body stage: wakes on each tracker sample, runs the learned IK + CCD
(``upper.solver``) and writes a POSE record to the "upper" ring.

The model is loaded (one intra-op thread) and warmed up — ONNX and the whole numpy
path — before the first frame.  A missing or unusable model exits with code 2 (the
supervisor stops the daemon with the message: without it there is no body to publish
from live hardware).  When the stage is behind it skips to the newest sample: latency
matters more than completeness.
"""
from __future__ import annotations

import ctypes
import gc
import logging
import time

import numpy as np

from .. import native
from ..config import Config
from ..model_files import model_path
from ..native import upper as native_upper
from ..shm import layouts
from ..shm.ring import Record
from ..sources.driver_synthetic import SyntheticSource
from ..upper_body.onnx_model import IKModel, IKModelError
from ..upper_body.solver import UpperBodySolver
from .base import Stage, StageConfigError
from .prewarm import PrewarmTimer

WARMUP_FRAMES = 60
_LOG_EVERY_NS = 5_000_000_000


class UpperBodyStage(Stage):
    name = "upper_body"

    def load(self) -> UpperBodySolver:
        solver, self.prewarm_solver = load_solvers(self.cfg, self.log, self.topology.parts.compiled)
        return solver

    def run(self) -> int:
        solver = self.load()
        tracker = self.ring("tracker")
        out = self.ring("upper")
        after = tracker.write_seq
        last_log = 0
        prewarm = PrewarmTimer(self.cfg.upper_body.prewarm_lead_ms * 1e-3)
        scratch = np.zeros((), layouts.POSE)
        last: Record | None = None
        while not self.stopping:
            res = tracker.next(after, timeout_s=prewarm.timeout(0.1), copy=True)
            self.stats.heartbeat()
            if res is None:
                if last is not None and prewarm.due():  # the pre-warm solver, on the previous sample
                    try:
                        self.prewarm_solver.solve(last, scratch)
                    except (ValueError, FloatingPointError, np.linalg.LinAlgError):
                        pass
                continue
            prewarm.arrived()
            last = res.record
            if res.missed:
                self.stats.inc("overruns", res.missed)
            if tracker.write_seq > res.seq:                      # behind: take the newest
                newest = tracker.latest()
                if newest is not None and newest.seq > res.seq:
                    self.stats.inc("overruns", newest.seq - res.seq)
                    res = newest
            after = res.seq
            self.stats.inc("frames_in")
            rec = out.claim()
            try:
                info = solver.solve(res.record, rec)
                errors = info.errors
            except (ValueError, FloatingPointError, np.linalg.LinAlgError) as e:
                errors = [f"solver failed: {e}"]
                solver.hold_into(res.record, rec)
            rec["input_seq"] = res.seq
            rec["t_out"] = time.monotonic_ns()
            out.commit()
            self.stats.inc("frames_out")
            self.stats.observe("stage", (int(rec["t_out"]) - int(rec["t_sample"])) * 1e-9)
            if errors:
                self.stats.inc("errors", len(errors))
                now = time.monotonic_ns()
                if now - last_log > _LOG_EVERY_NS:       # bad input can last: log it at most every 5 s
                    last_log = now
                    self.log.warning("bad input (holding the last good pose): %s", "; ".join(errors))
        return 0


def load_solvers(cfg: Config, log: logging.Logger, compiled: bool) -> tuple[UpperBodySolver, UpperBodySolver]:
    """(the live solver, the pre-warm solver), loaded and warmed up, on the C library when
    ``compiled`` (the topology's decision, ``pipeline.compiled_runs``); StageConfigError
    when the model or the library cannot be used.  The upper-body stage and the merged
    fusion stage (``hot_path.topology``) both run this."""
    ub = cfg.upper_body
    path = model_path(ub.model)
    try:
        model = IKModel(path, warmup=200, threads=1)
    except IKModelError as e:
        raise StageConfigError(f"upper_body: {e} (set upper_body.model, or upper_body.enabled = false "
                               "to publish without the learned upper body)") from None
    lib = load_native("on" if compiled else "off")
    solver = new_solver(cfg, model, lib)
    warm_up(solver)
    # The pre-warm solver: its own state, only ever run on the previous sample just
    # before the next one is due, so the live solver's state stays its own; it shares
    # the model.
    prewarm_solver = new_solver(cfg, model, lib)
    warm_up(prewarm_solver, 5)
    # Everything allocated so far (onnxruntime, numpy, modules) goes to the permanent
    # generation: the cyclic GC then never walks it between frames (fewer ms spikes).
    gc.collect()
    gc.freeze()
    log.info("model %s (%s, %s frame) loaded and warmed up, %s arithmetic", path, model.variant,
             model.input_frame, "compiled" if lib is not None else "Python")
    return solver, prewarm_solver


def new_solver(cfg: Config, model: IKModel, lib: ctypes.CDLL | None, floor_y: float | None = None) -> UpperBodySolver:
    """The upper-body solver as the stages configure it (`eval body` builds its own with this,
    on each motion's ``floor_y``; default: the fusion's floor, which spine3 must stay within
    the legs' reach of)."""
    ub = cfg.upper_body
    # one decay for every held pose (core.hold)
    return UpperBodySolver(model, ub.ccd_tol_mm * 1e-3, ub.ccd_max_iter, cfg.fusion.hold_decay_s, native=lib,
                           floor_y=cfg.fusion.floor_y if floor_y is None else floor_y,
                           chest_tau_s=ub.chest_smoothing_ms * 1e-3, arm_swivel=ub.arm_swivel)


def load_native(mode: str) -> ctypes.CDLL | None:
    """The compiled library for ``[hot_path] compiled`` (None: the Python reference); a
    library that ``on`` demands but cannot load is a configuration error of this stage."""
    try:
        lib = native.load(mode)
        if lib is not None:
            native_upper.bind(lib)
        return lib
    except (native.NativeUnavailable, OSError) as e:
        if mode != "on":
            native.log.warning("compiled upper body unavailable, using the Python reference: %s", e)
            return None
        raise StageConfigError(f"hot path: {e} (install gcc, or set hot_path.compiled = \"auto\" or "
                               "\"off\" to run the Python reference)") from None


def warm_up(solver: UpperBodySolver, frames: int = WARMUP_FRAMES) -> None:
    """Run the whole solve path on synthetic samples so first real frames are not slow."""
    src = SyntheticSource(seed=1)
    rec = np.zeros((), layouts.TRACKER_SAMPLE)
    out = np.zeros((), layouts.POSE)
    for _ in range(frames):
        src.read(rec, 0)
        src.idle()
        solver.solve(rec, out)
    solver.reset()
