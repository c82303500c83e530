"""The learned lower body inside the fusion path (``learned_legs`` model, onnxruntime, 1 thread).

At every tracker sample the headset and controllers are recovered from the composed
upper body (the upper-body solver put the head and wrists on them; ``core.rig`` gives
the device offsets, exactly as training made them from mocap), pushed into the causal
device window, and joined with the newest camera legs estimate (its age and per-joint
confidence; masked when there is none).  The model returns the pelvis orientation and
the leg rotations; ``fusion.lower_body`` then splits the spine and grounds the feet as
for the camera legs.

A missing or unloadable model leaves ``model`` None: the fuser keeps today's filter +
stance path and flags its frames DEGRADED (logged once, here).  A camera estimate with
NaN/inf values, non-unit quaternions or confidences outside [0, 1] is ignored.
"""
from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..core import scalar as S
from ..learned_legs import features as F
from ..learned_legs import live
from ..learned_legs.model import LowerBodyModel, LowerBodyModelError
from ..native import fusion as fusion_native
from ..protocol.v1 import Flag
from . import handover
from .handover import Step

log = logging.getLogger(__name__)
_PERSON = int(Flag.PERSON_VISIBLE)
UNIT_TOLERANCE = 1e-3
STATE_RESET_S = 0.5
"""A recurrent model's state starts again from zeros after a gap in the samples longer than this
(tracking lost, a paused replay): the state describes motion that is no longer going on."""
PUBLISHED_KEPT = 45
"""Published pelvis rotations kept (0.5 s at 90 Hz: more than the camera's latency)."""
SMOOTH_S = 0.035
"""Time constant of the exponential smoothing of the shown pelvis and legs: the camera
input changes in 30 Hz steps, which the bare output would show as jerks.  35 ms is the
longest whose ramp lag (29.7 ms at 90 Hz) stays within issue 27's 30 ms."""
CAMERA_WEIGHT = 0.2
"""Share of a fresh, confident camera joint (the alpha-beta prediction of the camera
stage) in the shown rotation; the model gives the rest and everything else."""
HANDOVER_S = handover.SPAN_S
"""When the model takes a new camera estimate, the step that makes in its output is handed over
within this (``fusion.handover``) instead of shown at once."""
PELVIS_TILT = 0.5
"""Share of the model's pelvis tilt (its swing off the vertical) that is used when the
model places the pelvis without a camera.  The root hangs from spine3 through the spine split in thirds,
which bends unlike a real spine: with the full predicted tilt the hips land further
from where they are than with an upright pelvis; half the tilt lands them closest."""


def valid_camera_legs(legs: np.ndarray | None, conf: np.ndarray | None) -> bool:
    """Finite unit quaternions (8, 4) and finite confidences in [0, 1]."""
    if legs is None or conf is None:
        return False
    legs, conf = np.asarray(legs, np.float64), np.asarray(conf, np.float64)
    if legs.shape != (F.N_LEG, 4) or conf.shape != (F.N_LEG,):
        return False
    if not (np.isfinite(legs).all() and np.isfinite(conf).all()):
        return False
    return bool(np.all(np.abs(np.linalg.norm(legs, axis=-1) - 1.0) < UNIT_TOLERANCE)
                and np.all((conf >= 0.0) & (conf <= 1.0)))


@dataclass
class LearnedState:
    """Everything ``LearnedLegs`` keeps between samples (part of ``FusionState``)."""
    window: live.WindowState | fusion_native.NativeWindowState = field(default_factory=live.WindowState)
    cam: live.Camera | None = None                    # never changed once made
    ignored: int = 0
    """Camera estimates dropped as invalid (NaN/inf, non-unit, confidence out of range)."""
    prev: tuple[int, list[S.Quat] | np.ndarray] | None = None
    """(t_ns, shown pelvis + 8 legs: a list, or a (9, 4) array from the compiled frame);
    replaced, not changed."""
    published: deque[tuple[int, S.Quat]] = field(default_factory=lambda: deque(maxlen=PUBLISHED_KEPT))
    recurrent: tuple[int, np.ndarray] | None = None
    """A recurrent model's (t_ns, state (1, H) float32) after its last sample; replaced, not changed."""
    resets: int = 0
    """Times a recurrent state was dropped for being non-finite."""
    used: live.Camera | None = None
    """The camera estimate the model's last row was made with (None: none)."""
    handover: tuple[Step[tuple[list[S.Quat], float]], ...] = ()
    """New camera estimates' steps in the model output still fading (``fusion.handover``): per
    output quaternion old ⊗ new⁻¹, and the height's old - new; replaced, not changed."""

    def copy(self) -> LearnedState:
        return LearnedState(self.window.copy(), self.cam, self.ignored, self.prev,
                            deque(self.published, maxlen=PUBLISHED_KEPT), self.recurrent, self.resets, self.used,
                            self.handover)

    def state_before(self, t_ns: int, initial: np.ndarray) -> np.ndarray:
        """The recurrent state to step the sample at ``t_ns`` from: the last one, or ``initial``
        at the start or after a gap of more than ``STATE_RESET_S``."""
        r = self.recurrent
        if r is None or not 0 < t_ns - r[0] <= STATE_RESET_S * 1e9:
            return initial
        return r[1]

    def took_state(self, t_ns: int, state: np.ndarray) -> bool:
        """Keep the state after the sample at ``t_ns``; a non-finite one is dropped (the next
        sample starts from zeros) and counted: False."""
        if not np.isfinite(state).all():
            self.recurrent = None
            self.resets += 1
            if self.resets == 1:
                log.warning("learned lower body: its recurrent state became non-finite; starting it again "
                            "from zeros (counted, logged once)")
            return False
        self.recurrent = (int(t_ns), state)
        return True


class LearnedLegs:
    def __init__(self, model_path, floor_y: float = 0.0, model: LowerBodyModel | None = None,
                 smooth_s: float = SMOOTH_S, camera_weight: float = CAMERA_WEIGHT,
                 pelvis_tilt: float = PELVIS_TILT, with_camera: bool = False, native=None,
                 contacts: str = "estimated") -> None:
        """``model``: an already loaded model to share (the evaluation runs many motions);
        ``with_camera`` False: the camera stage's legs while the camera sees the person,
        the learned legs where that stage would show the standing stance; ``native``: the
        compiled library (``virtooair.native.load``) for the inputs, None: Python;
        ``contacts`` ``learned``: the model's contact head drives the grounding (``[lower_body]
        contacts``)."""
        if contacts not in ("learned", "estimated"):
            raise ValueError(f"contacts must be 'learned' or 'estimated', not {contacts!r}")
        self.with_camera = with_camera
        self.learned_contact = contacts == "learned"
        self.smooth_s = smooth_s
        self.camera_weight = camera_weight
        self.pelvis_tilt = pelvis_tilt
        self.model: LowerBodyModel | None = model
        self.error: str | None = None
        try:
            if self.model is None:
                self.model = LowerBodyModel(model_path, threads=1)
        except LowerBodyModelError as e:
            self.error = str(e)
            log.warning("learned lower body unavailable, using the camera filter + stance (DEGRADED): %s", e)
        self.window = live.Window(floor_y=floor_y)
        self._state = LearnedState(window=self.window.state)
        self.native: fusion_native.Inputs | None = None
        if native is not None:
            self.use_native(native)

    def use_native(self, lib) -> None:
        """Build the inputs with the compiled library from now on (the window moves into
        arrays, ``fusion_native.NativeWindowState``)."""
        if self.native is not None:
            return
        self.native = fusion_native.Inputs(lib, fusion_native.fusion_params(
            floor_y=self.window.floor_y, step_ns=self.window.step_ns, pelvis_tilt=self.pelvis_tilt,
            smooth_s=self.smooth_s, camera_weight=self.camera_weight, with_camera=self.with_camera,
            learned_contact=self.learned_contact))
        if isinstance(self._state.window, live.WindowState):
            self._state.window = fusion_native.NativeWindowState.of(self._state.window)

    @property
    def state(self) -> LearnedState:
        return self._state

    @state.setter
    def state(self, st: LearnedState) -> None:
        self._state = st
        if isinstance(st.window, live.WindowState):
            self.window.state = st.window

    @property
    def ignored(self) -> int:
        return self._state.ignored

    @property
    def degraded(self) -> bool:
        return self.model is None

    def observe(self, t_ns: int, legs: np.ndarray | None, conf: np.ndarray, flags: int) -> bool:
        """One camera legs estimate (as ``LowerBodyFuser.push_legs`` receives it); False
        when it is invalid (NaN/inf, non-unit, confidence out of range) and ignored."""
        if legs is None or not flags & _PERSON:
            return True                         # no person: the held estimate ages out
        if not valid_camera_legs(legs, conf):
            self._state.ignored += 1
            return False
        pelvis = self._pelvis_at(int(t_ns))
        if pelvis is not None:                  # else nothing published yet: unknown reference
            self._state.cam = live.Camera(int(t_ns), legs, conf, pelvis)
        return True

    def took(self, t_ns: int) -> bool:
        """Whether the camera estimate captured at ``t_ns`` is the one the model holds
        (valid, and a published pelvis to relate it to)."""
        c = self._state.cam
        return c is not None and c.t_ns == int(t_ns)

    def _pelvis_at(self, t_ns: int) -> S.Quat | None:
        """The pelvis published nearest ``t_ns`` (the legs stage solved against it)."""
        published = self._state.published
        if not published:
            return None
        return min(published, key=lambda e: abs(e[0] - t_ns))[1]

    def inputs(self, t_ns: int, root: np.ndarray, local: np.ndarray) -> tuple[np.ndarray, S.Quat]:
        """(model input row (1, N_INPUTS), the current heading) for the sample at ``t_ns``."""
        if self.native is not None:
            return self.native_inputs(t_ns, root, local).copy(), S.quat(self.native.aux[11:15])
        hp, hr, lp, rp, s3 = live.devices(root, local)
        dev, h = self.window.push(t_ns, hp, hr, lp, rp)
        c = self._state.cam
        cam = c.features(t_ns, h) if c is not None else live.absent()
        return np.array([dev + list(live.six_d(S.mul(S.conj(h), s3))) + cam], np.float32), h

    def native_inputs(self, t_ns: int, root: np.ndarray, local: np.ndarray) -> np.ndarray:
        """``inputs`` in C: the row is the binding's buffer (``self.native.x``, overwritten by the
        next call), ``self.native.aux`` has the heading and the fuser's torso."""
        assert self.native is not None and isinstance(self._state.window, fusion_native.NativeWindowState)
        n = self.native
        n.root[:] = root
        n.quats[:] = local
        n(int(t_ns), self._state.window, self._state.cam)
        return n.x

    def step(self, t_ns: int, root: np.ndarray, local: np.ndarray) -> F.Decoded | None:
        """Pelvis (world) and leg rotations for this sample, or None without a model."""
        if self.model is None:
            return None
        x, h = self.inputs(t_ns, root, local)
        model = self.model
        if getattr(model, "stateful", False):   # (a test double may be a bare run())
            before = self._state.state_before(int(t_ns), model.initial_state())
            y_arr, state = model.step(x, before)
            run_old: Callable[[np.ndarray], np.ndarray] = lambda xo: model.step(xo, before)[0][0]  # noqa: E731
            if not self._state.took_state(int(t_ns), state):
                return None
            y = y_arr[0].tolist()
        else:
            y = model.run(x)[0].tolist()
            run_old = lambda xo: model.run(xo)[0]  # noqa: E731
        if not all(map(math.isfinite, y)):
            return None
        y = self.hand_over(int(t_ns), x, h, y, run_old)
        q = [_quat_at(y, i) for i in range(F.N_QUATS)]
        # without a camera the tilt is scaled (PELVIS_TILT); with one, the camera pelvis
        # (fusion.pelvis) tilts fully and the model's pelvis stands in for it between
        pelvis = q[0] if x[0, F.CAMERA_OFFSET] > 0 else scaled_tilt(q[0], self.pelvis_tilt)
        pc = S.conj(pelvis)
        legs = [S.mul(pc, q[1]), S.mul(pc, q[2]), *q[3:]]
        return F.Decoded(np.array(S.canonical(S.mul(h, pelvis))), np.array([S.canonical(r) for r in legs]),
                         y[F.HEIGHT_COLUMN], (y[F.CONTACT_COLUMN], y[F.CONTACT_COLUMN + 1]))

    def hand_over(self, t_ns: int, x: np.ndarray, h: S.Quat, y: list[float],
                  run: Callable[[np.ndarray], np.ndarray]) -> list[float]:
        """The model output ``y`` (of the row ``x``, heading ``h``) with the steps new camera
        estimates made in it handed over (``fusion.handover``, ``HANDOVER_S``): when the row holds
        another camera estimate than the last one did, the model also runs (``run``) on this row
        with the last estimate's features, and the difference of the two outputs fades out."""
        st = self._state
        cam = st.cam
        if cam is not st.used and HANDOVER_S > 0:
            old = st.used
            feats = old.features(t_ns, h) if old is not None else live.absent()
            x_old = x.copy()
            x_old[0, F.CAMERA_OFFSET:F.CAMERA_OFFSET + len(feats)] = feats
            y_old = [float(v) for v in run(x_old)]
            if all(map(math.isfinite, y_old)):
                d = [S.mul(_quat_at(y_old, i), S.conj(_quat_at(y, i))) for i in range(F.N_QUATS)]
                st.handover = (*st.handover, Step(t_ns, (d, y_old[F.HEIGHT_COLUMN] - y[F.HEIGHT_COLUMN])))
        st.used = cam
        if not st.handover:
            return y
        st.handover, shown = handover.live(st.handover, t_ns, HANDOVER_S)
        if not shown:
            return y
        out = list(y)
        for i in range(F.N_QUATS):
            q = _quat_at(y, i)
            for k, (d, _) in shown:                  # newest first: the innermost factor
                q = S.mul(S.slerp_from_identity(d[i], k), q)
            out[4 * i:4 * i + 4] = q
        out[F.HEIGHT_COLUMN] = y[F.HEIGHT_COLUMN] + sum(k * dh for k, (_, dh) in shown)
        # float32, as the model's output buffer holds it (the compiled frame decodes from there)
        return np.array(out, np.float32).tolist()

    def attach(self, d: F.Decoded, camera_pelvis: S.Quat | None, t_ns: int,
               camera_legs: np.ndarray | None = None, camera_ok: np.ndarray | None = None,
               smooth_pelvis: bool = True) -> tuple[S.Quat, np.ndarray]:
        """(published pelvis, leg rotations (8, 4)) of the sample at ``t_ns``: the pelvis
        the camera placed (``fusion.pelvis``) when there is one, with the hips turned so
        the thighs stay where the model put them; else the model's pelvis.  A fresh camera
        prediction ``camera_legs`` (relative to the published pelvis) takes
        ``camera_weight`` of each joint where ``camera_ok``.  Then smoothed (the pelvis
        only with ``smooth_pelvis``), and remembered: camera legs captured now are
        relative to this pelvis."""
        legs = [S.quat(r) for r in d.legs]
        model_pelvis = S.quat(d.pelvis)
        if camera_pelvis is None:
            pelvis = model_pelvis
        else:
            pelvis = camera_pelvis
            rel = S.mul(S.conj(camera_pelvis), model_pelvis)
            for i in (0, 1):                       # smpl.LOWER_BODY starts with both hips
                legs[i] = S.mul(rel, legs[i])
        if camera_legs is not None and self.camera_weight > 0:
            cam = np.asarray(camera_legs, np.float64).tolist()
            for i in range(len(legs)):
                if camera_ok is None or camera_ok[i]:
                    legs[i] = _toward(legs[i], S.normalize(tuple(cam[i])), self.camera_weight)
        out = [pelvis, *legs]
        prev = self._state.prev
        if prev is not None and self.smooth_s > 0 and 0 < t_ns - prev[0] < 0.25e9:
            a = 1.0 - math.exp(-(t_ns - prev[0]) * 1e-9 / self.smooth_s)
            # the compiled fusion frame keeps prev as a (9, 4) array
            pq = prev[1].tolist() if isinstance(prev[1], np.ndarray) else prev[1]
            out = [_toward(p, c, a) for p, c in zip(pq, out, strict=True)]
            if not smooth_pelvis:
                out[0] = pelvis
        self._state.prev = (int(t_ns), out)
        pelvis = out[0]
        self._state.published.append((int(t_ns), pelvis))
        return pelvis, np.array([S.canonical(r) for r in out[1:]])


def _quat_at(y: list[float], i: int) -> S.Quat:
    return S.normalize((y[4 * i], y[4 * i + 1], y[4 * i + 2], y[4 * i + 3]))


def scaled_tilt(q: S.Quat, k: float) -> S.Quat:
    """``q`` with its yaw kept and its swing off the vertical scaled by ``k``."""
    if k == 1.0:
        return q
    tw = S.twist_y(q)
    return S.normalize(S.mul(tw, S.slerp_from_identity(S.mul(S.conj(tw), q), k)))


def _toward(p: S.Quat, q: S.Quat, a: float) -> S.Quat:
    """Normalised lerp from p toward q (q on p's hemisphere) by a."""
    if p[0] * q[0] + p[1] * q[1] + p[2] * q[2] + p[3] * q[3] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return S.normalize((p[0] + a * (q[0] - p[0]), p[1] + a * (q[1] - p[1]), p[2] + a * (q[2] - p[2]),
                        p[3] + a * (q[3] - p[3])))


def from_config(cfg, floor_y: float, native=None) -> LearnedLegs | None:
    """``[lower_body]``: None when disabled (today's path, not degraded)."""
    if not cfg.enabled:
        return None
    from ..model_files import model_path
    return LearnedLegs(model_path(cfg.model), floor_y, with_camera=cfg.with_camera, native=native,
                       contacts=cfg.contacts)
