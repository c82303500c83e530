"""BlazePose GHUM (lite, full or heavy) on ONNX Runtime: person detection, landmarks,
world landmarks, visibility/presence and pose flag for one camera frame.
The three landmark models share inputs, outputs and post-processing; they differ in size
(cost per frame) and accuracy (models/blazepose.md).

Pre/post-processing follows the graphs decoded from the mediapipe 0.10.14 wheel
(models/blazepose_graphs): detector input 224x224 letterboxed, RGB in [-1, 1], zero
border; landmark input 256x256 rotated square ROI crop, RGB in [0, 1], replicated
border; 39 landmarks x (x, y, z, visibility, presence) in crop pixels, sigmoid on the
last two, heatmap refinement (kernel 7), world landmarks rotated by the ROI angle, pose
flag threshold 0.5.  The shipped landmark files have no segmentation output: nothing here
uses the person mask, and its decoder was the largest part of a model's time (models/blazepose.md).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ...model_files import models_dir
from . import detector_decode, providers
from .detector_decode import Detection
from .roi import RotatedRect, apply_affine, crop_matrix, invert_affine, rect_from_alignment

LANDMARK_SIZE = 256
NUM_LANDMARKS = 33
NUM_ALL = 39           # 33 pose + 2 auxiliary (ROI) + 4 unused
HEATMAP_KERNEL = 7
POSE_FLAG_THRESHOLD = 0.5
LANDMARK_OUTPUTS = ["Identity", "Identity_1", "Identity_3", "Identity_4"]
"""What a landmark model's run returns: landmarks (1, 195), pose flag (1, 1), heatmap logits
(1, 64, 64, 39), world landmarks (1, 117)."""
HEATMAP_MIN_CONFIDENCE = 0.5  # RefineLandmarksFromHeatmapCalculatorOptions default

LANDMARK_NAMES: tuple[str, ...] = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
    "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_pinky",
    "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb", "left_hip",
    "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle", "left_heel",
    "right_heel", "left_foot_index", "right_foot_index",
)
L: dict[str, int] = {n: i for i, n in enumerate(LANDMARK_NAMES)}
LANDMARK_MODELS: tuple[str, ...] = ("lite", "full", "heavy")
"""The shipped (float) landmark models."""
INT8 = "_int8"
INT8_MODELS: tuple[str, ...] = tuple(m + INT8 for m in LANDMARK_MODELS)
"""Their int8 encodings (``models/convert_blazepose.py --int8``; not shipped: they do not
agree with float closely enough, models/blazepose.md), used when present in the model folder."""
ALL_MODELS: tuple[str, ...] = LANDMARK_MODELS + INT8_MODELS
DETECTOR_FILE = "pose_detection.onnx"


def landmark_file(model: str) -> str:
    """File name of a landmark model (``legs.model``)."""
    if model not in ALL_MODELS:
        raise ValueError(f"unknown pose model {model!r}: use one of {', '.join(ALL_MODELS)}")
    return f"pose_landmark_{model}.onnx"


def network(model: str) -> str:
    """The float network a model name encodes ("full_int8" -> "full")."""
    return model.removesuffix(INT8)


class ModelMissingError(FileNotFoundError):
    """The ONNX files are not where the configuration says."""


@dataclass
class PoseResult:
    """Landmark-model output for one frame.  When ``present`` is False the arrays hold the
    model's (unreliable) guess and must not drive the avatar."""
    present: bool
    pose_score: float                 # pose flag, probability a person fills the ROI
    roi: RotatedRect
    image_px: np.ndarray              # (33, 3): x, y in image pixels; z in pixels, hip-relative
    world: np.ndarray                 # (33, 3) metres, hip-centred, camera-aligned axes, y down
    visibility: np.ndarray            # (33,) in [0, 1]
    presence: np.ndarray              # (33,) in [0, 1]
    aux_px: np.ndarray                # (2, 2) ROI alignment points for the next frame
    timings_ms: dict[str, float] = field(default_factory=dict)


def _session(path: Path, threads: int, provider: str = "cpu"):
    import onnxruntime as ort
    if not path.is_file():
        hint = "models/convert_blazepose.py --int8 --ship ... writes it" if INT8 in path.stem \
            else "convert with models/convert_blazepose.py"
        raise ModelMissingError(f"{path} not found ({hint})")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = max(1, int(threads))
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return providers.session(path, opts, provider, ort)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(x, -80.0, 80.0)))


def letterbox_matrix(w: int, h: int, size: int) -> np.ndarray:
    """2x3 affine: image pixels -> size x size keep-aspect letterbox (centred)."""
    s = size / max(w, h)
    return np.array([[s, 0.0, 0.5 * (size - w * s)], [0.0, s, 0.5 * (size - h * s)]])


def refine_from_heatmap(xy: np.ndarray, heatmap: np.ndarray, kernel: int = HEATMAP_KERNEL,
                        min_conf: float = HEATMAP_MIN_CONFIDENCE) -> np.ndarray:
    """RefineLandmarksFromHeatmapCalculator: replace each landmark (normalised crop
    coordinates) by the sigmoid-weighted centroid of the heatmap window around it, when
    the window's peak confidence reaches ``min_conf``.  All landmarks at once: the
    windows are gathered from the heatmap (cells outside it weigh 0, as the calculator's
    clipped window) and only their cells go through the sigmoid (a per-landmark loop was
    ~1.4 ms of a 17 ms frame)."""
    hh, hw, n = heatmap.shape
    out = xy.copy()
    m = min(n, xy.shape[0])
    off = (kernel - 1) // 2
    # static_cast<int> in the calculator: truncation toward zero
    col = (xy[:m, 0] * hw).astype(np.int64)
    row = (xy[:m, 1] * hh).astype(np.int64)
    idx = np.flatnonzero((col >= 0) & (col < hw) & (row >= 0) & (row < hh))
    if idx.size == 0:
        return out
    d = np.arange(-off, off + 1)
    rr = row[idx, None, None] + d[None, :, None]                       # (k, K, 1)
    cc = col[idx, None, None] + d[None, None, :]                       # (k, 1, K)
    inside = (rr >= 0) & (rr < hh) & (cc >= 0) & (cc < hw)             # (k, K, K)
    vals = heatmap[np.clip(rr, 0, hh - 1), np.clip(cc, 0, hw - 1), idx[:, None, None]]
    conf = np.where(inside, _sigmoid(vals), 0.0)
    total = conf.sum(axis=(1, 2))
    ok = (conf.max(axis=(1, 2)) >= min_conf) & (total > 0)
    if np.any(ok):
        safe = np.where(total > 0, total, 1.0)
        cx = (conf * cc).sum(axis=(1, 2)) / hw / safe
        cy = (conf * rr).sum(axis=(1, 2)) / hh / safe
        out[idx[ok], 0] = cx[ok]
        out[idx[ok], 1] = cy[ok]
    return out


class BlazePose:
    """Two ONNX sessions and the maths around them.  Not thread-safe (one per stage)."""

    def __init__(self, model_dir: Path | None = None, intra_op_threads: int = 1,
                 min_detection_score: float = detector_decode.MIN_SCORE,
                 model: str = "full", provider: str = "cpu") -> None:
        """``provider``: ``legs.provider`` (camera_legs.vision.providers; the CPU when the build
        lacks the one asked for)."""
        d = Path(model_dir) if model_dir else models_dir()
        self._dir, self._threads, self._provider = d, intra_op_threads, provider
        self.model = model
        self.detector = _session(d / DETECTOR_FILE, intra_op_threads, provider)
        self.landmarker = _session(d / landmark_file(model), intra_op_threads, provider)
        self._landmarkers = {model: self.landmarker}
        self._det_in = self.detector.get_inputs()[0].name
        self._lmk_in = self.landmarker.get_inputs()[0].name
        self.min_detection_score = min_detection_score

    @property
    def provider(self) -> str:
        """The ``legs.provider`` name the landmark model really runs on."""
        return providers.used(self.landmarker)

    def use_model(self, model: str) -> None:
        """Switch the landmark model (lite / full / heavy; same input and outputs); each is
        loaded once, on first use, and kept.  Raises ModelMissingError like the constructor."""
        if model == self.model:
            return
        if model not in self._landmarkers:
            self._landmarkers[model] = _session(self._dir / landmark_file(model), self._threads, self._provider)
        self.model, self.landmarker = model, self._landmarkers[model]
        self._lmk_in = self.landmarker.get_inputs()[0].name

    # ------------------------------------------------------------------ detector
    def detector_input(self, frame_bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h, w = frame_bgr.shape[:2]
        m = letterbox_matrix(w, h, detector_decode.INPUT_SIZE)
        size = detector_decode.INPUT_SIZE
        img = cv2.warpAffine(frame_bgr, m, (size, size), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
        x = cv2.cvtColor(img, cv2.COLOR_BGR2RGB).astype(np.float32) * (2.0 / 255.0) - 1.0
        return x[None], m

    def detect(self, frame_bgr: np.ndarray) -> list[Detection]:
        """People in the frame, best first, in image pixels."""
        x, m = self.detector_input(frame_bgr)
        boxes, scores = self.detector.run(None, {self._det_in: x})
        dets = detector_decode.decode(boxes[0], scores[0], self.min_detection_score)
        inv = invert_affine(m)
        size = detector_decode.INPUT_SIZE
        out = []
        for d in dets:
            kp = apply_affine(inv, d.keypoints * size)
            b = apply_affine(inv, d.box.reshape(2, 2) * size).ravel()
            out.append(Detection(d.score, b, kp))
        return out

    @staticmethod
    def roi_from_detection(det: Detection) -> RotatedRect:
        """PoseDetectionToRoi: keypoint 0 (mid-hip) centre, keypoint 1 size and angle."""
        return rect_from_alignment(det.keypoints[0], det.keypoints[1])

    # ------------------------------------------------------------------ landmarks
    def landmark_input(self, frame_bgr: np.ndarray, roi: RotatedRect) -> tuple[np.ndarray, np.ndarray]:
        m = crop_matrix(roi, LANDMARK_SIZE)
        crop = cv2.warpAffine(frame_bgr, m, (LANDMARK_SIZE, LANDMARK_SIZE), flags=cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_REPLICATE)
        x = cv2.cvtColor(crop, cv2.COLOR_BGR2RGB).astype(np.float32) * (1.0 / 255.0)
        return x[None], m

    def landmarks(self, frame_bgr: np.ndarray, roi: RotatedRect) -> PoseResult:
        t0 = time.perf_counter()
        x, m = self.landmark_input(frame_bgr, roi)
        # By name: a file of one's own conversion may still have the segmentation output.
        raw, flag, heat, world = self.landmarker.run(LANDMARK_OUTPUTS, {self._lmk_in: x})
        t1 = time.perf_counter()
        raw = raw.reshape(NUM_ALL, 5)
        xy = raw[:, :2] / LANDMARK_SIZE
        xy = refine_from_heatmap(xy, heat[0])
        inv = invert_affine(m)
        pts = apply_affine(inv, xy * LANDMARK_SIZE)
        z_px = raw[:, 2] / LANDMARK_SIZE * roi.w
        c, s = math.cos(roi.rotation), math.sin(roi.rotation)
        wl = world.reshape(NUM_ALL, 3)[:NUM_LANDMARKS].astype(np.float64)
        wx, wy = c * wl[:, 0] - s * wl[:, 1], s * wl[:, 0] + c * wl[:, 1]
        world_rot = np.stack((wx, wy, wl[:, 2]), axis=-1)
        score = float(np.asarray(flag).ravel()[0])
        t2 = time.perf_counter()
        return PoseResult(
            present=score >= POSE_FLAG_THRESHOLD and bool(np.all(np.isfinite(pts))),
            pose_score=score, roi=roi,
            image_px=np.concatenate((pts[:NUM_LANDMARKS], z_px[:NUM_LANDMARKS, None]), axis=-1),
            world=world_rot,
            visibility=_sigmoid(raw[:NUM_LANDMARKS, 3]).astype(np.float64),
            presence=_sigmoid(raw[:NUM_LANDMARKS, 4]).astype(np.float64),
            aux_px=pts[NUM_LANDMARKS:NUM_LANDMARKS + 2].copy(),
            timings_ms={"landmark_ms": 1e3 * (t1 - t0), "landmark_post_ms": 1e3 * (t2 - t1)},
        )

    @staticmethod
    def roi_from_landmarks(result: PoseResult) -> RotatedRect:
        """PoseLandmarksToRoi: the auxiliary landmarks give the next frame's ROI."""
        return rect_from_alignment(result.aux_px[0], result.aux_px[1])
