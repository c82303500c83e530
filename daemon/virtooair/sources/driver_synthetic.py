"""Synthetic tracking source: procedural SMPL motion -> headset and controller poses.

The devices are derived from the ground-truth body exactly as a Vive reports them
(core.rig offsets), and the ground truth travels with each sample so evaluations and
the publisher (until the learned IK runs) can use it.
"""
from __future__ import annotations

import time

import numpy as np

from ..core import fk, rig, smpl
from ..protocol.v1 import Flag
from ..shm import layouts
from . import tracker_sim
from .base import TrackerSource
from .synthetic_motion import SyntheticMotion


def default_calibration() -> tuple[float, float]:
    """(arm span, T-pose headset height) of the default skeleton, as calibration gives them."""
    gpos, grot = fk.forward_kinematics(np.array([0.0, smpl.PELVIS_HEIGHT, 0.0]),
                                       np.tile([0.0, 0.0, 0.0, 1.0], (24, 1)))
    lp, _ = rig.attach(gpos[smpl.J["left_wrist"]], grot[smpl.J["left_wrist"]],
                       rig.WRIST_TO_CONTROLLER_POS["left"], rig.WRIST_TO_CONTROLLER_ROT["left"])
    rp, _ = rig.attach(gpos[smpl.J["right_wrist"]], grot[smpl.J["right_wrist"]],
                       rig.WRIST_TO_CONTROLLER_POS["right"], rig.WRIST_TO_CONTROLLER_ROT["right"])
    hp, _ = rig.attach(gpos[smpl.J["head"]], grot[smpl.J["head"]], rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT)
    return float(np.linalg.norm(lp - rp)), float(hp[1])


def fill_devices_from_body(rec: np.ndarray, root: np.ndarray, local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Write headset + controller poses and the ground truth of bodies into samples
    (``rec`` of shape (...) with root (..., 3) and local (..., 24, 4)); returns the
    bodies' world joint positions and rotations."""
    gpos, grot = fk.forward_kinematics(root, local)
    devices = (
        (layouts.HMD, "head", rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT),
        (layouts.LEFT, "left_wrist", rig.WRIST_TO_CONTROLLER_POS["left"], rig.WRIST_TO_CONTROLLER_ROT["left"]),
        (layouts.RIGHT, "right_wrist", rig.WRIST_TO_CONTROLLER_POS["right"], rig.WRIST_TO_CONTROLLER_ROT["right"]),
    )
    for slot, joint, off_p, off_r in devices:
        j = smpl.J[joint]
        p, q = rig.attach(gpos[..., j, :], grot[..., j, :], off_p, off_r)
        rec["dev_pos"][..., slot, :] = p
        rec["dev_rot"][..., slot, :] = q
        rec["dev_valid"][..., slot] = 1
    rec["has_gt"] = 1
    rec["gt_root"] = root
    rec["gt_quats"] = local
    return gpos, grot


class SyntheticSource(TrackerSource):
    name = "synthetic"

    CHUNK = 45  # ticks computed together (vectorised), half a second at 90 Hz

    def __init__(self, seed: int = 0, rate_hz: float = 90.0, ground_truth: bool = True,
                 trackers: list[str] | None = None) -> None:
        self.motion = SyntheticMotion(seed)
        self.seed = seed
        self.trackers = list(trackers or [])    # simulated Vive tracker roles (sources.tracker_sim)
        tracker_sim.check_roles(self.trackers, "trackers")
        self.ground_truth = ground_truth
        self.arm_span, self.head_height = default_calibration()
        self.period_s = 1.0 / rate_hz
        self._n = 0
        self._chunk: np.ndarray | None = self._prepare(0)  # None: the next read computes the next chunk

    @classmethod
    def from_config(cls, cfg) -> SyntheticSource:
        return cls(seed=cfg.source.synthetic.seed, rate_hz=cfg.source.rate_hz,
                   ground_truth=cfg.source.synthetic.ground_truth, trackers=cfg.source.synthetic.trackers)

    @classmethod
    def session_metadata(cls, cfg) -> dict:
        return {"devices": {"synthetic_seed": cfg.source.synthetic.seed}}

    def _prepare(self, n0: int) -> np.ndarray:
        # Bodies are computed ahead, a chunk at a time, off the latency path: reading a
        # sample then costs a copy, as reading a real tracker does.  Motion time of tick
        # n is n / rate, so the stream is deterministic.
        buf = np.zeros((self.CHUNK,), layouts.TRACKER_SAMPLE)
        root, local = self.motion.pose((n0 + np.arange(self.CHUNK)) * self.period_s)
        gpos, grot = fill_devices_from_body(buf, root, local)
        if self.trackers:   # noise and dropouts drawn per chunk from (seed, tick): deterministic
            rng = np.random.default_rng((self.seed, n0))
            poses, valid = tracker_sim.simulate(gpos, grot, self.trackers, rng, 1.0 / self.period_s)
            tracker_sim.fill_samples(buf, poses, valid, self.trackers)
        return buf

    def sample_for_tick(self, n: int) -> np.ndarray:
        """The body/devices record of tick n (without timestamps)."""
        return self._prepare(n)[0]

    def read(self, rec: np.ndarray, now_ns: int) -> bool:
        if self._chunk is None:
            self._chunk = self._prepare(self._n - self._n % self.CHUNK)
        rec[...] = self._chunk[self._n % self.CHUNK]
        self._n += 1
        rec["t_sample"] = time.monotonic_ns()
        rec["source_seq"] = self._n
        rec["flags"] = int(Flag.SYNTHETIC | Flag.HMD_TRACKED | Flag.LEFT_CONTROLLER_TRACKED
                           | Flag.RIGHT_CONTROLLER_TRACKED | Flag.CALIBRATED)
        rec["arm_span"] = self.arm_span
        rec["head_height"] = self.head_height
        if not self.ground_truth:  # devices only, as a real Vive
            rec["has_gt"] = 0
            rec["gt_root"] = 0.0
            rec["gt_quats"] = 0.0
        if self._n % self.CHUNK == 0:
            self._chunk = None
        return True

    def idle(self) -> None:
        if self._chunk is None:
            self._chunk = self._prepare(self._n - self._n % self.CHUNK)


def sample_records(n: int, seed: int = 0, ground_truth: bool = True) -> list[np.ndarray]:
    """``n`` consecutive samples as separate 0-d TRACKER_SAMPLE records (benchmarks, tests)."""
    src = SyntheticSource(seed, ground_truth=ground_truth)
    out = []
    for _ in range(n):
        r = np.zeros((), layouts.TRACKER_SAMPLE)
        src.read(r, 0)
        src.idle()
        out.append(r)
    return out
