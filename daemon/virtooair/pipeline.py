"""The daemon's topology in one place: which stage processes run and which rings
connect them, given a config.

    sources (tracking stage) --tracker ring--> [upper_body] --upper ring--> fusion -> ZeroMQ
    camera stage --camera ring--> legs stage --legs ring--------------------^

Stages that do not exist yet in a configuration are simply absent; fusion uses what
is there (ground truth from a synthetic source when no IK stage runs).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass

import numpy as np

from .config import Config
from .shm import layouts
from .upper_body.paths import stage_enabled


@dataclass(frozen=True)
class RingSpec:
    name: str
    dtype: np.dtype
    slots: int


@dataclass(frozen=True)
class StageSpec:
    name: str
    target: str  # "module:Class"
    writes: tuple[str, ...]
    reads: tuple[str, ...]

    def load(self) -> type:
        mod, cls = self.target.split(":")
        return getattr(importlib.import_module(mod), cls)


def rings(cfg: Config) -> list[RingSpec]:
    out = [RingSpec("tracker", layouts.TRACKER_SAMPLE, cfg.rings.tracker_slots)]
    if stage_enabled(cfg):
        out.append(RingSpec("upper", layouts.POSE, cfg.rings.pose_slots))
    if cfg.camera.enabled:
        out.append(RingSpec("camera", layouts.camera_frame(cfg.camera.height, cfg.camera.width),
                            cfg.camera.slots))
        out.append(RingSpec("legs", layouts.LEGS, cfg.rings.pose_slots))
        out.append(RingSpec("fused", layouts.POSE, cfg.rings.pose_slots))
    return out


def stages(cfg: Config) -> list[StageSpec]:
    return _processing_stages(cfg) + _session_stages(cfg)


def _processing_stages(cfg: Config) -> list[StageSpec]:
    out = [StageSpec("tracking", "virtooair.stages.tracking:TrackingStage", writes=("tracker",), reads=())]
    fusion_reads: tuple[str, ...] = ("tracker",)
    if stage_enabled(cfg):
        out.append(StageSpec("upper_body", "virtooair.stages.upper_body:UpperBodyStage", writes=("upper",),
                             reads=("tracker",)))
        fusion_reads = ("upper", "tracker")
    if cfg.camera.enabled:
        out.append(StageSpec("camera", "virtooair.stages.camera:CameraStage", writes=("camera",), reads=()))
        # legs also reads the published body ("fused") to learn where the camera looks from
        out.append(StageSpec("legs", "virtooair.stages.legs:LegsStage", writes=("legs",),
                             reads=("camera", "fused")))
        fusion_reads = fusion_reads + ("legs",)
    fusion_writes = ("fused",) if cfg.camera.enabled else ()
    out.append(StageSpec("fusion", "virtooair.stages.fusion:FusionStage", writes=fusion_writes,
                         reads=fusion_reads))
    return out


def _session_stages(cfg: Config) -> list[StageSpec]:
    """The recorder (record.file set) reads the sensor rings: tracker samples and camera frames."""
    if not cfg.record.file:
        return []
    have = {r.name for r in rings(cfg)}
    reads = tuple(n for n in ("tracker", "camera") if n in have)
    return [StageSpec("recorder", "virtooair.stages.recorder:RecorderStage", writes=(), reads=reads)]


def stage_spec(cfg: Config, name: str) -> StageSpec:
    for s in stages(cfg):
        if s.name == name:
            return s
    raise KeyError(f"no stage named {name!r} in this configuration")
