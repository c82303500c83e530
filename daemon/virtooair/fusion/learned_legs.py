"""The learned lower body inside the fusion path (``lower_body`` model, onnxruntime, 1 thread).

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
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..core import fk, quat, rig, smpl
from ..lower_body import features as F
from ..lower_body.model import LowerBodyModel, LowerBodyModelError
from ..protocol.v1 import Flag

log = logging.getLogger(__name__)
_HEAD, _LW, _RW, _S3 = smpl.J["head"], smpl.J["left_wrist"], smpl.J["right_wrist"], smpl.J["spine3"]
_PERSON = int(Flag.PERSON_VISIBLE)
UNIT_TOLERANCE = 1e-3
PUBLISHED_KEPT = 45
"""Published pelvis rotations kept (0.5 s at 90 Hz: more than the camera's latency)."""
SMOOTH_S = 0.03
"""Time constant of the exponential smoothing of the model's rotations: the camera input
changes in 30 Hz steps, which the bare output would show as jerks."""


@dataclass
class _CameraLegs:
    t_ns: int
    legs: np.ndarray       # (8, 4)
    conf: np.ndarray       # (8,)
    pelvis: np.ndarray     # (4,) the published pelvis at capture time (the legs are relative to it)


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


class LearnedLegs:
    def __init__(self, model_path, floor_y: float = 0.0, model: LowerBodyModel | None = None,
                 smooth_s: float = SMOOTH_S) -> None:
        """``model``: an already loaded model to share (the evaluation runs many motions)."""
        self.smooth_s = smooth_s
        self._prev: tuple[int, np.ndarray] | None = None   # (t_ns, smoothed output quaternions (9, 4))
        self._published: deque[tuple[int, np.ndarray]] = deque(maxlen=PUBLISHED_KEPT)
        self.model: LowerBodyModel | None = model
        self.error: str | None = None
        try:
            if self.model is None:
                self.model = LowerBodyModel(model_path, threads=1)
        except LowerBodyModelError as e:
            self.error = str(e)
            log.warning("learned lower body unavailable, using the camera filter + stance (DEGRADED): %s", e)
        self.history = F.DeviceHistory(floor_y=floor_y)
        self._cam: _CameraLegs | None = None
        self.ignored = 0
        """Camera estimates dropped as invalid (NaN/inf, non-unit, confidence out of range)."""

    @property
    def degraded(self) -> bool:
        return self.model is None

    def observe(self, t_ns: int, legs: np.ndarray | None, conf: np.ndarray, flags: int) -> None:
        """One camera legs estimate (as ``LowerBodyFuser.push_legs`` receives it)."""
        if legs is None or not flags & _PERSON:
            return                              # no person: the held estimate ages out
        if not valid_camera_legs(legs, conf):
            self.ignored += 1
            return
        pelvis = self._pelvis_at(int(t_ns))
        if pelvis is None:
            return                              # nothing published yet: unknown reference
        self._cam = _CameraLegs(int(t_ns), np.array(legs, np.float64), np.array(conf, np.float64), pelvis)

    def _pelvis_at(self, t_ns: int) -> np.ndarray | None:
        """The pelvis published nearest ``t_ns`` (the legs stage solved against it)."""
        if not self._published:
            return None
        return min(self._published, key=lambda e: abs(e[0] - t_ns))[1]

    def snapshot(self) -> tuple:
        return self.history.snapshot(), self._cam, self.ignored, self._prev, list(self._published)

    def restore(self, s: tuple) -> None:
        h, self._cam, self.ignored, self._prev, pub = s
        self.history.restore(h)
        self._published = deque(pub, maxlen=PUBLISHED_KEPT)

    def inputs(self, t_ns: int, root: np.ndarray, local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(model input row (1, N_INPUTS), headset rotation) for the sample at ``t_ns``."""
        gpos, grot = fk.forward_kinematics(root, local, joints=(_HEAD, _LW, _RW, _S3))
        hp, hr = rig.attach(gpos[_HEAD], grot[_HEAD], rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT)
        ctrl = np.stack([rig.attach(gpos[w], grot[w], rig.WRIST_TO_CONTROLLER_POS[s],
                                    rig.WRIST_TO_CONTROLLER_ROT[s])[0] for w, s in ((_LW, "left"), (_RW, "right"))])
        dev = self.history.push(t_ns, hp, hr, ctrl)
        c = self._cam
        if c is None or t_ns < c.t_ns:
            cam = F.camera_features(None, None, None)
        else:
            cam = F.camera_features(c.legs, c.conf, (t_ns - c.t_ns) * 1e-9, c.pelvis, hr)
        return np.concatenate((dev, F.torso_features(grot[_S3], hr), cam), axis=1), hr

    def step(self, t_ns: int, root: np.ndarray, local: np.ndarray) -> F.Decoded | None:
        """Pelvis (world) and leg rotations for this sample, or None without a model."""
        if self.model is None:
            return None
        x, hr = self.inputs(t_ns, root, local)
        y = self.model.run(x)[0].astype(np.float64)
        if not np.isfinite(y).all():
            return None
        q = y[:4 * F.N_QUATS].reshape(F.N_QUATS, 4)
        if self._prev is not None and self.smooth_s > 0 and 0 < t_ns - self._prev[0] < 0.25e9:
            a = 1.0 - np.exp(-(t_ns - self._prev[0]) * 1e-9 / self.smooth_s)
            p = self._prev[1]
            q = quat.normalize(p + a * (np.where(np.sum(p * q, -1, keepdims=True) < 0, -q, q) - p))
        self._prev = (int(t_ns), q)
        y[:4 * F.N_QUATS] = q.ravel()
        return F.decode(y, hr)


    def attach(self, d: F.Decoded, camera_pelvis: tuple[float, float, float, float] | None, t_ns: int
               ) -> tuple[tuple[float, float, float, float], np.ndarray]:
        """(published pelvis, leg rotations (8, 4)) of the sample at ``t_ns``: the pelvis
        the camera placed (``fusion.pelvis``) when there is one, with the hips turned so
        the thighs stay where the model put them; else the model's pelvis.  Remembers it:
        camera legs captured then are relative to it."""
        legs = d.legs
        if camera_pelvis is None:
            pelvis = (float(d.pelvis[0]), float(d.pelvis[1]), float(d.pelvis[2]), float(d.pelvis[3]))
        else:
            pelvis = camera_pelvis
            legs = legs.copy()
            rel = quat.mul(quat.conj(np.asarray(camera_pelvis, np.float64)), d.pelvis)
            legs[:2] = quat.mul(rel, legs[:2])     # smpl.LOWER_BODY starts with both hips
        self._published.append((int(t_ns), np.array(pelvis, np.float64)))
        return pelvis, legs


def from_config(cfg, floor_y: float) -> LearnedLegs | None:
    """``[lower_body]``: None when disabled (today's path, not degraded)."""
    if not cfg.enabled:
        return None
    from ..upper_body.paths import model_path
    return LearnedLegs(model_path(cfg.model), floor_y)
