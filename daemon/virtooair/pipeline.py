"""The daemon's topology in one place: which stage processes run and which rings
connect them, given a config.

    tracking stage (the source) --tracker--> fusion [+ upper body] --> ZeroMQ
                                                                       ^  |
    [camera stage] --camera--> [legs stage] --legs---------------------+  |
                                     ^------------- fused (feedback) -----+
    [recorder] reads tracker (and camera): it only observes.
    [output_*] (VMC, VRChat OSC, ...) read fused: they only observe.

Several cameras (``camera.devices``, no calibration): camera ``i`` is its own capture
stage and legs stage with its own rings and its own extrinsics — ``camera`` / ``legs``
for the first (one camera is exactly the single-camera daemon: same names, metrics and
tests), ``camera1`` / ``legs1``, ``camera2`` / ``legs2`` ... for the others
(``camera_stage(i)``, ``legs_stage(i)``; ``camera_index(name)`` goes back).  Every legs
stage reads the one "fused" ring; fusion reads every legs ring and combines the views
(``fusion.views``).  The recorder keeps the first camera's frames.

The learned upper body (IK + CCD) runs inside the fusion stage (``hot_path.topology =
"merged"``, the default): one process and one wake-up from the tracker sample to the
published frame.  That process has a warm standby (``StageSpec.standby``): a second
fusion process, loaded and warmed up, that takes over the moment the active one dies
(``stages.standby``).  ``topology = "split"`` keeps the upper body in its own stage
(``--tracker--> upper_body --upper--> fusion``), fusion reading both rings.

Stages in brackets are absent in some configurations; fusion uses what is there
(ground truth from a source that carries it when no upper-body stage runs).  The
legs stage reads the published body back ("fused") to learn where the camera looks
from.

``resolve(cfg)`` decides once — the supervisor calls it at start-up — and the result
travels to every stage process (``Topology.to_json`` / ``from_json``), so a stage
never decides again (a model file that appears later cannot change a running daemon's
shape).  Everything else asks the ``Topology`` instead of deriving stages or rings.
"""
from __future__ import annotations

import importlib
import json
from dataclasses import asdict, dataclass

import numpy as np

from .config import Config, camera_devices
from .model_files import model_path
from .outputs import registry as outputs
from .shm import layouts
from .sources import registry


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
    observer: bool = False
    """Reads rings without feeding anything (the recorder): nothing waits for it."""
    chain: bool = False
    """On the 90 Hz chain (sample -> published): gets ``priority.chain``'s scheduling."""
    standby: bool = False
    """Runs with a warm standby process that takes over when the active one dies."""

    def load(self) -> type:
        mod, cls = self.target.split(":")
        return getattr(importlib.import_module(mod), cls)


@dataclass(frozen=True)
class Parts:
    """The optional stages a configuration runs (what ``resolve`` decides)."""
    upper_body: bool
    camera: bool
    recorder: bool
    outputs: tuple[str, ...] = ()
    """Output stages (``outputs.registry`` names): observers of the fused ring."""
    cameras: int = 1
    """How many cameras (each a capture and a legs stage) when ``camera``."""
    merged: bool = True
    """The upper body runs inside the fusion stage (``hot_path.topology``)."""
    standby: bool = False
    """The fusion stage runs with a warm standby (``hot_path.standby``)."""
    compiled: bool = False
    """The 90 Hz path uses the C library (``hot_path.compiled``; it built and loaded at
    start-up), else the Python reference."""


def camera_stage(i: int) -> str:
    """Name of camera ``i``'s capture stage and of the ring it writes."""
    return "camera" if i == 0 else f"camera{i}"


def legs_stage(i: int) -> str:
    """Name of camera ``i``'s legs stage and of the ring it writes."""
    return "legs" if i == 0 else f"legs{i}"


def camera_index(name: str) -> int | None:
    """Which camera a ``camera*`` / ``legs*`` stage or ring belongs to (None: neither)."""
    for kind in ("camera", "legs"):
        if name == kind:
            return 0
        if name.startswith(kind) and name[len(kind):].isdigit() and name[len(kind)] != "0":
            return int(name[len(kind):])
    return None


def upper_body_runs(cfg: Config) -> bool:
    """The upper-body stage runs when enabled and, for sources that carry ground truth
    (synthetic, replay), only when its model exists — they publish the ground truth
    without it.  With live hardware a missing model is an error the stage reports."""
    ub = cfg.upper_body
    if not ub.enabled:
        return False
    if registry.of(cfg).carries_ground_truth:
        return model_path(ub.model).is_file()
    return True


@dataclass(frozen=True)
class Topology:
    parts: Parts
    stages: tuple[StageSpec, ...]
    rings: tuple[RingSpec, ...]

    def stage(self, name: str) -> StageSpec:
        for s in self.stages:
            if s.name == name:
                return s
        raise KeyError(f"no stage named {name!r} in this configuration")

    def ring(self, name: str) -> RingSpec | None:
        return next((r for r in self.rings if r.name == name), None)

    def runs(self, stage: str) -> bool:
        return any(s.name == stage for s in self.stages)

    @property
    def stage_names(self) -> list[str]:
        return [s.name for s in self.stages]

    def readers(self, ring: str) -> list[str]:
        """Stages reading ``ring`` that the data flow waits for (observers excluded)."""
        return [s.name for s in self.stages if ring in s.reads and not s.observer]

    def writers(self, ring: str) -> list[str]:
        return [s.name for s in self.stages if ring in s.writes]

    def downstream(self, ring: str, paced_by: str = "camera") -> list[str]:
        """Stages fed by ``ring`` transitively, one item per item written there, in
        pipeline order.  Stages reading ``paced_by`` go at that ring's pace (one item per
        camera frame), so they and observers are left out; ``paced_by`` covers its numbered
        siblings (``camera1``, ... of several cameras)."""
        def paced(name: str) -> bool:
            return name == paced_by or (name.startswith(paced_by) and name[len(paced_by):].isdigit())
        specs = [s for s in self.stages if not s.observer and not any(paced(r) for r in s.reads)]
        fed, out = {ring}, []
        for _ in specs:
            for s in specs:
                if s.name not in out and fed & set(s.reads):
                    out.append(s.name)
                    fed |= set(s.writes)
        return out

    def to_json(self) -> str:
        return json.dumps(asdict(self.parts))

    @classmethod
    def from_json(cls, cfg: Config, text: str) -> Topology:
        """The topology ``resolve`` made for ``cfg`` (rebuilt from its decisions)."""
        d = json.loads(text)
        return _build(cfg, Parts(**{**d, "outputs": tuple(d.get("outputs", ()))}))


def compiled_runs(cfg: Config) -> bool:
    """``hot_path.compiled``: off -> False; auto -> whether the C library builds and loads
    (compiled now if missing); on -> True, or ``native.NativeUnavailable``."""
    from . import native
    return native.load(cfg.hot_path.compiled) is not None


def resolve(cfg: Config) -> Topology:
    """Decide which stages and rings this configuration has (and whether the 90 Hz path
    runs compiled: raises ``native.NativeUnavailable`` for ``compiled = "on"`` without
    the library)."""
    return _build(cfg, Parts(upper_body=upper_body_runs(cfg), camera=cfg.camera.enabled,
                             recorder=bool(cfg.record.file), outputs=outputs.enabled(cfg),
                             cameras=len(camera_devices(cfg.camera)), merged=cfg.hot_path.topology == "merged",
                             standby=cfg.hot_path.standby, compiled=compiled_runs(cfg)))


def _build(cfg: Config, parts: Parts) -> Topology:
    rings = [RingSpec("tracker", layouts.TRACKER_SAMPLE, cfg.rings.tracker_slots)]
    stages = [StageSpec("tracking", "virtooair.stages.tracking:TrackingStage", writes=("tracker",), reads=(),
                        chain=True)]
    fusion_reads: tuple[str, ...] = ("tracker",)
    if parts.upper_body and not parts.merged:
        rings.append(RingSpec("upper", layouts.POSE, cfg.rings.pose_slots))
        stages.append(StageSpec("upper_body", "virtooair.stages.upper_body:UpperBodyStage", writes=("upper",),
                                reads=("tracker",), chain=True))
        fusion_reads = ("upper", "tracker")
    if parts.camera:
        for i in range(max(1, parts.cameras)):
            cam, legs = camera_stage(i), legs_stage(i)
            rings.append(RingSpec(cam, layouts.camera_frame(cfg.camera.height, cfg.camera.width),
                                  cfg.camera.slots))
            rings.append(RingSpec(legs, layouts.LEGS, cfg.rings.pose_slots))
            stages.append(StageSpec(cam, "virtooair.stages.camera:CameraStage", writes=(cam,), reads=()))
            stages.append(StageSpec(legs, "virtooair.stages.legs:LegsStage", writes=(legs,), reads=(cam, "fused")))
            fusion_reads = fusion_reads + (legs,)
        rings.append(RingSpec("fused", layouts.POSE, cfg.rings.pose_slots))
    if parts.outputs and not parts.camera:  # the published body, for the output stages too
        rings.append(RingSpec("fused", layouts.POSE, cfg.rings.pose_slots))
    stages.append(StageSpec("fusion", "virtooair.stages.fusion:FusionStage",
                            writes=("fused",) if parts.camera or parts.outputs else (), reads=fusion_reads,
                            chain=True, standby=parts.standby))
    if parts.recorder:  # the sensor rings: tracker samples and camera frames
        stages.append(StageSpec("recorder", "virtooair.stages.recorder:RecorderStage", writes=(),
                                reads=("tracker", "camera") if parts.camera else ("tracker",), observer=True))
    for name in parts.outputs:  # each its own process: a slow receiver never touches the publisher
        kind = outputs.get(name)
        stages.append(StageSpec(kind.stage, kind.target, writes=(), reads=("fused",), observer=True))
    return Topology(parts, tuple(stages), tuple(rings))
