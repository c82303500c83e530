"""Where the webcam looks from, learned online from the upper body — and where the
user's hips are.

The headset and controllers put the upper body in the tracking universe exactly
(wrists on the controllers, shoulders and elbows from the learned IK); BlazePose sees
the same shoulders, elbows and wrists in its own hip-centred, camera-aligned frame.
Each frame adds their centred cross-covariance to a running sum (exponential
forgetting); the rotation solving Wahba's problem on that sum (Kabsch / Umeyama, with
the landmarks' scale) is ``camera -> world``.  Frames that misfit it tell a bystander
(no rotation fits them) from a moved camera (a new one does), see ``CameraExtrinsics``.
Only upper-body points are used so the estimate does not lean on the pelvis, which is what
it is then used to find:

* ``pelvis_in_camera``: the published pelvis seen from the camera (the legs are solved
  relative to it);
* ``mid_hip_world``: the hip centre in the universe, from this frame's landmarks and
  the known upper body (the landmarks' origin is the hip centre) — the fusion stage
  hangs the pelvis there instead of guessing it from the chest (legs.md: 25 mm vs
  65 mm mean error on the CMU test subjects).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..core import quat, smpl
from . import landmarks as lm

UPPER_LANDMARKS = np.array([lm.LEFT_SHOULDER, lm.RIGHT_SHOULDER, lm.LEFT_ELBOW, lm.RIGHT_ELBOW,
                            lm.LEFT_WRIST, lm.RIGHT_WRIST])
UPPER_JOINTS = np.array([smpl.J[n] for n in ("left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
                                             "left_wrist", "right_wrist")])
_HIPS = [lm.LEFT_HIP, lm.RIGHT_HIP]
MAX_RESIDUAL = 0.15  # m, RMS misfit of a frame's upper body at which its hip centre counts for nothing
FREE_MISFIT = 0.07   # m, RMS upper-body misfit landmark noise alone gives: full trust up to here
MISFIT_SMOOTHING = 0.15  # per frame: a single bad detection does not reject a view, ~10 do
SHORT_HALF_LIFE = 15.0   # frames: the recent-frames fit a moved camera re-converges on
BAD_MISFIT = 0.10        # m: a frame misfitting the learnt fit more does not teach it
MOVED_FRAMES = 15        # frames the recent fit must beat the learnt one before it replaces it
MOVED_RATIO = 0.6        # ... by this factor (RMS of the recent fit / smoothed misfit)


def _weights(vis: np.ndarray) -> np.ndarray:
    v = np.where(np.isfinite(vis), np.clip(vis, 0.0, 1.0), 0.0)
    return v[..., UPPER_LANDMARKS] ** 2


def _moments(landmarks: ArrayLike, joints: ArrayLike, vis: ArrayLike):
    """Per frame: weight sum, weighted centroids (camera, world), centred cross-covariance
    (3x3, camera x world) and the camera points' weighted variance."""
    a = np.asarray(landmarks, float)[..., UPPER_LANDMARKS, :]
    b = np.asarray(joints, float)[..., UPPER_JOINTS, :]
    w = _weights(np.asarray(vis, float))
    ok = np.isfinite(a).all(-1) & np.isfinite(b).all(-1)
    w = np.where(ok, w, 0.0)
    a, b = np.where(ok[..., None], a, 0.0), np.where(ok[..., None], b, 0.0)
    ws = w.sum(-1)
    wn = w / np.maximum(ws, 1e-12)[..., None]
    ca = np.einsum("...k,...ki->...i", wn, a)
    cb = np.einsum("...k,...ki->...i", wn, b)
    da, db = a - ca[..., None, :], b - cb[..., None, :]
    h = np.einsum("...k,...ki,...kj->...ij", w, da, db)
    var = np.einsum("...k,...ki,...ki->...", w, da, da)
    return ws, ca, cb, h, var


def _world_variance(landmarks: ArrayLike, joints: ArrayLike, vis: ArrayLike) -> float:
    """Weighted variance (sum, not mean) of one frame's upper-body joints about their
    centroid, over the pairs ``_moments`` uses."""
    a = np.asarray(landmarks, float)[UPPER_LANDMARKS]
    b = np.asarray(joints, float)[UPPER_JOINTS]
    w = _weights(np.asarray(vis, float))
    w = np.where(np.isfinite(a).all(-1) & np.isfinite(b).all(-1), w, 0.0)
    ws = w.sum()
    if ws <= 0:
        return 0.0
    b = np.where(w[:, None] > 0, b, 0.0)
    db = b - (w @ b) / ws
    return float(np.sum(w * np.sum(db * db, axis=-1)))


def _solve(h: np.ndarray, var: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wahba / Umeyama: rotation matrix R (camera -> world) and scale s maximising
    trace(R^T H^T)... i.e. world ≈ s R camera for centred points."""
    u, sv, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("...ij,...jk->...ik", u, vt)))
    d = np.where(d == 0, 1.0, d)
    dm = np.zeros(h.shape)
    dm[..., 0, 0] = 1.0
    dm[..., 1, 1] = 1.0
    dm[..., 2, 2] = d
    r = np.einsum("...ji,...jk,...lk->...il", vt, dm, u)      # V D U^T
    s = (sv[..., 0] + sv[..., 1] + d * sv[..., 2]) / np.maximum(var, 1e-12)
    return r, s


class _Sums:
    """Exponentially forgotten moments of the upper-body pairs: enough for the Umeyama
    fit and for that fit's own residual."""

    def __init__(self, half_life_frames: float) -> None:
        self.decay = 0.5 ** (1.0 / max(1.0, half_life_frames))
        self.h = np.zeros((3, 3))
        self.var_a = 0.0      # sum of w |a - ca|^2 (camera points)
        self.var_b = 0.0      # sum of w |b - cb|^2 (world points)
        self.ws = 0.0         # sum of the weights
        self.frames = 0.0     # well-seen frames (weight / points)

    def add(self, ws: float, h: np.ndarray, var_a: float, var_b: float) -> None:
        d = self.decay
        self.h = d * self.h + h
        self.var_a, self.var_b = d * self.var_a + var_a, d * self.var_b + var_b
        self.ws = d * self.ws + ws
        self.frames = d * self.frames + ws / len(UPPER_LANDMARKS)

    def copy_from(self, other: _Sums) -> None:
        self.h, self.var_a, self.var_b = other.h.copy(), other.var_a, other.var_b
        self.ws, self.frames = other.ws, other.frames

    def rms(self) -> float:
        """RMS residual (m) of the best fit over the frames summed: how well one rotation
        and scale explain all of them."""
        if self.ws <= 0:
            return float("inf")
        r, s = _solve(self.h, np.asarray(self.var_a))
        res = float(s) ** 2 * self.var_a + self.var_b - 2.0 * float(s) * float(np.trace(r @ self.h))
        return float(np.sqrt(max(res, 0.0) / self.ws))


class CameraExtrinsics:
    """Usage per frame (legs stage), with the published body at the frame's capture time::

        ext.update(landmarks.world, joint_positions, landmarks.visibility)
        if ext.converged:
            legs = solver.solve(world, vis, pelvis_camera=ext.pelvis_in_camera(pelvis_world))
            hip, conf = ext.mid_hip_world(world, joint_positions, vis)

    ``trust`` (0..1) says how well this camera's view fits the published upper body
    lately: a camera seeing someone else (a bystander) fits it badly whatever rotation
    is tried, and its legs are not the user's.  Frames that misfit the learnt rotation
    do not teach it; if they keep misfitting it while agreeing among themselves (the
    fit of the last ~``SHORT_HALF_LIFE`` frames alone is good), the camera was moved:
    that recent fit replaces the learnt one (``moves`` counts it) and trust returns.
    """

    def __init__(self, half_life_frames: float = 900.0, min_weight: float = 3.0) -> None:
        # min_weight: ~3 well-seen frames.  Six points a frame pin the rotation down fast,
        # and until then the legs would be solved relative to the noisy landmark pelvis —
        # worse than a young estimate (legs.md).
        self.min_weight = min_weight
        self._long = _Sums(half_life_frames)
        self._short = _Sums(SHORT_HALF_LIFE)
        self._r: np.ndarray | None = None
        self._s = 1.0
        self.misfit = 0.0            # smoothed RMS misfit (m) of recent frames against the learnt fit
        self._bad_run = 0            # consecutive frames the recent fit explained better than the learnt one
        self.moves = 0               # times a moved camera's recent fit replaced the learnt one

    def update(self, landmarks: ArrayLike, joints: ArrayLike, visibility: ArrayLike) -> None:
        """landmarks (33, 3) BlazePose world landmarks, joints (24, 3) SMPL joint positions
        in the universe, visibility (33,)."""
        ws, _, _, h, var = _moments(landmarks, joints, visibility)
        var_b = _world_variance(landmarks, joints, visibility)
        if not (np.isfinite(h).all() and np.isfinite(var) and np.isfinite(var_b)) or ws <= 0:
            return
        ws, var, var_b = float(ws), float(var), float(var_b)
        self._short.add(ws, h, var, var_b)
        if not self.converged:
            self._long.add(ws, h, var, var_b)
            self._r = None
            return
        res = self.frame_misfit(landmarks, joints, visibility)
        if res is None:
            return
        self.misfit += MISFIT_SMOOTHING * (res - self.misfit)
        if res <= BAD_MISFIT:          # a frame that fits teaches the rotation
            self._long.add(ws, h, var, var_b)
            self._r = None
        recent = self._short.rms()
        moved = self.misfit > FREE_MISFIT and recent < min(FREE_MISFIT, MOVED_RATIO * self.misfit)
        self._bad_run = self._bad_run + 1 if moved else 0
        if self._bad_run >= MOVED_FRAMES:
            # the recent frames agree on another rotation: the camera moved
            self._long.copy_from(self._short)
            self._r = None
            self._bad_run = 0
            self.moves += 1          # trust comes back as the next frames fit

    @property
    def trust(self) -> float:
        """1 while recent frames fit the learnt rotation as landmark noise allows, falling
        to 0 at ``MAX_RESIDUAL`` RMS misfit; 1 before there is anything to compare."""
        if not self.converged:
            return 1.0
        return float(np.clip(1.0 - (self.misfit - FREE_MISFIT) / (MAX_RESIDUAL - FREE_MISFIT), 0.0, 1.0))

    def frame_misfit(self, landmarks: ArrayLike, joints: ArrayLike, visibility: ArrayLike) -> float | None:
        """RMS misfit (m) of one frame's upper body (each side centred) against the learnt
        rotation and scale; None before any fit or without seen points."""
        f = self._fit()
        if f is None:
            return None
        r, s = f
        a = np.asarray(landmarks, float)[UPPER_LANDMARKS]
        b = np.asarray(joints, float)[UPPER_JOINTS]
        w = np.where(np.isfinite(a).all(-1) & np.isfinite(b).all(-1), _weights(np.asarray(visibility, float)), 0.0)
        ws = w.sum()
        if ws <= 0:
            return None
        a, b = np.where(w[:, None] > 0, a, 0.0), np.where(w[:, None] > 0, b, 0.0)
        da = a - (w @ a) / ws
        db = b - (w @ b) / ws
        res = float(np.sqrt(np.sum(w * np.sum((s * (da @ r.T) - db) ** 2, axis=-1)) / ws))
        return res if np.isfinite(res) else None

    @property
    def converged(self) -> bool:
        return self._long.frames >= self.min_weight

    def _fit(self) -> tuple[np.ndarray, float] | None:
        if self._long.frames <= 0.0:
            return None
        if self._r is None:
            self._r, s = _solve(self._long.h, np.asarray(self._long.var_a))
            self._s = float(s)
        return self._r, self._s

    @property
    def camera_to_world(self) -> np.ndarray | None:
        """Unit quaternion (x, y, z, w) taking camera axes to world, or None before any sample."""
        f = self._fit()
        return None if f is None else quat.canonical(quat.from_matrix(f[0]))

    @property
    def scale(self) -> float:
        """World metres per landmark metre (BlazePose guesses the user's size)."""
        f = self._fit()
        return 1.0 if f is None else f[1]

    def pelvis_in_camera(self, pelvis_world: ArrayLike) -> np.ndarray | None:
        r = self.camera_to_world
        return None if r is None else quat.mul(quat.conj(r), np.asarray(pelvis_world, float))

    def mid_hip_world(self, landmarks: ArrayLike, joints: ArrayLike, visibility: ArrayLike
                      ) -> tuple[np.ndarray, float] | None:
        """(hip centre in the universe, confidence) from one frame, or None.  The
        confidence falls with the frame's fit residual: landmarks that do not match the
        published upper body (another person, a bad detection, a camera that moved) do
        not place the pelvis."""
        f = self._fit()
        if f is None or not self.converged:
            return None
        ws, ca, cb, _, _ = _moments(landmarks, joints, visibility)
        if ws <= 0:
            return None
        r, s = f
        hip = cb - s * (r @ ca)
        a = np.asarray(landmarks, float)[UPPER_LANDMARKS]
        b = np.asarray(joints, float)[UPPER_JOINTS]
        w = _weights(np.asarray(visibility, float))
        res = np.sqrt(np.nansum(w * np.sum((s * (a @ r.T) + hip - b) ** 2, axis=-1)) / ws)
        v = np.asarray(visibility, float)
        v = np.where(np.isfinite(v), np.clip(v, 0.0, 1.0), 0.0)
        # the hips must be seen; the upper points are weighted already (a hand out of frame
        # costs little), so their mean counts
        conf = float(min(v[_HIPS].min(), v[UPPER_LANDMARKS].mean())) * float(np.clip(1.0 - res / MAX_RESIDUAL, 0, 1))
        return (hip, conf) if np.isfinite(hip).all() and np.isfinite(conf) else None


def batch_causal(landmarks: np.ndarray, joints: np.ndarray, visibility: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offline evaluation of a sequence (no forgetting): for each frame t, from frames
    0..t, (camera->world quaternion (T, 4), scale (T,), hip centre in the world (T, 3))."""
    ws, ca, cb, h, var = _moments(landmarks, joints, visibility)
    r, s = _solve(np.cumsum(h, axis=0) + 1e-12 * np.eye(3), np.cumsum(var))
    hip = cb - s[:, None] * np.einsum("tij,tj->ti", r, ca)
    return quat.canonical(quat.from_matrix(r)), s, hip
