"""BlazePose detector post-processing: SSD anchors, box/keypoint decoding and
weighted non-max suppression, with the settings of mediapipe's PoseDetectionCpu graph
(models/blazepose_graphs/PoseDetectionCpu.pbtxt, decoded from the mediapipe 0.10.14
wheel).  Pure numpy, vectorised over the 2254 anchors."""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

INPUT_SIZE = 224
NUM_BOXES = 2254
NUM_KEYPOINTS = 4
# SsdAnchorsCalculatorOptions
_STRIDES = (8, 16, 32, 32, 32)
_MIN_SCALE, _MAX_SCALE = 0.1484375, 0.75
# TensorsToDetectionsCalculatorOptions / NonMaxSuppressionCalculatorOptions
SCORE_CLIP = 100.0
MIN_SCORE = 0.5
NMS_IOU = 0.3


@dataclass(frozen=True)
class Detection:
    """One person detection in tensor-normalised [0, 1] coordinates of the letterboxed
    input until ``to_image`` maps it to image pixels."""
    score: float
    box: np.ndarray        # (4,) x0, y0, x1, y1 (face box, as the model was trained)
    keypoints: np.ndarray  # (4, 2): mid-hip, full-body scale point, mid-shoulder, upper-body scale point


@lru_cache(maxsize=1)
def anchors() -> np.ndarray:
    """(2254, 2) anchor centres, normalised.  fixed_anchor_size: width = height = 1.

    Layers with equal strides share one feature map (mediapipe merges them); each layer
    contributes 2 anchors per cell (aspect ratio 1.0 and the interpolated scale)."""
    out = []
    layer = 0
    n = len(_STRIDES)
    while layer < n:
        per_cell = 0
        last = layer
        while last < n and _STRIDES[last] == _STRIDES[layer]:
            per_cell += 2
            last += 1
        stride = _STRIDES[layer]
        fm = math.ceil(INPUT_SIZE / stride)
        ys, xs = np.meshgrid((np.arange(fm) + 0.5) / fm, (np.arange(fm) + 0.5) / fm, indexing="ij")
        cells = np.stack((xs.ravel(), ys.ravel()), axis=-1)
        out.append(np.repeat(cells, per_cell, axis=0))
        layer = last
    a = np.concatenate(out).astype(np.float32)
    assert a.shape == (NUM_BOXES, 2), a.shape
    return a


def decode(raw_boxes: np.ndarray, raw_scores: np.ndarray, min_score: float = MIN_SCORE) -> list[Detection]:
    """Model outputs (2254, 12), (2254, 1) -> detections above ``min_score`` after NMS."""
    raw_boxes = np.asarray(raw_boxes, np.float32).reshape(NUM_BOXES, 12)
    logits = np.clip(np.asarray(raw_scores, np.float64).reshape(NUM_BOXES), -SCORE_CLIP, SCORE_CLIP)
    scores = 1.0 / (1.0 + np.exp(-logits))
    keep = np.flatnonzero(scores >= min_score)
    if keep.size == 0:
        return []
    a = anchors()[keep]
    r = raw_boxes[keep] / INPUT_SIZE  # reverse_output_order: x, y, w, h
    cx, cy = r[:, 0] + a[:, 0], r[:, 1] + a[:, 1]
    w, h = r[:, 2], r[:, 3]
    boxes = np.stack((cx - 0.5 * w, cy - 0.5 * h, cx + 0.5 * w, cy + 0.5 * h), axis=-1)
    kps = r[:, 4:].reshape(-1, NUM_KEYPOINTS, 2) + a[:, None, :]
    return weighted_nms(scores[keep], boxes, kps)


def _iou_matrix(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    ix = np.clip(np.minimum(box[2], boxes[:, 2]) - np.maximum(box[0], boxes[:, 0]), 0, None)
    iy = np.clip(np.minimum(box[3], boxes[:, 3]) - np.maximum(box[1], boxes[:, 1]), 0, None)
    inter = ix * iy
    area = (box[2] - box[0]) * (box[3] - box[1])
    areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    union = area + areas - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1), 0.0)


def weighted_nms(scores: np.ndarray, boxes: np.ndarray, kps: np.ndarray,
                 iou_threshold: float = NMS_IOU) -> list[Detection]:
    """mediapipe WEIGHTED NMS: each cluster (IoU > threshold with its best member)
    becomes one detection whose box and keypoints are the score-weighted mean, with
    the best member's score."""
    order = np.argsort(-scores, kind="stable")
    remaining = order
    out: list[Detection] = []
    while remaining.size:
        best = remaining[0]
        ious = _iou_matrix(boxes[best], boxes[remaining])
        members = remaining[ious > iou_threshold]
        if members.size == 0:
            members = remaining[:1]
        w = scores[members][:, None]
        box = (boxes[members] * w).sum(0) / w.sum()
        kp = (kps[members] * w[:, :, None]).sum(0) / w.sum()
        out.append(Detection(float(scores[best]), box, kp))
        remaining = remaining[ious <= iou_threshold]
        remaining = remaining[remaining != best]
    return out
