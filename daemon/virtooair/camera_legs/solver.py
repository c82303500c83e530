"""Lower-body solver: BlazePose world landmarks -> SMPL local rotations of both hips,
knees, ankles and feet, in the pelvis frame, so the result does not depend on where
the camera stands.

Per frame (batched over any leading axes):

1. Pelvis frame from the landmarks: x = right hip -> left hip, y = mid-hip -> mid-
   shoulder made orthogonal (rotated by the SMPL rest torso lean), z = x × y.  All
   points are expressed in this frame.  With the shoulders unreliable the camera's
   "up" (-y of BlazePose's axes) stands in.
2. Hip: the global thigh rotation maps the rest thigh onto hip -> knee.  Twist about
   the thigh comes from the knee plane (hinge axis thigh × shin) when the knee is bent
   and from the foot direction (heel -> toe) when it is straight, blended by the bend
   angle (10°..30°), because the knee plane is undefined for a straight leg.
3. Knee: the shortest-arc swing from the hip-rotated rest shin onto knee -> ankle
   (a hinge when the landmarks are consistent; no extra twist is invented).
4. Ankle: the shortest arc taking the rest sole (heel -> toe) onto the observed one in
   the shin's frame (the roll about the sole is not recoverable from noisy landmarks a
   few cm apart).
5. Foot (SMPL's toe joint): not observable from three foot points — the rest
   rotation (identity), with the ankle's confidence.

Confidence per joint is the smallest visibility of the landmarks it depends on (with
``per_leg_hips`` and the pelvis given from elsewhere, a leg depends on its own hip only,
not on the other: several cameras share the legs out), times
a plausibility factor (bone-length ratios), and zero for non-finite input; joints
below ``min_confidence`` are reported as unreliable (the fusion stage decides what to
show instead).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike

from ..core import quat, smpl
from . import landmarks as lm

LEG_JOINTS: Final[tuple[int, ...]] = smpl.LOWER_BODY
"""SMPL joint indices of the solver's outputs, in smpl.LOWER_BODY order."""
_INDEX = {j: i for i, j in enumerate(LEG_JOINTS)}
_BEND_LO, _BEND_HI = np.deg2rad(10.0), np.deg2rad(30.0)
_EPS = 1e-9


@dataclass
class LegSolution:
    local: np.ndarray            # (..., 8, 4) SMPL local rotations of LEG_JOINTS
    confidence: np.ndarray       # (..., 8) in [0, 1]
    pelvis_camera: np.ndarray    # (..., 4) pelvis orientation in the camera's axes
    pelvis_confidence: np.ndarray  # (...,)
    knee_bend: np.ndarray        # (..., 2) left/right knee flexion (rad), for diagnostics

    def reliable(self, min_confidence: float = 0.5) -> np.ndarray:
        return self.confidence >= min_confidence

    def write_into(self, local24: np.ndarray, min_confidence: float = 0.0) -> np.ndarray:
        """Copy the leg rotations into a (..., 24, 4) array where confident enough."""
        out = np.array(local24, dtype=np.float64, copy=True)
        ok = self.confidence >= min_confidence
        for i, j in enumerate(LEG_JOINTS):
            out[..., j, :] = np.where(ok[..., i, None], self.local[..., i, :], out[..., j, :])
        return out


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, _EPS), n[..., 0]


def _perp(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    return v - np.sum(v * axis, axis=-1, keepdims=True) * axis


def _frame(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Rotation matrix (..., 3, 3) with columns e1 = primary, e2 = secondary ⊥ e1, e3."""
    e1, _ = _unit(primary)
    e2, _ = _unit(_perp(secondary, e1))
    e3 = np.cross(e1, e2)
    return np.stack((e1, e2, e3), axis=-1)


def _align(rest_p: np.ndarray, rest_s: np.ndarray, obs_p: np.ndarray, obs_s: np.ndarray) -> np.ndarray:
    """Quaternion taking the rest (primary, secondary) pair onto the observed pair."""
    m = _frame(obs_p, obs_s) @ np.swapaxes(_frame(np.broadcast_to(rest_p, obs_p.shape),
                                                   np.broadcast_to(rest_s, obs_s.shape)), -1, -2)
    return quat.from_matrix(m)


def _smooth(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _ratio_factor(r: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """1 inside [lo, hi], falling to 0 at lo/2 and 2*hi: implausible bone proportions."""
    below = np.clip((r - 0.5 * lo) / (0.5 * lo), 0.0, 1.0)
    above = np.clip((2.0 * hi - r) / hi, 0.0, 1.0)
    return np.where(np.isfinite(r), np.minimum(below, above), 0.0)


def knee_flexion(t0: np.ndarray, s0: np.ndarray, bend: np.ndarray) -> np.ndarray:
    """Angle theta >= 0 with angle(t0, R_x(theta) s0) = bend (closed form).

    t0 . R_x(theta) s0 = A + B cos(theta) + C sin(theta); bends below the rest leg's
    own bend clip to the straightest knee."""
    t0 = t0 / np.linalg.norm(t0)
    s0 = s0 / np.linalg.norm(s0)
    a = t0[0] * s0[0]
    b = t0[1] * s0[1] + t0[2] * s0[2]
    c = t0[2] * s0[1] - t0[1] * s0[2]
    r = np.hypot(b, c)
    phi = np.arctan2(c, b)
    theta = phi + np.arccos(np.clip((np.cos(bend) - a) / r, -1.0, 1.0))
    return np.clip(theta, 0.0, np.pi)


def pelvis_frame(world: np.ndarray, vis: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rotation (...,3,3) pelvis->camera axes, mid-hip (...,3), confidence (...,))."""
    lh, rh = world[..., lm.LEFT_HIP, :], world[..., lm.RIGHT_HIP, :]
    mid = 0.5 * (lh + rh)
    up_obs = 0.5 * (world[..., lm.LEFT_SHOULDER, :] + world[..., lm.RIGHT_SHOULDER, :]) - mid
    sh_conf = np.minimum(vis[..., lm.LEFT_SHOULDER], vis[..., lm.RIGHT_SHOULDER])
    camera_up = np.broadcast_to(np.array([0.0, -1.0, 0.0]), up_obs.shape)
    use_sh = (sh_conf >= 0.3)[..., None] & np.isfinite(up_obs).all(-1, keepdims=True)
    up = np.where(use_sh, up_obs, camera_up)
    lateral = lh - rh
    # The rest torso leans ~5° back; map (x_rest, up_rest) onto (lateral, up).
    r = _frame(lateral, up) @ np.swapaxes(_frame(np.array([1.0, 0.0, 0.0]), lm.rest_torso_up()), -1, -2)
    conf = np.minimum(vis[..., lm.LEFT_HIP], vis[..., lm.RIGHT_HIP]) * np.where(use_sh[..., 0], 1.0, 0.6)
    return r, mid, conf


def solve(world: ArrayLike, visibility: ArrayLike | None = None,
          pelvis_camera: ArrayLike | None = None, per_leg_hips: bool = False) -> LegSolution:
    """World landmarks (..., 33, 3) in any right-handed metric frame (BlazePose's: x right,
    y down, z away) and visibility (..., 33) -> LegSolution.

    ``pelvis_camera`` (..., 4), when given, is the pelvis orientation in the camera's axes
    from elsewhere (the fusion stage: the headset-driven pelvis through the calibrated
    camera extrinsics, camera_legs.extrinsics).  It replaces the landmark estimate, whose noise
    (the hips are only 14 cm apart) otherwise dominates the leg error."""
    world = np.asarray(world, dtype=np.float64)
    if world.shape[-2:] != (lm.NUM_LANDMARKS, 3):
        raise ValueError(f"expected (..., {lm.NUM_LANDMARKS}, 3) landmarks, got {world.shape}")
    vis = np.ones(world.shape[:-1]) if visibility is None else np.asarray(visibility, dtype=np.float64)
    finite = np.isfinite(world).all(-1)
    vis = np.where(finite & np.isfinite(vis), np.clip(vis, 0.0, 1.0), 0.0)
    world = np.where(finite[..., None], world, 0.0)

    r_pelvis, mid, pelvis_conf = pelvis_frame(world, vis)
    r_landmarks = r_pelvis
    if pelvis_camera is not None:
        r_pelvis = np.broadcast_to(quat.to_matrix(pelvis_camera), r_pelvis.shape)
        pelvis_conf = np.minimum(vis[..., lm.LEFT_HIP], vis[..., lm.RIGHT_HIP])
    own_hip = per_leg_hips and pelvis_camera is not None
    hip_centre_conf = np.maximum(vis[..., lm.LEFT_HIP], vis[..., lm.RIGHT_HIP])   # one hip seen places it
    local_pts = np.einsum("...ji,...nj->...ni", r_pelvis, world - mid[..., None, :])  # R^T (p - mid)
    batch = world.shape[:-2]
    local = quat.identity(batch + (len(LEG_JOINTS),))
    conf = np.zeros(batch + (len(LEG_JOINTS),))
    bends = np.zeros(batch + (2,))
    for k, (side, ids) in enumerate(lm.SIDES.items()):
        rest = lm.rest_points(side)
        p = {name: local_pts[..., i, :] for name, i in ids.items()}
        v = {name: vis[..., i] for name, i in ids.items()}
        t0, s0 = rest["knee"] - rest["hip"], rest["ankle"] - rest["knee"]
        t, thigh_len = _unit(p["knee"] - p["hip"])
        s, shin_len = _unit(p["ankle"] - p["knee"])
        bend = np.arccos(np.clip(np.sum(t * s, axis=-1), -1.0, 1.0))
        x_axis = np.array([1.0, 0.0, 0.0])

        # Knee flexion theta about the knee's x axis reproducing the observed bend: the
        # SMPL rest leg is not straight (a few degrees of valgus), so thigh x shin is not
        # the x axis; the hinge model R_x(theta) s0 is used for the knee plane instead.
        theta = knee_flexion(t0, s0, bend)
        s_hinge = quat.rotate(quat.from_axis_angle(x_axis, theta), s0)
        q_knee_plane = _align(t0, s_hinge, t, s)
        sole0 = rest["toe"] - rest["heel"]
        sole = p["toe"] - p["heel"]
        foot_ok = np.minimum(v["heel"], v["toe"]) >= 0.3
        forward = np.where(foot_ok[..., None], sole, np.array([0.0, 0.0, 1.0]))
        forward0 = np.where(foot_ok[..., None], sole0, np.array([0.0, 0.0, 1.0]))
        q_foot_dir = _align(t0, forward0, t, forward)
        w_knee = _smooth(theta, _BEND_LO, _BEND_HI)
        q_hip = quat.slerp(q_foot_dir, q_knee_plane, w_knee)

        # Knee: the hinge, plus the residual swing onto the observed shin (noise or twist).
        s_in_thigh = quat.rotate(quat.conj(q_hip), s)
        q_knee = quat.mul(quat.from_two_vectors(s_hinge, s_in_thigh), quat.from_axis_angle(x_axis, theta))
        g_knee = quat.mul(q_hip, q_knee)

        # Ankle: shortest arc from the knee-carried rest sole onto heel -> toe.  The roll
        # about the sole would need the ankle-heel-toe triangle, whose few-cm sides are
        # swamped by landmark noise; the shin's frame gives it instead.
        sole_in_shin = quat.rotate(quat.conj(g_knee), sole)
        q_ankle = quat.from_two_vectors(np.broadcast_to(sole0, sole_in_shin.shape), sole_in_shin)
        q_ankle = np.where(foot_ok[..., None], q_ankle, quat.identity(batch))

        ratio = shin_len / np.maximum(thigh_len, _EPS)
        r0 = np.linalg.norm(s0) / np.linalg.norm(t0)
        plaus = _ratio_factor(ratio / r0, 0.7, 1.4) * (thigh_len > 0.05)
        # per_leg_hips: the far hip hidden behind the body (a side view) must not take the
        # near leg with it — another camera may see the far leg.
        c_pelvis = np.minimum(hip_centre_conf, v["hip"]) if own_hip else pelvis_conf
        c_hip = np.minimum(np.minimum(v["hip"], v["knee"]), c_pelvis) * plaus
        c_knee = np.minimum(c_hip, v["ankle"])
        c_ankle = np.minimum(c_knee, np.minimum(v["heel"], v["toe"]))

        for name, q, c in (("hip", q_hip, c_hip), ("knee", q_knee, c_knee),
                           ("ankle", q_ankle, c_ankle), ("foot", quat.identity(batch), c_ankle)):
            i = _INDEX[smpl.J[f"{side}_{name}"]]
            local[..., i, :] = quat.canonical(quat.normalize(q))
            conf[..., i] = c
        bends[..., k] = theta
    return LegSolution(local=local, confidence=conf, pelvis_camera=quat.from_matrix(r_landmarks),
                       pelvis_confidence=pelvis_conf, knee_bend=bends)
