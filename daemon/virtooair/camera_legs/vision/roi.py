"""Rotated square regions of interest and the affine warps in and out of them.

Everything is in image pixels (x right, y down).  ``rotation`` follows mediapipe's
NormalizedRect: positive turns the crop clockwise on screen, and a crop corner is
``centre + R(rotation) @ (±w/2, ±h/2)`` with ``R = [[cos, -sin], [sin, cos]]``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class RotatedRect:
    cx: float
    cy: float
    w: float
    h: float
    rotation: float = 0.0

    @property
    def valid(self) -> bool:
        return all(math.isfinite(v) for v in (self.cx, self.cy, self.w, self.h, self.rotation)) \
            and self.w > 1.0 and self.h > 1.0

    def corners(self) -> np.ndarray:
        """(4, 2): top-left, top-right, bottom-right, bottom-left of the crop."""
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        r = np.array([[c, -s], [s, c]])
        half = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * (0.5 * self.w, 0.5 * self.h)
        return half @ r.T + (self.cx, self.cy)

    def bounds(self) -> tuple[float, float, float, float]:
        """Axis-aligned (x0, y0, x1, y1) around the rotated crop."""
        c = self.corners()
        return float(c[:, 0].min()), float(c[:, 1].min()), float(c[:, 0].max()), float(c[:, 1].max())


def normalize_radians(a: float) -> float:
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


def rect_from_alignment(center: np.ndarray, scale_point: np.ndarray, scale: float = 1.25,
                        target_angle_deg: float = 90.0) -> RotatedRect:
    """mediapipe AlignmentPointsRectsCalculator + RectTransformationCalculator
    (square_long): a square of side 2|scale_point - center| * scale, rotated so the
    centre->scale_point vector points up.  Settings from PoseDetectionToRoi /
    PoseLandmarksToRoi in models/blazepose_graphs (scale 1.25, target 90 deg)."""
    x0, y0 = float(center[0]), float(center[1])
    x1, y1 = float(scale_point[0]), float(scale_point[1])
    size = 2.0 * math.hypot(x1 - x0, y1 - y0) * scale
    rot = normalize_radians(math.radians(target_angle_deg) - math.atan2(-(y1 - y0), x1 - x0))
    return RotatedRect(x0, y0, size, size, rot)


def rect_from_box(x0: float, y0: float, x1: float, y1: float, scale: float = 1.25) -> RotatedRect:
    """Upright square around an axis-aligned box (e.g. the background mask's blob)."""
    side = max(x1 - x0, y1 - y0) * scale
    return RotatedRect(0.5 * (x0 + x1), 0.5 * (y0 + y1), side, side, 0.0)


def crop_matrix(roi: RotatedRect, size: int) -> np.ndarray:
    """2x3 affine taking image pixels to the size x size crop of ``roi``."""
    c = roi.corners().astype(np.float32)
    dst = np.array([[0, 0], [size, 0], [size, size]], np.float32)
    return cv2.getAffineTransform(c[:3], dst)


def invert_affine(m: np.ndarray) -> np.ndarray:
    return cv2.invertAffineTransform(m)


def apply_affine(m: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply a 2x3 affine to (N, 2) points."""
    return pts @ m[:, :2].T + m[:, 2]


def iou(a: tuple[float, float, float, float], b: tuple[float, float, float, float]) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0
