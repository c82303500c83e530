"""Fusion + publisher stage: wakes on each new tracker sample (or upper-body result when
that stage runs, ``fusion.inputs``), composes the pose and publishes it over ZeroMQ;
sends a status frame at ``publish.status_hz``."""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from .. import pipeline
from ..fusion import learned_legs
from ..fusion.inputs import make_input
from ..fusion.lower_body import LowerBodyFuser
from ..fusion.compose import ComposedPose
from ..protocol import v1
from ..protocol.v1 import Flag, JointSource, conf_to_u8
from ..publish.zmq_publisher import BindError, PosePublisher
from ..shm.ring import segment_name
from ..shm.telemetry import State, Telemetry
from .base import Stage, StageConfigError
from .prewarm import Prewarm

_STATE_NAMES = {s.value: s.name.lower() for s in State}


def write_pose(ring, pose) -> None:
    """The published pose, for stages that learn from it (the legs stage's camera extrinsics)."""
    v = ring.claim()
    v["t_sample"], v["t_out"], v["input_seq"] = pose.t_sample, time.monotonic_ns(), 0
    v["flags"], v["root"], v["quats"] = pose.flags, pose.root, pose.quats
    v["src"], v["conf"], v["valid"] = pose.src, pose.conf, 1
    ring.commit()


class _Hold:
    """The last published pose, re-sent with decaying confidence when input stops."""

    def __init__(self, decay_s: float) -> None:
        self.decay_s = decay_s
        self.last: ComposedPose | None = None

    def frame(self, now_ns: int) -> ComposedPose:
        p = self.last
        assert p is not None
        k = float(np.exp(-max(0.0, (now_ns - p.t_sample) * 1e-9) / self.decay_s))
        return dataclasses.replace(p, conf=p.conf * k, src=np.full_like(p.src, JointSource.HELD),
                                   flags=int(p.flags) | int(Flag.STALE_INPUT | Flag.DEGRADED))


class FusionStage(Stage):
    name = "fusion"

    def run(self) -> int:
        p = self.cfg.publish
        try:
            pub = PosePublisher(p.host, p.port, p.send_hwm, self.cfg.daemon.user, auth=p.auth,
                                curve_secret_key=p.curve_secret_key, curve_clients_dir=p.curve_clients_dir,
                                allow_ips=p.allow_ips)
        except BindError as e:
            raise StageConfigError(str(e)) from None
        spec = pipeline.stage_spec(self.cfg, self.name)
        rings = {name: self.ring(name) for name in spec.reads}
        source = make_input(rings)
        lower = LowerBodyFuser(self.cfg.fusion, rings.get("legs"),
                               learned=learned_legs.from_config(self.cfg.lower_body, self.cfg.fusion.floor_y))
        fused = self.ring("fused") if "fused" in spec.writes else None
        tel = Telemetry.attach(segment_name(self.cfg.daemon.instance, "telemetry"))
        status_period = 1e9 / p.status_hz if p.status_hz > 0 else None
        next_status = time.monotonic_ns()
        period_s = 1.0 / self.cfg.source.rate_hz
        hold = _Hold(self.cfg.fusion.hold_decay_s) if self.cfg.fusion.hold_publish else None
        warm_up = Prewarm(self.cfg.fusion.prewarm_lead_ms * 1e-3)
        last_input = time.monotonic()
        last_in = None
        try:
            while not self.stopping:
                # With a pose to hold, wait at most 2.5 sample periods: clients keep getting
                # frames (flagged STALE_INPUT) while an input stage restarts or a device stalls.
                holding = hold is not None and hold.last is not None
                wait = max(0.0, last_input + 2.5 * period_s - time.monotonic()) if holding else 0.1
                got = source.next(timeout_s=warm_up.timeout(wait))
                self.stats.heartbeat()
                if got is None and warm_up.due():
                    source.rewarm()  # the next input is due: warm the composition, the lower
                    if last_in is not None:  # body's fusion and the encoder
                        lower.rewarm(last_in)
                    if hold is not None and hold.last is not None:
                        p_ = hold.last
                        v1.encode_pose(v1.PoseFrame(seq=0, t_sample=p_.t_sample, t_pub=0, t_wall=0, root=p_.root,
                                                    quats=p_.quats, src=p_.src, conf=conf_to_u8(p_.conf),
                                                    flags=p_.flags, trackers=p_.trackers))
                    continue
                if got is None and holding and time.monotonic() >= last_input + 2.5 * period_s:
                    held = hold.frame(time.monotonic_ns())
                    pub.send_pose(held.t_sample, held.root, held.quats, held.src, conf_to_u8(held.conf),
                                  held.flags, held.trackers)
                    self.stats.inc("held")
                    last_input = time.monotonic() - 1.5 * period_s  # then one every sample period
                if got is not None:
                    warm_up.arrived()
                    last_input = time.monotonic()
                    missed, pose = got
                    last_in = pose
                    pose = lower(pose)
                    if hold is not None:
                        hold.last = pose
                    if fused is not None:
                        write_pose(fused, pose)
                    self.stats.inc("frames_in")
                    if missed:
                        self.stats.inc("overruns", missed)
                    t_pub = pub.send_pose(pose.t_sample, pose.root, pose.quats, pose.src,
                                          conf_to_u8(pose.conf), pose.flags, pose.trackers)
                    self.stats.observe("publish", (t_pub - pose.t_sample) * 1e-9)
                    if lower.new_legs_t is not None:  # camera frame capture -> its legs published
                        self.stats.observe("camera", (t_pub - lower.new_legs_t) * 1e-9)
                    self.stats.observe("stage", (t_pub - pose.t_sample) * 1e-9)
                    self.stats.inc("published")
                now = time.monotonic_ns()
                if status_period is not None and now >= next_status:
                    next_status = now + int(status_period)
                    pub.send_status(self._stage_states(tel))
                self.stats.set("dropped", pub.dropped)
        finally:
            pub.close()
            tel.close()
        return 0

    @staticmethod
    def _stage_states(tel: Telemetry) -> dict[str, dict]:
        out = {}
        for row in tel.rows:
            name = bytes(row["name"]).decode()
            if name:
                out[name] = {"state": _STATE_NAMES.get(int(row["state"]), "unknown"),
                             "restarts": int(row["restarts"]), "pid": int(row["pid"])}
        return out
