"""Legs stage: newest camera frame -> BlazePose -> lower-body rotations -> legs ring.

It always takes the newest frame (older ones are counted as dropped): the avatar wants
the present, not a backlog.  Frames are read zero-copy and discarded if the camera
overwrote them while they were processed.

Each camera has its own legs stage (``legs``, ``legs1``, ...: ``pipeline.legs_stage``)
with its own camera extrinsics.  Its status says ``mismatch`` while the person it sees
does not fit the published upper body (a bystander, a camera just moved): the record
carries that as a low ``trust``, and the fusion stage leaves such a view out.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .. import priority
from ..camera_legs.adapt import BudgetController, Rung, adapting, ladder_for
from ..camera_legs.record import write_legs
from ..camera_legs.vision.blazepose import ModelMissingError
from ..config import background_file_for
from ..core import fk
from ..pipeline import camera_index
from ..shm.layouts import LegsState
from ..shm.ring import Overrun
from .base import Stage, StageConfigError, lower_priority

MISMATCH_TRUST = 0.5   # a view trusted less than this is flagged (status ``mismatch``)


def body_at(fused, t_ns: int, search: int = 64) -> tuple[np.ndarray, np.ndarray] | None:
    """Joint positions and pelvis rotation of the published body nearest before ``t_ns``."""
    s = fused.write_seq
    best = None
    for k in range(s, max(0, s - search), -1):
        try:
            r = fused.read(k)
        except Overrun:
            break
        if r is None:
            break
        best = r
        if int(r["t_sample"]) <= t_ns:
            break
    if best is None or abs(int(best["t_sample"]) - t_ns) > 100_000_000:
        return None
    gpos, grot = fk.forward_kinematics(best["root"], best["quats"])
    return gpos, grot[0]


class LegsStage(Stage):
    name = "legs"
    _rung = 0

    def _learn_background(self, est, cam, after: int) -> int:
        """The first seconds of frames are the empty scene (the user steps in later)."""
        frames: list[np.ndarray] = []
        end = time.monotonic() + self.cfg.legs.startup_background_s
        self.log.info("recording the empty scene for %.1f s: stay out of the camera's view",
                      self.cfg.legs.startup_background_s)
        while time.monotonic() < end and not self.stopping:
            self.stats.heartbeat()
            res = cam.next(after, timeout_s=0.2)
            if res is not None:
                after = res.seq
                frames.append(np.array(res.record["pixels"]))
        if len(frames) >= 3:
            est.learn_empty_scene(frames)
            self.log.info("empty scene learnt from %d frames", len(frames))
        else:
            self.log.warning("only %d frames while learning the empty scene; using the adaptive model",
                             len(frames))
        return after

    def _step(self, est, budget: BudgetController, rung: Rung) -> None:
        """Move to ``rung`` (the budget controller decided): pose model and background model."""
        try:
            est.model.use_model(rung.model)
        except (ModelMissingError, OSError, ValueError) as e:   # keep the current model, stay on this rung
            self.log.warning("frame budget: cannot load the %s pose model (%s); staying on %s", rung.model, e,
                             est.model.model)
        est.background_while_tracked = rung.background
        down = budget.index > self._rung
        self.stats.set_budget_rung(budget.index)
        self.stats.inc("budget_down" if down else "budget_up")
        self.log.info("frame budget: %s %s (load %.2f)", "down to" if down else "up to", rung.describe(),
                      budget.load())
        self._rung = budget.index

    def run(self) -> int:
        from ..camera_legs.from_camera import CameraLegs
        lower_priority(priority.camera_path_nice(self.cfg, self.cfg.legs.nice))
        c = self.cfg.legs
        try:
            bg_file = background_file_for(c.background_file, camera_index(self.name) or 0)
            if c.background == "recorded" and bg_file and not Path(bg_file).is_file():
                self.log.warning("no empty-scene model %s for this camera (`virtooair camera background --camera "
                                 "%d`): finding the person without one", bg_file, camera_index(self.name) or 0)
            est = CameraLegs(Path(c.model_dir) if c.model_dir else None, threads=c.threads, background=c.background,
                             background_file=Path(bg_file) if bg_file else None,
                             model=c.model, per_leg_hips=self.topology.parts.cameras > 1,
                             provider=c.provider)
        except (ModelMissingError, OSError, ValueError) as e:
            raise StageConfigError(f"legs: cannot load the pose model: {e}") from None
        self.log.info("pose model %s on %s (legs.provider = %s)", c.model, est.model.provider, c.provider)
        cam = self.ring(self.spec.reads[0])
        out = self.ring(self.spec.writes[0])
        fused = self.ring("fused")
        budget = BudgetController(ladder_for(self.cfg), self.cfg.camera.fps) if adapting(self.cfg) else None
        last_cap: tuple[int, int] | None = None   # (seq, t_capture) of the last frame taken
        self.stats.set_budget_rung(0)
        after = cam.write_seq
        if c.background == "startup":
            after = self._learn_background(est, cam, after)
        while not self.stopping:
            self.stats.heartbeat()
            if not cam.wait_newer(after, 0.2):
                self.stats.set_status("legs", LegsState.NO_FRAMES.label)
                continue
            res = cam.latest(copy=False)
            if res is None:
                continue
            t_taken = time.monotonic_ns()
            if after and res.seq > after + 1:
                self.stats.inc("dropped", res.seq - after - 1)
            after = res.seq
            if budget is not None and not budget.take(t_taken * 1e-9):  # this rung's lower rate: skipped
                self.stats.inc("dropped")
                continue
            self.stats.inc("frames_in")
            rec = res.record
            t_capture = int(rec["t_capture"])
            if budget is not None and last_cap is not None and res.seq > last_cap[0] and t_capture > last_cap[1]:
                fps_in = (res.seq - last_cap[0]) * 1e9 / (t_capture - last_cap[1])
                budget.input_fps = fps_in if budget.input_fps is None else 0.9 * budget.input_fps + 0.1 * fps_in
            last_cap = (res.seq, t_capture)
            legs = est(rec["pixels"], body_at(fused, t_capture))
            if budget is not None:
                now = time.monotonic_ns()
                moved = budget.observe(now * 1e-9, (now - t_taken) * 1e-9, max(0, t_taken - t_capture) * 1e-9)
                if moved is not None:
                    self._step(est, budget, moved)
            if not cam.still_valid(res.seq):  # lapped while we looked at it
                self.stats.inc("overruns")
                continue
            mismatch = legs.ok and legs.trust < MISMATCH_TRUST
            self.stats.set_status("legs", LegsState.MISMATCH.label if mismatch else legs.state.label)
            if legs.state.bad_frame:
                self.stats.inc("frames_bad")
            elif not legs.ok:
                self.stats.inc("person_missing")
            t_out = write_legs(out.claim(), legs, t_capture, res.seq)
            out.commit()
            self.stats.inc("frames_out")
            self.stats.observe("stage", (t_out - t_capture) * 1e-9)
        return 0
