"""`virtooair train legs`: the learned lower body (``virtooair.learned_legs``) on CMU mocap.

Data: the CMU training subjects at 90 Hz (the fusion rate), devices from the body pose
(``dataset.virtual_vive``), camera legs made with the eval's camera protocol
(``evaluation.legs``): a random webcam per 10 s, synthetic landmarks with the landmark
noise model (``camera_legs.synthetic``), solved by the legs solver relative to the pelvis
through causally learned extrinsics, delivered 35–60 ms after capture (so the newest is
35–93 ms old at a 30 fps camera), 10 % of camera frames dropped, ankles and feet out of
frame where the camera does not see them, whole seconds without a camera, and a share
of the samples with the camera masked entirely (the camera-lost legs).  Validation =
whole training subjects held out (``dataset.validation_subjects``).

Loss: geodesic angle of the pelvis (heading frame) and the eight leg rotations
(``losses.geodesic``), plus the squared root-height error, plus the binary cross-entropy of
the contact head against the truth's planted feet (``contact_labels``), and for
``residual256pos`` and the recurrent ``gru256pos``/``gru256lost*`` the mean distance of the leg
joints from the truth's through forward kinematics (``leg_positions``); trained on JAX
(``training.fit``).  Shipped since round 11: ``gru256lostw`` (``learned_legs_gru``: the window's
inputs and a GRU state, the camera lost in stretches, ``Protocol.masked_stretch_s``).
"""
from __future__ import annotations

import hashlib
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import onnx
from onnx import helper, numpy_helper

from ..camera_legs import extrinsics, solver
from ..camera_legs import synthetic as syn
from ..core import quat, smpl
from ..evaluation.legs_metrics import FEET
from ..learned_legs import features as F
from ..mocap.loader import DEFAULT_IMPORT, ImportOptions
from . import dataset, export, fit, models
from .jaxenv import jax, jnp
from .losses import bce_with_logits, geodesic, position_error, quat_rotate
from .mlp import MLP
from .split import SplitFile

log = logging.getLogger(__name__)
FPS = 90.0
CAMERA_FPS = 30.0
CAMERA_WINDOW_S = 10.0
HEIGHT_WEIGHT = 10.0
CONTACT_WEIGHT = 0.2
"""Weight of the contact cross-entropy (nats) beside the mean angle (rad, ~0.2 at the end)."""
POSITION_WEIGHT = 20.0
"""Weight of the position loss (m: ~0.05 at the end of training) of ``residual256pos``: 5–100 all beat the
angle alone on the validation people's user score, 20 best with the camera (models/lower_body.md)."""
CONTACT_HEIGHT_M = 0.05
CONTACT_SPEED_MS = 0.25
CONTACT_SMOOTH_FRAMES = 5
"""The contact labels: the toe within ``CONTACT_HEIGHT_M`` of its lowest height in the motion and
its horizontal speed, over a centred ``CONTACT_SMOOTH_FRAMES``-frame mean of its position, below
``CONTACT_SPEED_MS``.  The skating metric's own test (``legs_metrics.planted``: 10 cm/s frame to
frame) flickers on mocap noise — on walks its label flips every third frame (0.3 flips a
frame) — which no causal model can predict; this one holds through a stance phase and covers the
metric's planted frames."""
ORT_TOLERANCE = 1e-4
_UP = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class Protocol:
    """The camera protocol of the training data (see the module docstring)."""
    latency_s: tuple[float, float] = (0.035, 0.060)
    drop: float = 0.10               # share of camera frames lost
    gap_per_s: float = 0.15          # chance that a whole second has no camera
    masked: float = 0.25             # share of samples with the camera masked entirely
    # > 0: the camera is masked in whole stretches (each 1 s to this long, masked with the chance
    # ``masked``) instead of sample by sample.  A window MLP sees one sample at a time, so a
    # masked sample is a lost camera to it; a recurrent model's state would still hold the
    # camera of a sample ago and never learn to run for seconds without one (models/lower_body.md,
    # round 11).
    masked_stretch_s: float = 0.0
    pelvis_noise_deg: float = 8.0    # error of the published pelvis the legs are solved against ...
    pelvis_lookup_deg: float = 2.0   # ... and of the one the fusion puts back (``features.camera_features``)
    noise: syn.NoiseModel = syn.NoiseModel()


@dataclass
class Samples:
    x: np.ndarray            # (N, N_INPUTS) float32
    q: np.ndarray            # (N, 9, 4) pelvis (heading frame) + leg local rotations
    h: np.ndarray            # (N,) root height relative to the headset
    c: np.ndarray            # (N, 2) float32 contact labels (left, right foot planted)
    subject: np.ndarray      # (N,)

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def subset(self, m: np.ndarray) -> Samples:
        return Samples(self.x[m], self.q[m], self.h[m], self.c[m], self.subject[m])

    @staticmethod
    def concat(parts: list[Samples]) -> Samples:
        return Samples(*(np.concatenate([getattr(p, k) for p in parts]) for k in ("x", "q", "h", "c", "subject")))


def load_data(data_dirs: list[Path], cache_dir: Path = Path(".cache/ik"),
              options: ImportOptions = DEFAULT_IMPORT) -> dataset.IKData:
    """The mocap folders at ``FPS`` with one random yaw per motion (``dataset.YAWS``): the
    device window and the contact labels look at a motion's frames over time."""
    return dataset.load_many(list(data_dirs), cache_dir, fps=FPS, options=options, yaw_per="motion")


def contact_labels(gpos: np.ndarray, fps: float = FPS) -> np.ndarray:
    """(T, 2) float32 contact labels of the left and right foot of one motion's global joint
    positions (T, 24, 3) (see ``CONTACT_SPEED_MS``)."""
    f = gpos[:, FEET]
    low = f[:, :, 1].min(axis=0)
    k = CONTACT_SMOOTH_FRAMES
    xz = f[:, :, [0, 2]]
    if len(f) >= k:
        pad = np.concatenate((np.repeat(xz[:1], k // 2, 0), xz, np.repeat(xz[-1:], k // 2, 0)))
        c = np.cumsum(np.concatenate((np.zeros((1,) + xz.shape[1:]), pad)), axis=0)
        xz = (c[k:] - c[:-k]) / k
    v = np.zeros(f.shape[:2])
    if len(f) > 1:
        v[1:] = np.linalg.norm(np.diff(xz, axis=0), axis=-1) * fps
        v[0] = v[1]
    return ((f[:, :, 1] - low < CONTACT_HEIGHT_M) & (v < CONTACT_SPEED_MS)).astype(np.float32)


def floor_of(gpos: np.ndarray) -> float:
    """The motion's floor height (as ``evaluation.legs`` finds it)."""
    from ..fusion.grounding import ANKLE_REST_HEIGHT
    low = np.minimum(gpos[:, smpl.J["left_ankle"], 1], gpos[:, smpl.J["right_ankle"], 1])
    return float(np.percentile(low, 5) - ANKLE_REST_HEIGHT)


def _small_rotations(rng: np.random.Generator, n: int, sigma_deg: float) -> np.ndarray:
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    return quat.from_axis_angle(axis, np.deg2rad(rng.normal(0.0, sigma_deg, n)))


def camera_track(root: np.ndarray, local: np.ndarray, gpos: np.ndarray, grot: np.ndarray,
                 rng: np.random.Generator, proto: Protocol, fps: float = FPS
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Camera legs of one motion: (capture frame (C,), arrival time (C,) s, leg local
    rotations (C, 8, 4), confidences (C, 8), the world pelvis they are relative to as the
    fusion knows it (C, 4)) of the camera frames that reach the fusion."""
    pts, _, _ = syn.body_points(root, local)
    step = max(1, int(round(fps / CAMERA_FPS)))
    win = max(step, int(round(CAMERA_WINDOW_S * fps)))
    frames, arrive, legs, conf, known = [], [], [], [], []
    for s in range(0, len(root), win):
        cams = np.arange(s, min(len(root), s + win), step)
        fwd = quat.rotate(grot[s, 0], np.array([0.0, 0.0, 1.0]))
        cam = syn.random_camera(rng, gpos[s, 0], facing_yaw=float(np.arctan2(fwd[0], fwd[2])))
        world, vis = syn.observe(pts[cams], cam, rng, proto.noise)
        c = cam.to_camera(gpos[cams, 0])
        uv = cam.project(gpos[cams, 0])
        in_view = (c[:, 2] > 0.5) & (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) \
            & (uv[:, 1] < cam.height)
        r_cw, _, _ = extrinsics.batch_causal(world, gpos[cams], vis)
        pelvis = quat.mul(grot[cams, 0], _small_rotations(rng, len(cams), proto.pelvis_noise_deg))
        sol = solver.solve(world, vis, pelvis_camera=quat.mul(quat.conj(r_cw), pelvis))
        keep = in_view & (sol.confidence.min(axis=-1) > 0.0) & (rng.random(len(cams)) >= proto.drop)
        lat = rng.uniform(*proto.latency_s) + rng.uniform(0.0, 0.008, len(cams))
        frames.append(cams[keep])
        arrive.append(cams[keep] / fps + lat[keep])
        legs.append(sol.local[keep])
        conf.append(sol.confidence[keep])
        known.append(quat.mul(pelvis, _small_rotations(rng, len(cams), proto.pelvis_lookup_deg))[keep])
    frames_a = np.concatenate(frames)
    arrive_a = np.concatenate(arrive)
    # whole seconds without a camera
    sec = (frames_a / fps).astype(int)
    gone = rng.random(int(len(root) / fps) + 1) < proto.gap_per_s
    ok = ~gone[sec]
    order = np.argsort(arrive_a[ok], kind="stable")
    return (frames_a[ok][order], arrive_a[ok][order], np.concatenate(legs)[ok][order],
            np.concatenate(conf)[ok][order], np.concatenate(known)[ok][order])


def masked_stretches(n: int, dt: float, proto: Protocol, rng: np.random.Generator) -> np.ndarray:
    """(n,) bool: the samples (``dt`` s apart) with the camera masked, in consecutive stretches of
    1 s to ``proto.masked_stretch_s`` (uniform), each masked with the chance ``proto.masked``."""
    out = np.zeros(n, bool)
    i = 0
    while i < n:
        k = max(1, int(round(rng.uniform(1.0, max(1.0, proto.masked_stretch_s)) / dt)))
        if rng.random() < proto.masked:
            out[i:i + k] = True
        i += k
    return out


def motion_samples(root: np.ndarray, local: np.ndarray, rng: np.random.Generator, proto: Protocol,
                   every: int = 2, fps: float = FPS) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(inputs, quaternion targets, height targets, contact labels) of every ``every``-th sample of
    one motion."""
    sig = dataset.virtual_vive(root, local)
    floor = floor_of(sig.gpos)
    n = len(root)
    idx = np.arange(int(rng.integers(every)), n, every)
    dev = F.device_window(sig.hmd_pos, sig.hmd_rot, sig.ctrl_pos, floor, F.window_frames(n, fps)[idx], idx)
    frames, arrive, legs, conf, known = camera_track(root, local, sig.gpos, sig.grot, rng, proto, fps)
    t = idx / fps
    k = np.searchsorted(arrive, t, side="right") - 1
    has = k >= 0
    kk = np.clip(k, 0, None)
    age = np.where(has, t - frames[kk] / fps if len(frames) else np.nan, np.nan)
    lost = (masked_stretches(len(idx), every / fps, proto, rng) if proto.masked_stretch_s > 0
            else rng.random(len(idx)) < proto.masked)
    age = np.where(lost, np.nan, age)
    if len(frames):
        cam = F.camera_features(legs[kk], conf[kk], age, known[kk], sig.hmd_rot[idx])
    else:
        cam = np.repeat(F.camera_features(None, None, None), len(idx), axis=0)   # no camera frame at all
    q, h = F.targets(sig.grot[idx, 0], local[idx][:, list(smpl.LOWER_BODY)], root[idx, 1],
                     sig.hmd_pos[idx], sig.hmd_rot[idx])
    torso = F.torso_features(sig.grot[idx, smpl.J["spine3"]], sig.hmd_rot[idx])
    contact = contact_labels(sig.gpos, fps)[idx]
    return np.concatenate((dev, torso, cam), axis=1), q, h, contact


def time_warp(data: dataset.IKData, speed: float) -> dataset.IKData:
    """Every motion of ``data`` replayed ``speed`` times as fast (same frame rate): the
    root interpolated linearly, the rotations by normalised lerp between neighbours."""
    parts = []
    for m in np.unique(data.motion):
        idx = np.flatnonzero(data.motion == m)
        u = np.arange(0.0, len(idx) - 1, speed)
        if len(u) < 2:
            continue
        i0 = np.floor(u).astype(np.int64)
        i1 = np.minimum(i0 + 1, len(idx) - 1)
        f = (u - i0)[:, None]
        root = data.root[idx][i0] * (1 - f) + data.root[idx][i1] * f
        a, b = data.local[idx][i0], data.local[idx][i1]
        b = np.where((np.sum(a * b, axis=-1) < 0)[..., None], -b, b)
        local = quat.normalize(a * (1 - f[:, :, None]) + b * f[:, :, None])
        sel = idx[np.zeros(len(u), np.int64)]
        parts.append(dataset.IKData(data.subject[sel], data.motion[sel], root, local, data.motion_ids, data.meta))
    out = parts[0]
    for p in parts[1:]:
        out = out.concat(p)
    return out


def build_samples(data: dataset.IKData, seed: int, proto: Protocol = Protocol(), passes: int = 1,
                  every: int = 2) -> Samples:
    """Samples of every motion in ``data`` (90 Hz), ``passes`` camera draws each."""
    parts = []
    for p in range(passes):
        for m in np.unique(data.motion):
            sel = data.motion == m
            rng = np.random.default_rng([seed, p, int(m)])
            x, q, h, c = motion_samples(data.root[sel], data.local[sel], rng, proto, every)
            parts.append(Samples(x, q, h, c, np.full(len(x), int(data.subject[sel][0]), np.int16)))
    return Samples.concat(parts)


# --- training ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Variant:
    name: str
    hidden: tuple[int, ...]
    epochs: int = 6
    lr: float = 2e-3
    batch: int = 256
    weight_decay: float = 0.05
    input_noise: float = 0.02       # std of Gaussian noise on the device inputs while training
    history: bool = True            # False: only the newest device frame (older frames zeroed)
    residual: bool = True           # outputs multiplied onto the camera's rotations (features.bases)
    # loss weights of pelvis, hips, knees, ankles, feet: a pelvis or hip error moves every
    # joint below it, the toe joint moves almost nothing
    weights: tuple[float, ...] = (2.0, 2.0, 2.0, 1.5, 1.5, 1.0, 1.0, 0.3, 0.3)
    speeds: tuple[float, ...] = ()  # time-warp augmentation: the fitted motions also replayed at these speeds
    contact_weight: float = CONTACT_WEIGHT  # weight of the contact head's cross-entropy
    recurrent: int = 0              # > 0: a GRU of this state size (``learned_legs_gru``), ``hidden`` its head
    position_weight: float = 0.0    # > 0: + this × the mean distance (m) of the hips, knees, ankles and toes
    #                                 from the pelvis (forward kinematics, ``leg_positions``) to the truth's
    masked_stretch_s: float = 0.0   # > 0: the camera masked in stretches up to this long (``Protocol``)
    members: int = 1                # > 1 (recurrent only): an ensemble, member k trained as this variant with
    #                                 seed + k (its own camera draws too), run side by side in one graph
    description: str = ""


VARIANTS: dict[str, Variant] = {
    "residual256": Variant("residual256", (256, 256),
                           description="residual on the camera: 216 → 256 → 256 → 39, legs = camera ⊗ output"),
    "direct256": Variant("direct256", (256, 256), residual=False,
                         description="direct: 216 → 256 → 256 → 39, the camera rotations only as inputs"),
    "residual128x3": Variant("residual128x3", (128, 128, 128),
                             description="residual, deeper and narrower: 216 → 128 → 128 → 128 → 39"),
    "nohistory": Variant("nohistory", (256, 256), history=False,
                         description="ablation: residual256 with only the newest device frame"),
    "gru256": Variant("gru256", (256,), epochs=16, batch=64, history=False, recurrent=256,
                      description="recurrent: 216 → GRU 256 → 256 → 39, residual, the state instead of the "
                                  "device window, one step per 90 Hz sample"),
    "gru256pos": Variant("gru256pos", (256,), epochs=16, batch=64, history=False, recurrent=256,
                         position_weight=POSITION_WEIGHT,
                         description="gru256 with residual256pos's position loss (not shipped: models/lower_body.md, "
                                     "round 8)"),
    "gru256lost": Variant("gru256lost", (256,), epochs=16, batch=64, history=False, recurrent=256,
                          position_weight=POSITION_WEIGHT, masked_stretch_s=10.0,
                          description="gru256pos with the camera masked in stretches of 1–10 s instead of "
                                      "sample by sample (round 11)"),
    "gru256lostw": Variant("gru256lostw", (256,), epochs=16, batch=64, history=True, recurrent=256,
                           position_weight=POSITION_WEIGHT, masked_stretch_s=10.0,
                           description="gru256lost with the device window (8 frames, 0.62 s) as inputs "
                                       "besides the state (round 11)"),
    "gru256lostwc": Variant("gru256lostwc", (256,), epochs=16, batch=64, history=True, recurrent=256,
                            position_weight=POSITION_WEIGHT, masked_stretch_s=10.0, contact_weight=1.0,
                            description="gru256lostw with 5 × the contact head's weight (1.0; round 12)"),
    "gru256lostw2": Variant("gru256lostw2", (256,), epochs=16, batch=64, history=True, recurrent=256,
                            position_weight=POSITION_WEIGHT, masked_stretch_s=10.0, members=2,
                            description="two gru256lostw, seeds s and s + 1, their mean in one graph (round 12)"),
    "residual256pos": Variant("residual256pos", (256, 256), position_weight=POSITION_WEIGHT,
                              description="residual256 with a position loss: + 20 × the mean distance (m) "
                                          "of the legs' joints from the truth's, through forward kinematics"),
    "residual256warp": Variant("residual256warp", (256, 256), speeds=(0.8, 1.25),
                               description="residual256 with time-warp augmentation: the fitted motions "
                                           "also at 0.8× and 1.25× speed"),
}


def residual_targets(s: Samples) -> np.ndarray:
    """Targets of a residual model: conj(base) ⊗ target, so base ⊗ output = target."""
    return quat.canonical(quat.mul(quat.conj(F.bases(s.x)), s.q))


def _targets(s: Samples, residual: bool) -> np.ndarray:
    return residual_targets(s) if residual else s.q


History = fit.History


def input_mask(variant: Variant) -> np.ndarray:
    m = np.ones(F.N_INPUTS, np.float32)
    if not variant.history:
        m[F.DEVICE_FEATURES:F.WINDOW * F.DEVICE_FEATURES] = 0.0
    return m


def _norm_weights(weights: tuple[float, ...] | None) -> np.ndarray:
    w = np.ones(F.N_QUATS, np.float32) if weights is None else np.asarray(weights, np.float32)
    return w / w.mean()


def _angles_height(params: list[dict], x: jax.Array, q: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(angles (N, 9) rad against the quaternion targets q, predicted heights (N,), contact
    logits (N, 2))."""
    out = models.mlp(params, x)
    nq = 4 * F.N_QUATS
    return geodesic(models.normalise_quats(out[:, :nq]), q), out[:, F.HEIGHT_COLUMN], out[:, F.CONTACT_COLUMN:]


_LEG_OFFSETS = np.asarray(smpl.DEFAULT_OFFSETS, np.float32)


def leg_positions(q: jax.Array) -> jax.Array:
    """(..., 8, 3) positions of both hips, knees, ankles and toes (``smpl.LOWER_BODY`` order)
    relative to the pelvis, in the heading frame, from the model's 9 rotations (..., 9, 4):
    the pelvis, the hips already in the heading frame, the knees, ankles and toes local to
    their parents (``features.targets``).  The default SMPL bone offsets: a loss on where
    the joints end up weighs each rotation by the lever it moves, as the mm metrics do."""
    off = jnp.asarray(_LEG_OFFSETS)
    out = []
    for side in range(2):
        g_hip = q[..., 1 + side, :]
        hip = quat_rotate(q[..., 0, :], jnp.broadcast_to(off[smpl.LOWER_BODY[side]], q.shape[:-2] + (3,)))
        knee = hip + quat_rotate(g_hip, jnp.broadcast_to(off[smpl.LOWER_BODY[2 + side]], hip.shape))
        g_knee = models.quat_mul(g_hip, q[..., 3 + side, :])
        ankle = knee + quat_rotate(g_knee, jnp.broadcast_to(off[smpl.LOWER_BODY[4 + side]], hip.shape))
        g_ankle = models.quat_mul(g_knee, q[..., 5 + side, :])
        toe = ankle + quat_rotate(g_ankle, jnp.broadcast_to(off[smpl.LOWER_BODY[6 + side]], hip.shape))
        out.append((hip, knee, ankle, toe))
    return jnp.stack([out[s][k] for k in range(4) for s in range(2)], axis=-2)


def _bases_jax(x: jax.Array) -> jax.Array:
    """``features.bases`` in JAX: (..., 9, 4) of inputs (..., N_INPUTS), the identity for the
    pelvis, then the camera's legs."""
    b = x[..., F.BASE_OFFSET:F.BASE_OFFSET + F.BASE_FEATURES].reshape(x.shape[:-1] + (F.N_LEG, 4))
    ident = jnp.broadcast_to(jnp.asarray([0.0, 0.0, 0.0, 1.0], jnp.float32), x.shape[:-1] + (1, 4))
    return jnp.concatenate((ident, b), axis=-2)


def absolute_rotations(pred: jax.Array, target: jax.Array, x: jax.Array,
                       residual: bool) -> tuple[jax.Array, jax.Array]:
    """(pred, target) (..., 9, 4) as the model's own rotations: a residual model's targets are
    ``conj(base) ⊗ truth``, so both go back to ``base ⊗ ...`` (``base`` from the inputs ``x``)."""
    if not residual:
        return pred, target
    base = _bases_jax(x)
    return models.quat_mul(base, pred), models.quat_mul(base, target)


def loss_fn(variant: Variant, mask: np.ndarray) -> fit.LossFn:
    """Weighted geodesic angle of the 9 rotations + ``HEIGHT_WEIGHT`` × squared height error
    (m²) + ``contact_weight`` × the contacts' cross-entropy (+ ``position_weight`` × the legs'
    mean joint distance, m, when the variant has one), on inputs with Gaussian noise of std
    ``input_noise`` on the device features.
    A residual model's targets are ``conj(base) ⊗ target`` (``residual_targets``): the
    angle is the same as that of ``base ⊗ output`` against the target, without the product."""
    w = _norm_weights(variant.weights)
    noise = np.zeros(F.N_INPUTS, np.float32)
    noise[:F.WINDOW * F.DEVICE_FEATURES] = variant.input_noise * mask[:F.WINDOW * F.DEVICE_FEATURES]
    mask_j = jnp.asarray(mask)

    def loss(params: list[dict], batch: fit.Batch, key: jax.Array) -> jax.Array:
        x = batch["x"] * mask_j
        if variant.input_noise > 0:
            x = x + noise * jax.random.normal(key, x.shape, jnp.float32)
        out = models.mlp(params, x)
        pred = models.normalise_quats(out[:, :4 * F.N_QUATS])
        d = out[:, F.HEIGHT_COLUMN] - batch["h"]
        total = (jnp.mean(geodesic(pred, batch["q"]) * w) + HEIGHT_WEIGHT * jnp.mean(d * d)
                 + variant.contact_weight * bce_with_logits(out[:, F.CONTACT_COLUMN:], batch["c"]))
        if variant.position_weight > 0:
            pa, ta = absolute_rotations(pred, batch["q"], batch["x"], variant.residual)
            total = total + variant.position_weight * position_error(leg_positions(pa), leg_positions(ta))
        return total
    return loss


_angles_height_jit = jax.jit(_angles_height)


def _params(net: MLP | list[dict]) -> list[dict]:
    return net.params() if isinstance(net, MLP) else net


def finish_outputs(out: jax.Array, xj: jax.Array, residual: bool) -> jax.Array:
    """What ``head_nodes`` computes, in JAX: raw outputs (..., N_OUTPUTS) of inputs xj (...,
    N_INPUTS) → quaternions normalised (for a residual model the legs multiplied onto the
    bases), height raw, contacts through the sigmoid."""
    nq = 4 * F.N_QUATS
    qn = models.normalise_quats(out[..., :nq])
    if residual:
        base = xj[..., F.BASE_OFFSET:F.BASE_OFFSET + F.BASE_FEATURES].reshape(xj.shape[:-1] + (F.N_LEG, 4))
        qn = jnp.concatenate((qn[..., :1, :], models.left_multiply(base, qn[..., 1:, :])), axis=-2)
    return jnp.concatenate((qn.reshape(qn.shape[:-2] + (nq,)), out[..., nq:F.CONTACT_COLUMN],
                            jax.nn.sigmoid(out[..., F.CONTACT_COLUMN:])), axis=-1)


def predict(net: MLP, x: np.ndarray) -> np.ndarray:
    """Outputs as the ONNX graph computes them (float32, by JAX; ``finish_outputs``)."""
    xj = jnp.asarray(np.asarray(x, np.float32))
    return np.asarray(finish_outputs(models.mlp(net.params(), xj), xj, bool(net.meta.get("residual"))))


def _angle_sums(net: MLP | list[dict], s: Samples, mask: np.ndarray, residual: bool, chunk: int = 16384
                ) -> tuple[np.ndarray, float]:
    """(per-output angle sums (9,) rad, |height error| sum (m)) over the samples."""
    params = _params(net)
    q = _targets(s, residual).astype(np.float32)
    ang = np.zeros(F.N_QUATS)
    herr = 0.0
    for i in range(0, len(s), chunk):
        a, h, _ = _angles_height_jit(params, jnp.asarray(s.x[i:i + chunk] * mask), jnp.asarray(q[i:i + chunk]))
        ang += np.asarray(a, np.float64).sum(axis=0)
        herr += float(np.abs(np.asarray(h, np.float64) - s.h[i:i + chunk]).sum())
    return ang, herr


def evaluate(net: MLP | list[dict], s: Samples, mask: np.ndarray, residual: bool) -> tuple[float, float]:
    """(mean angle of the 9 rotations (°), mean |height error| (mm))."""
    ang, herr = _angle_sums(net, s, mask, residual)
    return float(np.rad2deg(ang.sum() / (len(s) * F.N_QUATS))), 1e3 * herr / len(s)


def contact_scores(net: MLP, s: Samples, mask: np.ndarray, chunk: int = 16384) -> dict[str, float]:
    """How the contact head (probability ≥ 0.5 = planted) agrees with the labels: accuracy,
    recall (truly planted frames called planted), precision, and the share of planted labels."""
    params = _params(net)
    p = np.concatenate([np.asarray(jax.nn.sigmoid(models.mlp(params, jnp.asarray(s.x[i:i + chunk] * mask))
                                                  [:, F.CONTACT_COLUMN:])) for i in range(0, len(s), chunk)])
    return contact_agreement(p, s.c)


def contact_agreement(p: np.ndarray, labels: np.ndarray) -> dict[str, float]:
    """Contact probabilities p against labels (both (N, 2)): ``contact_scores``' numbers."""
    pred, true = p >= 0.5, labels >= 0.5
    tp = float((pred & true).sum())
    return {"accuracy": round(float((pred == true).mean()), 4), "recall": round(tp / max(1.0, float(true.sum())), 4),
            "precision": round(tp / max(1.0, float(pred.sum())), 4), "planted_share": round(float(true.mean()), 4)}


def per_output_deg(net: MLP, s: Samples, mask: np.ndarray, residual: bool) -> dict[str, float]:
    """Mean angle (°) of each output rotation: pelvis, then ``smpl.LOWER_BODY``."""
    ang, _ = _angle_sums(net, s, mask, residual)
    names = ["pelvis"] + [smpl.JOINT_NAMES[j] for j in smpl.LOWER_BODY]
    return {n: round(float(v), 2) for n, v in zip(names, np.rad2deg(ang / len(s)), strict=True)}


def train(variant: Variant, fit_s: Samples, val: Samples, seed: int = 0, epochs: int | None = None,
          progress: bool = True, checkpoint: Path | None = None, resume: bool = False) -> tuple[MLP, History]:
    """AdamW with a cosine learning rate (``training.fit``); the weights of the best validation epoch."""
    mask = input_mask(variant)
    cfg = fit.FitConfig(epochs or variant.epochs, variant.lr, variant.batch, variant.weight_decay, seed)
    params = models.mlp_init(jax.random.PRNGKey(seed), (F.N_INPUTS, *variant.hidden, F.N_OUTPUTS),
                             quat_outputs=F.N_QUATS)
    data = {"x": np.asarray(fit_s.x, np.float32), "q": _targets(fit_s, variant.residual).astype(np.float32),
            "h": np.asarray(fit_s.h, np.float32), "c": np.asarray(fit_s.c, np.float32)}
    heights: list[float] = []

    def validate(p: list[dict]) -> float:
        va, vh = evaluate(p, val, mask, variant.residual)
        heights.append(vh)
        return va

    best, hist = fit.fit(variant.name, params, loss_fn(variant, mask), data, cfg, validate,
                         checkpoint=checkpoint, resume=resume, progress=progress)
    hist.extra["val_height_mm"] = heights
    net = MLP.from_params(best)
    # the older device frames a variant does not use are cut from its first layer
    net.W[0] = net.W[0] * mask[:, None]
    net.meta.update(variant=variant.name, hidden=list(variant.hidden), best_epoch=hist.best_epoch,
                    residual=variant.residual, val_deg=hist.best_val_deg, seed=seed)
    return net, hist


GRAPH_NAME = "virtooair_lower_body"


# --- export -----------------------------------------------------------------------------------

def head_nodes(raw: str, output: str, residual: bool) -> tuple[list, list]:
    """Nodes from a network's raw outputs ``raw`` (N, N_OUTPUTS) to ``output``: 9 unit quaternions
    (x, y, z, w; for a residual model the legs multiplied onto the camera's bases in the graph),
    the height, the two contact probabilities (sigmoid)."""
    nq = 4 * F.N_QUATS
    inits = [numpy_helper.from_array(np.array([0], np.int64), "s0"),
             numpy_helper.from_array(np.array([nq], np.int64), "s1"),
             numpy_helper.from_array(np.array([F.CONTACT_COLUMN], np.int64), "s2"),
             numpy_helper.from_array(np.array([F.N_OUTPUTS], np.int64), "s3"),
             numpy_helper.from_array(np.array([1], np.int64), "axis1"),
             numpy_helper.from_array(np.array([-1, F.N_QUATS, 4], np.int64), "shape_q"),
             numpy_helper.from_array(np.array([-1, nq], np.int64), "shape_flat"),
             numpy_helper.from_array(np.array([-1], np.int64), "axis_last"),
             numpy_helper.from_array(np.array(1e-9, np.float32), "eps")]
    nodes = [
        helper.make_node("Slice", [raw, "s0", "s1", "axis1"], ["qraw"]),
        helper.make_node("Slice", [raw, "s1", "s2", "axis1"], ["height"]),
        helper.make_node("Slice", [raw, "s2", "s3", "axis1"], ["contact_logits"]),
        helper.make_node("Sigmoid", ["contact_logits"], ["contact"]),
        helper.make_node("Reshape", ["qraw", "shape_q"], ["q"]),
        helper.make_node("Mul", ["q", "q"], ["q2"]),
        helper.make_node("ReduceSum", ["q2", "axis_last"], ["n2"], keepdims=1),
        helper.make_node("Sqrt", ["n2"], ["qnorm"]),
        helper.make_node("Max", ["qnorm", "eps"], ["nsafe"]),
        helper.make_node("Div", ["q", "nsafe"], ["qn"]),
    ]
    if residual:
        # legs = base ⊗ output: (base @ C) reshaped to each base's 4 × 4 left-product matrix
        inits += [numpy_helper.from_array(np.array([F.BASE_OFFSET], np.int64), "base_lo"),
                  numpy_helper.from_array(np.array([F.BASE_OFFSET + F.BASE_FEATURES], np.int64), "base_hi"),
                  numpy_helper.from_array(np.array([1], np.int64), "one"),
                  numpy_helper.from_array(np.array([F.N_QUATS], np.int64), "nq"),
                  numpy_helper.from_array(np.array([-1, F.N_LEG, 4], np.int64), "shape_b"),
                  numpy_helper.from_array(np.array([-1, F.N_LEG, 4, 4], np.int64), "shape_m"),
                  numpy_helper.from_array(np.array([-1, F.N_LEG, 4, 1], np.int64), "shape_col"),
                  numpy_helper.from_array(F.quat_left_matrix().astype(np.float32), "C")]
        nodes += [
            helper.make_node("Slice", [export.INPUT_NAME, "base_lo", "base_hi", "axis1"], ["braw"]),
            helper.make_node("Reshape", ["braw", "shape_b"], ["b"]),
            helper.make_node("MatMul", ["b", "C"], ["bc"]),
            helper.make_node("Reshape", ["bc", "shape_m"], ["bm"]),
            helper.make_node("Slice", ["qn", "s0", "one", "axis1"], ["qpelvis"]),
            helper.make_node("Slice", ["qn", "one", "nq", "axis1"], ["qlegs"]),
            helper.make_node("Reshape", ["qlegs", "shape_col"], ["qcol"]),
            helper.make_node("MatMul", ["bm", "qcol"], ["lcol"]),
            helper.make_node("Reshape", ["lcol", "shape_b"], ["legs"]),
            helper.make_node("Concat", ["qpelvis", "legs"], ["qout"], axis=1),
        ]
    else:
        nodes.append(helper.make_node("Identity", ["qn"], ["qout"]))
    nodes += [
        helper.make_node("Reshape", ["qout", "shape_flat"], ["qflat"]),
        helper.make_node("Concat", ["qflat", "height", "contact"], [output], axis=1),
    ]
    return nodes, inits


def _metadata(metadata: dict[str, object] | None) -> dict[str, object]:
    return {"layout": F.LAYOUT, "joints": ",".join(smpl.JOINT_NAMES[j] for j in smpl.LOWER_BODY),
            "quaternion": "xyzw", **(metadata or {})}


def to_onnx(net: MLP, metadata: dict[str, object] | None = None) -> onnx.ModelProto:
    """inputs (N, N_INPUTS) → outputs (N, N_OUTPUTS): 9 unit quaternions (x, y, z, w), the height,
    the two contact probabilities (sigmoid)."""
    nodes, inits, h = export.mlp_nodes(net, export.INPUT_NAME)
    hn, hi = head_nodes(h, "outputs", bool(net.meta.get("residual")))
    return export.checked_model(nodes + hn, inits + hi, GRAPH_NAME, F.N_INPUTS, ("outputs", F.N_OUTPUTS),
                                "virtooair.training.learned_legs", _metadata(metadata))


def save(net: MLP, path: Path, metadata: dict[str, object] | None = None) -> Path:
    return export.write(to_onnx(net, metadata), path)


def max_difference(net: MLP, path: Path, x: np.ndarray) -> float:
    """|onnxruntime − JAX| of a lower-body model on inputs x, both float32 (``export.compare``)."""
    from ..learned_legs.model import LowerBodyModel
    LowerBodyModel(path, warmup=0)          # the file loads as the fusion loads it
    out, raw = export.raw_outputs(path, x, f"z{len(net.W) - 1}")
    from .mlp import forward
    return export.compare(out, raw, predict(net, x), forward(net, x), F.N_QUATS)


# --- the run ----------------------------------------------------------------------------------

def recurrent_data(fit_data: dataset.IKData, val_data: dataset.IKData, seed: int, passes: int, mirror: bool,
                   residual: bool, proto: Protocol = Protocol()) -> tuple[list, list]:
    """(training, validation) sequences of a recurrent variant, seeded as the window MLP's samples."""
    from . import learned_legs_gru as G
    t0 = time.perf_counter()
    fit_s = G.motion_sequences(fit_data, seed, passes, residual, proto)
    if mirror:
        fit_s += G.motion_sequences(fit_data.mirrored(), seed + 500, passes, residual, proto)
    val_s = G.motion_sequences(val_data, seed + 1000, 1, residual, proto)
    log.info("sequences: %d fit (%d steps), %d validation (%.0f s)", len(fit_s), sum(len(q["x"]) for q in fit_s),
             len(val_s), time.perf_counter() - t0)
    return fit_s, val_s


def _run_recurrent(v: Variant, fit_s: list, val_s: list, out_dir: Path, seed: int, epochs: int | None,
                   progress: bool, resume: bool, data_key: str, suffix: str = "") -> dict:
    """Train, export and check one recurrent network (``v`` with ``seed``; ``suffix`` names a
    member's files): its entry of ``run``'s results."""
    from . import learned_legs_gru as G
    params, hist = G.train(v, fit_s, val_s, seed=seed, epochs=epochs, progress=progress,
                           checkpoint=out_dir / f"ckpt_legs_{v.name}{suffix}.npz", resume=resume)
    with_cam, without = G.split_deg(params, val_s, v.recurrent)
    meta = {"variant": v.name, "hidden": list(v.hidden), "recurrent": v.recurrent, "seed": seed,
            "best_epoch": hist.best_epoch, "residual": v.residual, "val_mean_angle_deg": round(hist.best_val_deg, 3),
            "data_fps": FPS, "data_key": data_key, "chunk": G.CHUNK, "burn_in": G.BURN_IN,
            "masked_stretch_s": v.masked_stretch_s,
            "producer": "virtooair train legs (jax)"}
    path = export.write(G.to_onnx(params, v.residual, meta), out_dir / f"lower_body_{v.name}{suffix}.onnx")
    longest = max(val_s, key=lambda q: len(q["x"]))["x"][:900]
    diff = G.max_difference(params, v.residual, path, longest)
    if diff > ORT_TOLERANCE:
        raise RuntimeError(f"{path}: onnxruntime differs from JAX by {diff:.2e} > {ORT_TOLERANCE}")
    res = {"path": str(path), "history": hist.to_json(), "ort_max_diff": diff, "params": models.n_params(params),
           "bytes": path.stat().st_size, "description": v.description, "val_deg_with_camera": with_cam,
           "val_deg_devices_only": without, "val_contact": G.contact_scores(params, val_s, v.recurrent),
           "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    log.info("%s%s: best val %.2f° (camera %.2f°, devices only %.2f°) at epoch %d; contacts %s", v.name, suffix,
             hist.best_val_deg, with_cam or float("nan"), without or float("nan"), hist.best_epoch, res["val_contact"])
    return res


def ensemble_scores(path: Path, val_s: list, residual: bool) -> tuple[float, float | None, float | None,
                                                                    dict[str, float]]:
    """(mean angle (°) of every validation step, of those with the camera, of those without;
    the contact head's agreement) of an exported stateful model, each validation motion run
    whole from a zero state through onnxruntime, as the fusion runs it.  ``residual``: the
    sequences' targets ``q`` are a residual model's (``residual_targets``); the file's outputs
    are the finished rotations, so they are scored against base ⊗ q, the truth."""
    from ..learned_legs.model import LowerBodyModel
    m = LowerBodyModel(path, warmup=0)
    ys = [m.run(q["x"]) for q in val_s]
    y = np.concatenate(ys)
    q = y[:, :4 * F.N_QUATS].reshape(-1, F.N_QUATS, 4).astype(np.float64)
    truth = np.concatenate([quat.mul(F.bases(s["x"]), s["q"].astype(np.float64)) if residual else s["q"]
                            for s in val_s])
    a = np.rad2deg(quat.geodesic_angle(q, truth)).mean(axis=1)
    cam = np.concatenate([s["x"][:, F.CAMERA_OFFSET] > 0 for s in val_s])
    return (float(a.mean()), float(a[cam].mean()) if cam.any() else None,
            float(a[~cam].mean()) if (~cam).any() else None,
            contact_agreement(y[:, F.CONTACT_COLUMN:], np.concatenate([s["c"] for s in val_s])))


def ensemble_difference(path: Path, member_paths: list[Path], seq: np.ndarray) -> float:
    """|ensemble graph − the members' mean| over one sequence (T, N_INPUTS): the members run
    one by one through onnxruntime, their quaternions turned into the first's hemisphere,
    summed and normalised in numpy, the rest averaged."""
    from ..learned_legs.model import LowerBodyModel
    ys = [LowerBodyModel(p, warmup=0).run(seq).astype(np.float64) for p in member_paths]
    nq = 4 * F.N_QUATS
    q0 = ys[0][:, :nq].reshape(-1, F.N_QUATS, 4)
    qsum = q0.copy()
    for y in ys[1:]:
        q = y[:, :nq].reshape(-1, F.N_QUATS, 4)
        qsum += np.where(np.sum(q0 * q, axis=-1, keepdims=True) < 0, -q, q)
    qsum /= np.maximum(np.linalg.norm(qsum, axis=-1, keepdims=True), 1e-9)
    want = np.concatenate([qsum.reshape(-1, nq), np.mean([y[:, nq:] for y in ys], axis=0)], axis=1)
    got = LowerBodyModel(path, warmup=0).run(seq).astype(np.float64)
    return float(np.max(np.abs(got - want)))


def _run_ensemble(v: Variant, member_data: Callable[[int], tuple[list, list]], out_dir: Path, seed: int,
                  epochs: int | None, progress: bool, resume: bool, data_key: str) -> dict:
    """``v.members`` networks, member k trained with seed + k on ``member_data(seed + k)``'s
    sequences, exported one by one and then as one graph (``export.stateful_ensemble``); the
    ensemble scored on member 0's validation sequences (seed + 1000: what the card's reference
    test rebuilds from the shipped file's seed)."""
    single = replace(v, members=1)
    members = [_run_recurrent(single, *member_data(seed + k), out_dir, seed + k, epochs, progress, resume,
                              data_key, suffix=f".m{k}") for k in range(v.members)]
    val_s = member_data(seed)[1]
    paths = [Path(r["path"]) for r in members]
    meta = {"variant": v.name, "hidden": list(v.hidden), "recurrent": v.recurrent, "seed": seed,
            "best_epoch": [r["history"]["best_epoch"] for r in members], "residual": v.residual,
            "data_fps": FPS, "data_key": data_key, "masked_stretch_s": v.masked_stretch_s,
            "member_seeds": [seed + k for k in range(v.members)],
            "member_val_mean_angle_deg": [round(r["history"]["best_val_deg"], 3) for r in members],
            "producer": "virtooair train legs (jax)"}
    path = out_dir / f"lower_body_{v.name}.onnx"
    nets = [onnx.load(str(p)) for p in paths]
    export.write(export.stateful_ensemble(nets, F.N_QUATS, GRAPH_NAME, _metadata(meta)), path)
    overall, with_cam, without, contacts = ensemble_scores(path, val_s, v.residual)
    meta["val_mean_angle_deg"] = round(overall, 3)
    export.write(export.stateful_ensemble(nets, F.N_QUATS, GRAPH_NAME, _metadata(meta)), path)
    longest = max(val_s, key=lambda q: len(q["x"]))["x"][:900]
    diff = ensemble_difference(path, paths, longest)
    if diff > ORT_TOLERANCE:
        raise RuntimeError(f"{path}: the ensemble differs from its members' mean by {diff:.2e} > {ORT_TOLERANCE}")
    hist = {"best_val_deg": overall, "best_epoch": meta["best_epoch"],
            "seconds": sum(r["history"].get("seconds", 0.0) for r in members)}
    res = {"path": str(path), "history": hist, "ort_max_diff": diff,
           "params": sum(r["params"] for r in members), "bytes": path.stat().st_size,
           "description": v.description, "val_deg_with_camera": with_cam, "val_deg_devices_only": without,
           "val_contact": contacts, "members": members, "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    log.info("%s: ensemble of %d: val %.2f° (camera %.2f°, devices only %.2f°; members %s)", v.name, v.members,
             overall, with_cam or float("nan"), without or float("nan"),
             ", ".join(f"{r['history']['best_val_deg']:.2f}" for r in members))
    return res


def run(data: dataset.IKData, variants: list[str], out_dir: Path, seed: int = 0, epochs: int | None = None,
        ship_dir: Path | None = None, passes: int = 2, progress: bool = True, mirror: bool = True,
        resume: bool = False, split_file: SplitFile | None = None) -> dict:
    """Build the samples (the fitted motions also mirrored left/right unless ``mirror`` is
    False: the camera is then simulated on the mirrored motion), train ``variants``, export
    each; ship the best on devices-only validation as ``ship_dir``/lower_body.onnx.  The
    split is `train ik`'s (``ik.split_parts``: CMU subjects 31–144 with 5 held out, HDM05's
    actors by ``training/splits/hdm05.toml``, ``split_file`` for other folders)."""
    from .ik import split_parts
    out_dir.mkdir(parents=True, exist_ok=True)
    fit_data, val_data, val_subj = split_parts(data, split_file)
    t0 = time.perf_counter()
    fit = build_samples(fit_data, seed, passes=passes)
    if mirror:
        fit = Samples.concat([fit, build_samples(fit_data.mirrored(), seed + 500, passes=passes)])
    val = build_samples(val_data, seed + 1000, passes=1)
    log.info("samples: %d fit, %d validation (%.0f s)", len(fit), len(val), time.perf_counter() - t0)
    val_cam = val.x[:, F.CAMERA_OFFSET] > 0
    results: dict[str, dict] = {}
    warped: dict[float, Samples] = {}
    seqs: dict[tuple[bool, float, int], tuple[list, list]] = {}
    for name in variants:
        v = VARIANTS[name]
        if v.recurrent:
            def sequences_of(s: int, v: Variant = v) -> tuple[list, list]:
                key = (v.residual, v.masked_stretch_s, s)
                if key not in seqs:
                    seqs[key] = recurrent_data(fit_data, val_data, s, passes, mirror, v.residual,
                                               Protocol(masked_stretch_s=v.masked_stretch_s))
                return seqs[key]
            if v.members > 1:
                results[name] = _run_ensemble(v, sequences_of, out_dir, seed, epochs, progress, resume,
                                              data.meta.get("key", ""))
            else:
                results[name] = _run_recurrent(v, *sequences_of(seed), out_dir, seed, epochs, progress, resume,
                                               data.meta.get("key", ""))
            continue
        for sp in v.speeds:
            if sp not in warped:
                w = time_warp(fit_data, sp)
                parts = [build_samples(w, seed + 2000 + int(100 * sp), passes=passes)]
                if mirror:
                    parts.append(build_samples(w.mirrored(), seed + 2500 + int(100 * sp), passes=passes))
                warped[sp] = Samples.concat(parts)
        fit_v = Samples.concat([fit, *(warped[sp] for sp in v.speeds)]) if v.speeds else fit
        net, hist = train(v, fit_v, val, seed=seed, epochs=epochs, progress=progress,
                          checkpoint=out_dir / f"ckpt_legs_{name}.npz", resume=resume)
        mask = input_mask(v)
        with_cam = evaluate(net, val.subset(val_cam), mask, v.residual)[0] if val_cam.any() else None
        without = evaluate(net, val.subset(~val_cam), mask, v.residual)[0] if (~val_cam).any() else None
        meta = {"variant": name, "hidden": list(v.hidden), "seed": seed, "best_epoch": hist.best_epoch,
                "residual": v.residual,
                "val_mean_angle_deg": round(hist.best_val_deg, 3), "data_fps": FPS,
                "data_key": data.meta.get("key", ""),
                "window": F.WINDOW, "window_dt_s": round(F.STEP_S, 6), "producer": "virtooair train legs (jax)"}
        path = save(net, out_dir / f"lower_body_{name}.onnx", meta)
        diff = max_difference(net, path, val.x[:4096])
        if diff > ORT_TOLERANCE:
            raise RuntimeError(f"{path}: onnxruntime differs from JAX by {diff:.2e} > {ORT_TOLERANCE}")
        results[name] = {"path": str(path), "history": hist.to_json(), "ort_max_diff": diff,
                         "params": net.n_params(), "bytes": path.stat().st_size, "description": v.description,
                         "val_deg_with_camera": with_cam, "val_deg_devices_only": without,
                         "val_contact": contact_scores(net, val, mask),
                         "val_contact_devices_only": contact_scores(net, val.subset(~val_cam), mask),
                         "val_per_output_deg_camera": per_output_deg(net, val.subset(val_cam), mask, v.residual),
                         "val_per_output_deg_devices_only": per_output_deg(net, val.subset(~val_cam), mask,
                                                                           v.residual),
                         "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
        log.info("%s: best val %.2f° (camera %.2f°, devices only %.2f°) at epoch %d; contacts %s", name,
                 hist.best_val_deg, with_cam or float("nan"), without or float("nan"), hist.best_epoch,
                 results[name]["val_contact"])
    # Shipped: the lowest validation angle with the camera masked.  With the camera, every
    # variant follows the camera closely (spread 0.2°) and today's camera stage is the
    # alternative; without it the model is all there is, and there they differ most.
    best = min(results, key=lambda k: (results[k]["val_deg_devices_only"] or math.inf,
                                       results[k]["history"]["best_val_deg"]))
    summary = {"date": time.strftime("%Y-%m-%d"), "seed": seed, "best": best, "fit_samples": len(fit), "mirror": mirror,
               "val_samples": len(val), "val_subjects": sorted(val_subj), "passes": passes,
               "protocol": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(Protocol()).items()},
               "variants": results}
    if ship_dir is not None:
        ship_dir.mkdir(parents=True, exist_ok=True)
        (ship_dir / "lower_body.onnx").write_bytes(Path(results[best]["path"]).read_bytes())
        summary["shipped"] = {"lower_body.onnx": best}
    (out_dir / "train_legs.json").write_text(json.dumps(summary, indent=1, default=str))
    return summary
