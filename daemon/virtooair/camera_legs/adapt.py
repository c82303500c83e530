"""The legs stage's frame budget: step down (lighter work per frame, fewer frames) when
it falls behind the camera, step back up when there is room again.

Beside a busy game the legs process gets what the scheduler leaves it.  Freezing the
legs is the worst outcome (the learned lower body copes with older camera legs, not
with none), so the stage trades detail for rate.  Rungs, from the configured best:

1. the configured model at the camera's rate, background model running;
2. the same without the background model while the person is tracked (the ROI tracker
   alone keeps the crop);
3. each lighter pose model in turn (heavy -> full -> lite), int8 encodings among them
   where their files are in the model folder (``<model>_int8``, made by
   models/convert_blazepose.py --int8): each step down takes the most accurate model
   (``ACCURACY_ORDER``) that is cheaper (``_DEFAULT_RATIO``) than the rung above it, so a
   model that another is cheaper *and* more accurate than never runs.  With the int8 files the
   converter makes today that is all of them: each agrees with heavy less than float lite
   does (models/blazepose.md), and only heavy's is cheaper than full;
4. fewer frames per second (20, 15, 10; the rest are skipped, newest kept).

``load`` = wall time spent per processed frame x processed frames per second: the
fraction of the stage's wall clock the pose model needs.  Wall time, not CPU time,
because being preempted is exactly what falling behind means.  A frame that waited
more than ``late_periods`` camera periods before we took it counts as behind too.
Hysteresis: down after ``down_after_s`` of being behind, up only when the next rung's
estimated load stays below ``up_load`` for ``up_after_s``; a step up that has to be
undone within ``up_after_s`` doubles the wait before the next try (up to ``max_up_after_s``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

MODELS = ("lite", "full", "heavy")
"""The float networks, lightest first."""
INT8 = "_int8"
ACCURACY_ORDER = ("lite_int8", "full_int8", "heavy_int8", "lite", "full", "heavy")
"""Every pose model, least accurate first, as measured against heavy on held-out real
photographs (models/blazepose.md: lite_int8 and full_int8 disagree with heavy more than float
lite does; heavy_int8's thighs and shins are closer than float lite's (6.0 / 7.8° vs 10.6 /
11.7°) but its feet are farther than full's (26.7° vs 19.9°), so it stays below the floats)."""
_DEFAULT_RATIO = {"lite": 0.83, "full": 1.0, "heavy": 2.2,
                  "lite_int8": 0.67, "full_int8": 0.64, "heavy_int8": 0.97}
"""Cost of a frame relative to full before a model's own cost is measured (a first guess,
replaced by the measured moving average as soon as that rung has run): the legs process's
CPU per estimate in ``bench --only camera`` (models/blazepose.md, the files without
segmentation).  The int8 ones: landmark inference int8 / float on the development machine's
CPU (AVX-512 VNNI, ONNX Runtime 1.32) times the float model's ratio."""


@dataclass(frozen=True)
class Rung:
    model: str
    fps: float
    background: bool

    def describe(self) -> str:
        return f"{self.model} @ {self.fps:g} fps{'' if self.background else ', no background model'}"


def lighter_models(model: str, int8: tuple[str, ...] | frozenset[str] = (),
                   accuracy: tuple[str, ...] = ACCURACY_ORDER) -> list[str]:
    """The models below ``model`` on the ladder, heaviest first: each step takes the most
    accurate model (``accuracy``, least first) that costs less than the current one;
    ``int8``: the networks whose int8 file exists."""
    if model not in accuracy:
        raise ValueError(f"unknown pose model {model!r}")
    have = [m for m in accuracy if m in MODELS or m.removesuffix(INT8) in int8]
    out: list[str] = []
    cost = _DEFAULT_RATIO[model]
    while True:
        cheaper = [m for m in have if _DEFAULT_RATIO[m] < cost]
        if not cheaper:
            return out
        out.append(cheaper[-1])
        cost = _DEFAULT_RATIO[cheaper[-1]]


def ladder(model: str, camera_fps: float, min_fps: float = 10.0, background: bool = True,
           int8: tuple[str, ...] | frozenset[str] = (), accuracy: tuple[str, ...] = ACCURACY_ORDER) -> tuple[Rung, ...]:
    """The rungs from the configured best (index 0) down.  ``int8``: the networks (lite,
    full, heavy) whose int8 encoding is available; ``accuracy``: lighter_models'."""
    if model not in accuracy:
        raise ValueError(f"unknown pose model {model!r}")
    rungs = [Rung(model, camera_fps, background)]
    if background:
        rungs.append(Rung(model, camera_fps, False))
    for m in lighter_models(model, int8, accuracy):
        rungs.append(Rung(m, camera_fps, False))
    for f in (20.0, 15.0, 10.0):
        if min_fps <= f < camera_fps:
            rungs.append(Rung(rungs[-1].model, f, False))
    return tuple(rungs)


def adapting(cfg: Any) -> bool:
    """Whether the legs stages adapt to their frame budget.  Not while replaying a
    session's camera frames: they replay losslessly, each waited for (replay/), and
    skipping or lightening them would make a replay differ from run to run."""
    return cfg.legs.adapt and cfg.camera.source != "session"


def ladder_for(cfg: Any) -> tuple[Rung, ...]:
    """The legs stages' rungs for a daemon config (the stage and the status/metrics
    readers agree on what a rung index means); one rung when not ``adapting``."""
    c = cfg.legs
    if not adapting(cfg):
        return (Rung(c.model, cfg.camera.fps, c.background == "adaptive"),)
    return ladder(c.model, cfg.camera.fps, min(c.min_fps, cfg.camera.fps), background=c.background == "adaptive",
                  int8=int8_available(c.model_dir))


def int8_available(model_dir: str = "") -> frozenset[str]:
    """The networks whose int8 file (pose_landmark_<model>_int8.onnx) is in the legs model
    folder (``legs.model_dir``, else models/)."""
    from pathlib import Path

    from ..model_files import models_dir
    d = Path(model_dir) if model_dir else models_dir()
    return frozenset(m for m in MODELS if (d / f"pose_landmark_{m}{INT8}.onnx").is_file())


@dataclass
class BudgetConfig:
    down_load: float = 0.95
    up_load: float = 0.7
    down_after_s: float = 1.0
    up_after_s: float = 5.0
    max_up_after_s: float = 60.0
    late_periods: float = 2.0
    warmup_s: float = 3.0
    """No step in the first seconds: the first inferences are slow (session warm-up, a
    backlog of frames) and would step a machine down that keeps up afterwards."""
    alpha: float = 0.15
    """Weight of the newest frame in the moving averages."""


@dataclass
class BudgetController:
    rungs: tuple[Rung, ...]
    camera_fps: float
    cfg: BudgetConfig = field(default_factory=BudgetConfig)
    index: int = 0
    steps_down: int = 0
    steps_up: int = 0
    _cost: float | None = None
    """Moving average of wall seconds per processed frame at the current rung."""
    _behind_since: float | None = None
    _room_since: float | None = None
    _up_wait: float = 0.0
    _last_up_at: float | None = None
    _last_taken: float | None = None
    _started: float | None = None
    input_fps: float | None = None
    """The rate frames really arrive at (a webcam may give less than asked for), when known:
    a rung cannot process more frames than that."""

    def __post_init__(self) -> None:
        self._up_wait = self.cfg.up_after_s

    @property
    def rung(self) -> Rung:
        return self.rungs[self.index]

    def load(self, index: int | None = None) -> float:
        """Estimated load of a rung (the current one by default); 0 before any frame.
        Other rungs scale the current measurement by the models' relative costs: a cost
        measured at another rung earlier is stale (it was measured under other load)."""
        r = self.rungs[self.index if index is None else index]
        fps = r.fps if self.input_fps is None else min(r.fps, self.input_fps)
        return 0.0 if self._cost is None else self._scaled(self._cost, self.rung, r) * fps

    @staticmethod
    def _scaled(cost: float, have: Rung, want: Rung) -> float:
        bg = 1.15 if want.background and not have.background else 1 / 1.15 if have.background and not want.background \
            else 1.0
        return cost * _DEFAULT_RATIO[want.model] / _DEFAULT_RATIO[have.model] * bg

    def take(self, now_s: float) -> bool:
        """Whether to process a camera frame now, at the current rung's rate (the stage
        always takes the newest frame it has; the others are skipped)."""
        period = 1.0 / self.rung.fps
        if self._last_taken is not None and now_s - self._last_taken < 0.9 * period:
            return False
        self._last_taken = now_s
        return True

    def observe(self, now_s: float, busy_s: float, age_s: float) -> Rung | None:
        """One processed frame: ``busy_s`` wall seconds spent on it, ``age_s`` how old it
        was when taken.  Returns the new rung when this frame moved the stage to one."""
        a = self.cfg.alpha
        self._cost = busy_s if self._cost is None else (1 - a) * self._cost + a * busy_s
        if self._started is None:
            self._started = now_s
        if now_s - self._started < self.cfg.warmup_s:
            return None
        behind = self.load() > self.cfg.down_load or age_s > self.cfg.late_periods / self.camera_fps
        if behind:
            self._room_since = None
            self._behind_since = now_s if self._behind_since is None else self._behind_since
            if now_s - self._behind_since >= self.cfg.down_after_s and self.index + 1 < len(self.rungs):
                if self._last_up_at is not None and now_s - self._last_up_at < self._up_wait:
                    self._up_wait = min(2 * self._up_wait, self.cfg.max_up_after_s)  # that step up failed
                self._last_up_at = None
                return self._move(+1)
            return None
        self._behind_since = None
        if self.index == 0 or self.load(self.index - 1) >= self.cfg.up_load:
            self._room_since = None
            return None
        self._room_since = now_s if self._room_since is None else self._room_since
        if now_s - self._room_since >= self._up_wait:
            self._last_up_at = now_s
            return self._move(-1)
        return None

    def _move(self, d: int) -> Rung:
        old = self.rung
        self.index += d
        if d > 0:
            self.steps_down += 1
        else:
            self.steps_up += 1
        if self._cost is not None:
            self._cost = self._scaled(self._cost, old, self.rung)
        self._behind_since = self._room_since = None
        return self.rung
