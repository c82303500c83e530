"""Landmark-like inputs made from SMPL poses, for tests and `virtooair eval legs`.

A virtual camera looks at the body; landmarks are expressed the way BlazePose reports
world landmarks (metres, origin between the hips, camera axes: x right, y down, z
away), with image projections for visibility (out of frame, self-occlusion) and an
error model: isotropic image-plane noise, larger depth noise, a per-sequence bias, and
random dropouts whose positions drift and whose visibility is low.  For several
cameras (``NoiseModel.view_occlusion``) each view also hides what its own line of sight
puts behind the body: a leg landmark behind the torso or the other leg gets noisier or
is lost, and landmarks out of the frame are guessed far off.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import fk, quat, smpl
from . import landmarks as lm


@dataclass(frozen=True)
class Camera:
    rotation: np.ndarray   # (3, 3) world -> camera axes (x right, y down, z forward)
    position: np.ndarray   # (3,) world
    focal_px: float = 600.0
    width: int = 640
    height: int = 480

    def to_camera(self, p: np.ndarray) -> np.ndarray:
        return (p - self.position) @ self.rotation.T

    def project(self, p: np.ndarray) -> np.ndarray:
        c = self.to_camera(p)
        z = np.maximum(c[..., 2], 1e-6)
        return np.stack((self.focal_px * c[..., 0] / z + 0.5 * self.width,
                         self.focal_px * c[..., 1] / z + 0.5 * self.height), axis=-1)


def look_at(position: np.ndarray, target: np.ndarray, world_up=(0.0, 1.0, 0.0), **kw) -> Camera:
    """Camera at ``position`` looking at ``target`` (world y up), image y down."""
    fwd = np.asarray(target, float) - np.asarray(position, float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.asarray(world_up, float))
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    return Camera(np.stack((right, down, fwd)), np.asarray(position, float), **kw)


def random_camera(rng: np.random.Generator, target: np.ndarray, max_yaw_deg: float = 60.0,
                  distance=(2.5, 4.0), height=(0.8, 2.0), facing_yaw: float = 0.0) -> Camera:
    """A webcam somewhere in front of the user (yaw within ±max_yaw of the body's
    facing direction, ``facing_yaw`` = atan2(fwd_x, fwd_z)), at a random height and
    distance, aimed at ``target`` with a little roll."""
    yaw = facing_yaw + np.deg2rad(rng.uniform(-max_yaw_deg, max_yaw_deg))
    d = rng.uniform(*distance)
    pos = np.array([target[0] + d * np.sin(yaw), rng.uniform(*height), target[2] + d * np.cos(yaw)])
    roll = np.deg2rad(rng.normal(0.0, 3.0))
    up = np.array([np.sin(roll) * np.cos(yaw), np.cos(roll), -np.sin(roll) * np.sin(yaw)])
    return look_at(pos, target, world_up=up, focal_px=rng.uniform(400.0, 600.0))  # 56-77° horizontal FOV


def body_points(root: np.ndarray, local: np.ndarray, offsets: np.ndarray = smpl.DEFAULT_OFFSETS
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(..., 33, 3) world-frame landmark positions of an SMPL pose, plus the FK
    (positions, rotations).  Leg, hip, shoulder, elbow and wrist landmarks sit on SMPL
    joints; heel and toe on the ankle frame (camera_legs.landmarks offsets); the others on the head."""
    gpos, grot = fk.forward_kinematics(root, local, offsets)
    out = np.repeat(gpos[..., smpl.J["head"]:smpl.J["head"] + 1, :], lm.NUM_LANDMARKS, axis=-2)
    for side, ids in lm.SIDES.items():
        mirror = np.array([1.0, 1.0, 1.0]) if side == "left" else np.array([-1.0, 1.0, 1.0])
        a = smpl.J[f"{side}_ankle"]
        for name in ("hip", "knee", "ankle"):
            out[..., ids[name], :] = gpos[..., smpl.J[f"{side}_{name}"], :]
        out[..., ids["heel"], :] = gpos[..., a, :] + quat.rotate(grot[..., a, :], lm.HEEL_FROM_ANKLE * mirror)
        out[..., ids["toe"], :] = gpos[..., a, :] + quat.rotate(grot[..., a, :], lm.TOE_FROM_ANKLE * mirror)
    for li, name in ((lm.LEFT_SHOULDER, "left_shoulder"), (lm.RIGHT_SHOULDER, "right_shoulder"),
                     (lm.LEFT_ELBOW, "left_elbow"), (lm.RIGHT_ELBOW, "right_elbow"),
                     (lm.LEFT_WRIST, "left_wrist"), (lm.RIGHT_WRIST, "right_wrist")):
        out[..., li, :] = gpos[..., smpl.J[name], :]
    return out, gpos, grot


@dataclass(frozen=True)
class NoiseModel:
    sigma_xy: float = 0.015       # m, image-plane noise of world landmarks
    sigma_z: float = 0.035        # m, depth noise (BlazePose's weakest axis)
    bias: float = 0.010           # m, per-sequence per-landmark offset
    dropout: float = 0.05         # probability a landmark is lost in a frame
    dropout_sigma: float = 0.10   # m, how far a lost landmark's guess wanders
    occluded_sigma: float = 0.05  # m, extra noise on self-occluded landmarks
    view_occlusion: bool = False  # hide leg landmarks behind the torso / the other leg from this view
    hidden_sigma: float = 0.08    # m, noise of a leg landmark hidden that way ...
    hidden_drop: float = 0.3      # ... and the probability it is lost altogether (position wanders)
    outside_sigma: float = 0.0    # m, how far off an out-of-frame landmark is guessed


def observe(points_world: np.ndarray, camera: Camera, rng: np.random.Generator,
            noise: NoiseModel | None = NoiseModel()) -> tuple[np.ndarray, np.ndarray]:
    """World-frame landmarks (T, 33, 3) -> (BlazePose-like world landmarks, visibility)."""
    pts = np.asarray(points_world, float)
    cam = camera.to_camera(pts)
    mid = 0.5 * (cam[..., lm.LEFT_HIP, :] + cam[..., lm.RIGHT_HIP, :])
    world = cam - mid[..., None, :]
    vis = np.ones(pts.shape[:-1])
    uv = camera.project(pts)
    outside = (uv[..., 0] < 0) | (uv[..., 0] >= camera.width) | (uv[..., 1] < 0) | (uv[..., 1] >= camera.height)
    vis = np.where(outside, 0.05, vis)
    if noise is None:
        return world, vis
    # Self-occlusion: a leg landmark well behind the body (from the camera) is hidden.
    behind = world[..., 2] > 0.25
    vis = np.where(behind, np.minimum(vis, 0.4), vis)
    sig = np.array([noise.sigma_xy, noise.sigma_xy, noise.sigma_z])
    world = world + rng.normal(0.0, noise.bias, (1,) + world.shape[1:])
    world = world + rng.normal(size=world.shape) * sig
    world = world + np.where(behind[..., None], rng.normal(0.0, noise.occluded_sigma, world.shape), 0.0)
    if noise.view_occlusion:
        hidden = hidden_behind_body(world)
        lost = hidden & (rng.random(vis.shape) < noise.hidden_drop)
        world = world + np.where(hidden[..., None], rng.normal(0.0, noise.hidden_sigma, world.shape), 0.0)
        world = world + np.where(lost[..., None], rng.normal(0.0, noise.dropout_sigma, world.shape), 0.0)
        vis = np.where(hidden, np.minimum(vis, rng.uniform(0.1, 0.35, vis.shape)), vis)
        vis = np.where(lost, np.minimum(vis, 0.1), vis)
    if noise.outside_sigma > 0:
        world = world + np.where(outside[..., None], rng.normal(0.0, noise.outside_sigma, world.shape), 0.0)
    drop = rng.random(vis.shape) < noise.dropout
    world = world + np.where(drop[..., None], rng.normal(0.0, noise.dropout_sigma, world.shape), 0.0)
    vis = np.where(drop, rng.uniform(0.0, 0.4, vis.shape), vis)
    vis = np.where(outside, 0.05, np.clip(vis * rng.uniform(0.85, 1.0, vis.shape), 0.0, 1.0))
    return world, vis


_TORSO_HALF_WIDTH = 0.17   # m, half the hips-to-shoulders silhouette
_LEG_RADIUS = 0.08         # m, a thigh / shin's silhouette half-width


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Image-plane (x, y) distance from points p to segments a-b, and the segment point's depth."""
    ab = b[..., :2] - a[..., :2]
    t = np.clip(np.sum((p[..., :2] - a[..., :2]) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-9), 0.0, 1.0)
    q = a + t[..., None] * (b - a)
    return np.linalg.norm(p[..., :2] - q[..., :2], axis=-1), q[..., 2]


def hidden_behind_body(cam: np.ndarray, margin: float = 0.05) -> np.ndarray:
    """(..., 33) bool: leg landmarks (camera axes, z away; hip-centred) that the torso or
    the other leg covers from this camera (near-orthographic: the user is 2.5-4 m away)."""
    hidden = np.zeros(cam.shape[:-1], bool)
    mid_sh = 0.5 * (cam[..., lm.LEFT_SHOULDER, :] + cam[..., lm.RIGHT_SHOULDER, :])
    mid_hip = 0.5 * (cam[..., lm.LEFT_HIP, :] + cam[..., lm.RIGHT_HIP, :])
    for side, other in (("left", "right"), ("right", "left")):
        o = lm.SIDES[other]
        segs = [(cam[..., o["hip"], :], cam[..., o["knee"], :], _LEG_RADIUS),
                (cam[..., o["knee"], :], cam[..., o["ankle"], :], _LEG_RADIUS),
                (mid_hip, mid_sh, _TORSO_HALF_WIDTH)]
        for name in ("hip", "knee", "ankle", "heel", "toe"):
            i = lm.SIDES[side][name]
            p = cam[..., i, :]
            for a, b, radius in segs:
                d, z = _segment_distance(p, a, b)
                hidden[..., i] |= (d < radius) & (p[..., 2] > z + margin)
    return hidden


def random_leg_pose(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 24, 4) local rotations: random but anatomically plausible legs, rest elsewhere."""
    local = quat.identity((n, smpl.NUM_JOINTS))
    for side, sign in (("left", 1.0), ("right", -1.0)):
        flex = rng.uniform(-1.6, 0.5, n)              # hip flexion (negative = forward)
        abd = sign * rng.uniform(-0.2, 0.6, n)        # abduction about z
        twist = rng.uniform(-0.5, 0.5, n)             # internal/external rotation about y
        hip = quat.mul(quat.from_axis_angle([0, 0, 1.0], abd),
                       quat.mul(quat.from_axis_angle([1.0, 0, 0], flex), quat.from_axis_angle([0, 1.0, 0], twist)))
        knee = quat.from_axis_angle([1.0, 0, 0], rng.uniform(0.0, 2.0, n))
        ankle = quat.mul(quat.from_axis_angle([1.0, 0, 0], rng.uniform(-0.5, 0.6, n)),
                         quat.from_axis_angle([0, 0, 1.0], sign * rng.uniform(-0.25, 0.25, n)))
        local[:, smpl.J[f"{side}_hip"]] = hip
        local[:, smpl.J[f"{side}_knee"]] = knee
        local[:, smpl.J[f"{side}_ankle"]] = ankle
    return local
