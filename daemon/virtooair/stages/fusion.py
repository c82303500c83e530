"""Fusion + publisher stage: wakes on each new tracker sample, solves the learned upper
body on it (``hot_path.topology = "merged"``; with ``split`` it wakes on the upper-body
stage's results instead, ``fusion.inputs``), composes the pose and publishes it over
ZeroMQ; sends a status frame at ``publish.status_hz``.

Everything is loaded and warmed up before the socket is bound: a warm standby
(``stages.standby``) does all of that and then waits to take over.

Each wake-up is one of: a pose came in (fuse, publish); the input is late (re-publish
the held pose, ``core.hold``); the next input is nearly due (pre-warm,
``stages.prewarm``); and after each, the status frame when its time has come.

With several cameras it reads every legs ring (``legs``, ``legs1``, ...), the lower-body
fusion combines the views (``fusion.views``), and with each status frame each camera's
share and its dropped / rejected estimates go into that camera's legs telemetry row.
"""
from __future__ import annotations

import time

import numpy as np

from ..camera_legs.adapt import ladder_for
from ..core.hold import HeldPose
from ..fusion import learned_legs, trackers
from ..fusion.compose import ComposedPose
from ..fusion.inputs import SolvedInput, TrackerInput, UpperInput, make_input
from ..fusion.lower_body import LowerBodyFuser
from ..pipeline import camera_index
from ..publish.zmq_publisher import BindError, PosePublisher
from ..shm.ring import Ring, segment_name
from ..shm.telemetry import State, Telemetry, status_names
from .base import Stage, StageConfigError
from .prewarm import PrewarmTimer
from .upper_body import load_native, load_solvers

_STATE_NAMES = {s.value: s.name.lower() for s in State}

# With a pose to hold, the first held frame goes out once the input is this many sample
# periods late: a sample that is merely jittered (up to ~1 period) must not get a held
# frame beside it, while clients keep getting frames (flagged STALE_INPUT) when an input
# stage restarts or a device stalls.
HOLD_AFTER_PERIODS = 2.5
# ... then one held frame every this many periods, the rate clients expect.
HOLD_EVERY_PERIODS = 1.0
_LOG_EVERY_NS = 5_000_000_000
_IDLE_WAIT_S = 0.1          # nothing to hold: how often to look up (heartbeat, status)


def write_pose(ring: Ring, pose: ComposedPose) -> None:
    """The published pose, for stages that learn from it (the legs stage's camera extrinsics)."""
    v = ring.claim()
    v["t_sample"], v["t_out"], v["input_seq"] = pose.t_sample, time.monotonic_ns(), 0
    v["flags"], v["root"], v["quats"] = pose.flags, pose.root, pose.quats
    v["src"], v["conf"], v["valid"] = pose.src, pose.conf, 1
    ring.commit()


class FusionStage(Stage):
    name = "fusion"

    def run(self) -> int:
        p = self.cfg.publish
        spec = self.spec
        rings = {name: self.ring(name) for name in spec.reads}
        parts = self.topology.parts
        lib = load_native("on" if parts.compiled else "off")    # the C library, or None (Python)
        if parts.upper_body and parts.merged:   # the upper body solved here (hot_path.topology)
            solver, prewarm_solver = load_solvers(self.cfg, self.log, parts.compiled)
            self.source: TrackerInput | UpperInput | SolvedInput = SolvedInput(
                rings["tracker"], solver, prewarm_solver, self._upper_errors, native=lib)
        else:
            self.source = make_input(rings, native=lib)
        self.legs_names = [n for n in spec.reads if camera_index(n) is not None]   # legs, legs1, ...
        self.lower = LowerBodyFuser(self.cfg.fusion, [rings[n] for n in self.legs_names] or None,
                                    learned=learned_legs.from_config(self.cfg.lower_body, self.cfg.fusion.floor_y),
                                    trackers=trackers.from_config(self.cfg), native=lib)
        self.fused = self.ring("fused") if "fused" in spec.writes else None
        self.tel = Telemetry.attach(segment_name(self.cfg.daemon.instance, "telemetry"))
        self._ladder = ladder_for(self.cfg) if parts.camera else ()
        self.view_stats = [self.tel.stage(n) for n in self.legs_names] if len(self.legs_names) > 1 else []
        self.status_period_ns = int(1e9 / p.status_hz) if p.status_hz > 0 else None
        self.period_s = 1.0 / self.cfg.source.rate_hz
        self.hold = HeldPose(self.cfg.fusion.hold_decay_s) if self.cfg.fusion.hold_publish else None
        self.prewarm = PrewarmTimer(self.cfg.fusion.prewarm_lead_ms * 1e-3)
        self.last_in: ComposedPose | None = None   # the last input, before the lower-body fusion
        self.last_out: ComposedPose | None = None  # the last pose published from an input
        self._last_error_log = 0
        if not self.await_active():               # a standby that was stopped before it took over
            self.tel.close()
            return 0
        try:
            self.pub = PosePublisher(p.host, p.port, p.send_hwm, self.cfg.daemon.user, auth=p.auth,
                                     curve_secret_key=p.curve_secret_key, curve_clients_dir=p.curve_clients_dir,
                                     allow_ips=p.allow_ips)
        except BindError as e:
            self.tel.close()
            raise StageConfigError(str(e)) from None
        if isinstance(self.source, SolvedInput | TrackerInput):
            self.source.after = self.source.tracker.write_seq   # a standby starts at the newest sample
        self.next_status = time.monotonic_ns()
        self.last_input = time.monotonic()     # when the hold clock last started
        try:
            while not self.stopping:
                got = self.source.next(timeout_s=self.prewarm.timeout(self._wait_s()))
                self.stats.heartbeat()
                if got is None and self.prewarm.due():
                    self._prewarm_now()
                    continue
                if got is None:
                    self._on_silence()
                else:
                    self._on_pose(*got)
                self._status_tick()
        finally:
            self.pub.close()
            self.tel.close()
        return 0

    def _upper_errors(self, errors: list[str]) -> None:
        """Bad input to the upper body (the solver holds the last good pose): counted, and
        logged at most every 5 s (bad input can last)."""
        self.stats.inc("errors", len(errors))
        now = time.monotonic_ns()
        if now - self._last_error_log > _LOG_EVERY_NS:
            self._last_error_log = now
            self.log.warning("bad input (holding the last good pose): %s", "; ".join(errors))

    def _holding(self) -> bool:
        return self.hold is not None and self.hold.last is not None

    def _hold_due(self) -> float:
        """When (time.monotonic) the next held frame is due."""
        return self.last_input + HOLD_AFTER_PERIODS * self.period_s

    def _wait_s(self) -> float:
        """How long to wait for input before something else has to happen."""
        return max(0.0, self._hold_due() - time.monotonic()) if self._holding() else _IDLE_WAIT_S

    def _on_pose(self, missed: int, pose: ComposedPose) -> None:
        self.prewarm.arrived()
        self.last_input = time.monotonic()
        self.last_in = pose
        pose = self.lower(pose)
        self.last_out = pose
        if self.hold is not None:
            self.hold.last = pose
        if self.fused is not None:
            write_pose(self.fused, pose)
        self.stats.inc("frames_in")
        if missed:
            self.stats.inc("overruns", missed)
        t_pub = self.pub.send(pose)
        latency_s = (t_pub - pose.t_sample) * 1e-9     # this stage's output is the published frame
        self.stats.observe("publish", latency_s)
        if self.lower.new_legs_t is not None:         # camera frame capture -> its legs published
            self.stats.observe("camera", (t_pub - self.lower.new_legs_t) * 1e-9)
        self.stats.observe("stage", latency_s)
        self.stats.inc("published")

    def _on_silence(self) -> None:
        """The wait timed out: re-publish the held pose once the input is late."""
        if self.hold is None or self.hold.last is None or time.monotonic() < self._hold_due():
            return
        self.pub.send(self.hold.frame(time.monotonic_ns()))
        self.stats.inc("held")
        # the next held frame HOLD_EVERY_PERIODS from now
        self.last_input = time.monotonic() - (HOLD_AFTER_PERIODS - HOLD_EVERY_PERIODS) * self.period_s

    def _prewarm_now(self) -> None:
        """The next input is due: warm the composition, the lower body's fusion and the
        encoder on the last input (nothing is published, no state changes)."""
        self.source.prewarm()
        if self.last_in is not None:
            self.lower.prewarm(self.last_in)
        if self.last_out is not None:
            self.pub.prewarm(self.last_out)

    def _status_tick(self) -> None:
        now = time.monotonic_ns()
        if self.status_period_ns is not None and now >= self.next_status:
            self.next_status = now + self.status_period_ns
            self.pub.send_status(self._stage_states(self.tel))
            self._view_tick()
        self.stats.set("dropped", self.pub.dropped)

    def _view_tick(self) -> None:
        """Each camera's share of the combined legs and its dropped / rejected estimates,
        into that camera's legs row (several cameras only)."""
        views = self.lower.views
        if views is None or not self.view_stats:
            return
        counts = views.take_counts()
        shares = views.last.weights if views.last is not None else np.zeros(len(self.view_stats))
        for k, st in enumerate(self.view_stats):
            st.set_view(float(shares[k]), int(counts[k, 0]), int(counts[k, 1]))

    def _stage_states(self, tel: Telemetry) -> dict[str, dict]:
        out = {}
        for row in tel.rows:
            name = bytes(row["name"]).decode()
            if name:
                d = {"state": _STATE_NAMES.get(int(row["state"]), "unknown"),
                     "restarts": int(row["restarts"]), "pid": int(row["pid"])}
                names = status_names(name)
                if names and int(row["status"]) < len(names):
                    d["status"] = names[int(row["status"])]
                if self._ladder and name.startswith("legs"):
                    d["budget"] = self._ladder[min(int(row["budget_rung"]), len(self._ladder) - 1)].describe()
                out[name] = d
        return out
