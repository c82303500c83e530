"""Pose metrics: of `eval legs --images` a rotation fit between two camera frames, the
angle between directions, and PA-MPJPE (mean joint error after the similarity transform
that best aligns the estimate to the ground truth); of `eval body` per-joint position,
root-relative position, rotation and velocity errors over time."""
from __future__ import annotations

import numpy as np

from ..core import quat


def fit_rotation(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Proper rotation R (3, 3) minimising sum |R src_i - dst_i|^2 (Kabsch) for centred
    point sets (K, 3); K >= 3 points not on one line."""
    src, dst = np.asarray(src, np.float64), np.asarray(dst, np.float64)
    u, _, vt = np.linalg.svd(dst.T @ src)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    return u @ np.diag([1.0, 1.0, d]) @ vt


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two directions (degrees); NaN when either has no length."""
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na < 1e-9 or nb < 1e-9:
        return float("nan")
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / (na * nb), -1.0, 1.0))))


def pa_mpjpe(pred: np.ndarray, gt: np.ndarray) -> float:
    """Mean |s R pred_i + t - gt_i| with s, R, t the least-squares similarity (Umeyama),
    in the ground truth's units; (K, 3) each, K >= 3."""
    pred, gt = np.asarray(pred, np.float64), np.asarray(gt, np.float64)
    mp, mg = pred.mean(0), gt.mean(0)
    p, g = pred - mp, gt - mg
    var = float(np.sum(p * p))
    if var < 1e-12:
        return float(np.mean(np.linalg.norm(g, axis=-1)))
    u, sig, vt = np.linalg.svd(g.T @ p)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    r = u @ np.diag([1.0, 1.0, d]) @ vt
    s = float(np.sum(sig * np.array([1.0, 1.0, d]))) / var
    aligned = s * p @ r.T + mg
    return float(np.mean(np.linalg.norm(aligned - gt, axis=-1)))


# ---- whole-body metrics of `eval body` (the field's definitions: AvatarPoser / AGRoL) ----------------------
# Arrays are (T, J, 3) joint positions in metres / (T, J, 4) quaternions (x, y, z, w) over the
# same frames; each function returns the per-element values so callers can pool them over motions
# (sum and count), as the papers average over every frame and joint of the test set.  Jitter (mean
# jerk magnitude) is ``legs_metrics.jerk_sum``; foot skating ``legs_metrics.planted`` / ``foot_speed``.

def joint_distances(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(T, J) Euclidean distance of every joint from its ground truth (the units of the
    input); the mean over frames and joints of *global* positions is MPJPE as AvatarPoser
    and AGRoL compute it (the root placed by the method, not aligned)."""
    return np.linalg.norm(np.asarray(pred, np.float64) - np.asarray(gt, np.float64), axis=-1)


def root_relative_distances(pred: np.ndarray, gt: np.ndarray, root: int = 0) -> np.ndarray:
    """(T, J - 1) joint distances after moving both poses' ``root`` joint to the origin
    (AGRoL's ``root_mpjpe``): the pose's shape without its placement."""
    pred, gt = np.asarray(pred, np.float64), np.asarray(gt, np.float64)
    rest = [j for j in range(pred.shape[-2]) if j != root]
    return joint_distances(pred[..., rest, :] - pred[..., root:root + 1, :],
                           gt[..., rest, :] - gt[..., root:root + 1, :])


def rotation_errors_deg(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(T, J) geodesic angle (degrees, in [0, 180]) between estimated and true rotations;
    sign-blind (q and -q are the same rotation).  On global (world) joint rotations its
    mean is this project's MPJRE (``core.quat.geodesic_angle``)."""
    return np.degrees(quat.geodesic_angle(np.asarray(pred, np.float64), np.asarray(gt, np.float64)))

def velocity_errors(pred: np.ndarray, gt: np.ndarray, fps: float) -> np.ndarray:
    """(T - 1, J) |v_pred - v_gt| with v the first difference times ``fps`` (units/s):
    the mean is MPJVE (AGRoL's ``mpjve``)."""
    pred, gt = np.asarray(pred, np.float64), np.asarray(gt, np.float64)
    return joint_distances(np.diff(pred, axis=0) * fps, np.diff(gt, axis=0) * fps)



def axis_angle_component_errors_deg(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(T, J, 3) absolute differences of the axis-angle vectors' components (degrees), each
    wrapped into [-180, 180] first: MPJRE as AvatarPoser's and AGRoL's code compute it (on
    SMPL local rotations).  Not an angle between rotations: a turn by θ about x reads
    θ / 3 per joint, and the same rotation's two axis-angle forms can differ."""
    d = quat.to_rotvec(np.asarray(gt, np.float64)) - quat.to_rotvec(np.asarray(pred, np.float64))
    d = (d + np.pi) % (2 * np.pi) - np.pi
    return np.degrees(np.abs(d))
