"""Person masks from the background.

* ``EmptySceneModel`` — the paper's method (§3.1.1): record the empty scene, then a
  per-pixel colour difference, morphology, and a tight box around the largest blob.
  Beyond the paper: per-pixel noise-scaled thresholds (from the recorded frames) and a
  global gain correction measured outside the person, so a light change does not turn
  the whole frame into foreground.
* ``AdaptiveBackground`` — OpenCV MOG2 (or bgsegm CNT), which absorbs moved furniture
  and slow light changes; learning slows down while a person is tracked so a user
  standing still is not learnt into the background.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

Box = tuple[int, int, int, int]   # x0, y0, x1, y1 (exclusive)


@dataclass(frozen=True)
class MaskResult:
    mask: np.ndarray            # (H, W) uint8 0/255 after morphology
    box: Box | None             # tight box around the largest blob, None if nothing
    area_fraction: float        # share of the frame in the largest blob
    gain: float = 1.0           # applied global brightness correction


def _kernel(n: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (n, n))


def clean(mask: np.ndarray, open_px: int = 3, close_px: int = 9) -> np.ndarray:
    """Opening removes speckle noise, closing fills holes inside the silhouette."""
    m = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _kernel(open_px))
    return cv2.morphologyEx(m, cv2.MORPH_CLOSE, _kernel(close_px))


def largest_blob(mask: np.ndarray, min_area_fraction: float = 0.002) -> tuple[Box | None, float, np.ndarray]:
    """Tight box of the largest 8-connected blob, its area fraction and its own mask."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats((mask > 0).astype(np.uint8), connectivity=8)
    if n <= 1:
        return None, 0.0, np.zeros_like(mask)
    i = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    area = float(stats[i, cv2.CC_STAT_AREA]) / mask.size
    if area < min_area_fraction:
        return None, area, np.zeros_like(mask)
    x, y, w, h = (int(v) for v in stats[i, :4])
    return (x, y, x + w, y + h), area, np.where(labels == i, 255, 0).astype(np.uint8)


class EmptySceneModel:
    """Per-pixel statistics of the empty scene."""

    def __init__(self, median: np.ndarray, std: np.ndarray, threshold: float = 25.0, k_sigma: float = 4.0) -> None:
        if median.shape != std.shape or median.ndim != 3:
            raise ValueError("median and std must be (H, W, 3)")
        self.median = median.astype(np.float32)
        self.std = std.astype(np.float32)
        self.threshold = threshold
        self.k_sigma = k_sigma
        self._thr = np.maximum(threshold, k_sigma * self.std.max(axis=2))
        self._thr_u8 = np.minimum(self._thr, 255).astype(np.uint8)
        self._median_u8 = np.clip(np.rint(self.median), 0, 255).astype(np.uint8)
        self._grey = self.median.mean(axis=2)

    @classmethod
    def record(cls, frames: list[np.ndarray], **kw) -> EmptySceneModel:
        """Median and spread of a few seconds of the empty scene (>= 3 frames)."""
        if len(frames) < 3:
            raise ValueError("need at least 3 frames of the empty scene")
        shape = frames[0].shape
        if any(f.shape != shape for f in frames):
            raise ValueError("frames of the empty scene differ in size")
        stack = np.stack(frames).astype(np.float32)
        med = np.median(stack, axis=0)
        mad = np.median(np.abs(stack - med), axis=0) * 1.4826
        return cls(med, mad, **kw)

    def save(self, path: Path) -> None:
        np.savez_compressed(path, median=self.median.astype(np.uint8), std=self.std.astype(np.float16),
                            threshold=self.threshold, k_sigma=self.k_sigma)

    @classmethod
    def load(cls, path: Path) -> EmptySceneModel:
        with np.load(path) as z:
            return cls(z["median"], z["std"].astype(np.float32), float(z["threshold"]), float(z["k_sigma"]))

    def mask(self, frame: np.ndarray, exclude: Box | None = None) -> MaskResult:
        """Foreground of ``frame``.  ``exclude`` (the person's last box) is left out of
        the gain estimate so the person's clothes do not bias it."""
        if frame.shape != self.median.shape:
            raise ValueError(f"frame {frame.shape} does not match the background {self.median.shape}")
        gain = self._gain(frame, exclude)
        # uint8 OpenCV arithmetic: ~10x cheaper than float numpy at 640x480.
        bg = cv2.convertScaleAbs(self._median_u8, alpha=gain) if abs(gain - 1.0) > 1e-3 else self._median_u8
        c0, c1, c2 = cv2.split(cv2.absdiff(frame, bg))
        diff = cv2.max(cv2.max(c0, c1), c2)          # numpy's max(axis=2) on uint8 is ~20x slower
        thr = self._thr_u8 if gain <= 1.0 else np.minimum(self._thr * gain, 255).astype(np.uint8)
        raw = np.where(diff > thr, 255, 0).astype(np.uint8)
        m = clean(raw)
        box, area, blob = largest_blob(m)
        return MaskResult(blob, box, area, gain)

    def _gain(self, frame: np.ndarray, exclude: Box | None, step: int = 4) -> float:
        """Median brightness ratio frame / background on a sparse grid, person excluded."""
        f = frame[::step, ::step].astype(np.float32).mean(axis=2)
        b = self._grey[::step, ::step]
        sel = b > 20
        if exclude is not None:
            x0, y0, x1, y1 = (max(0, v) // step for v in exclude)
            sel[y0:y1 + 1, x0:x1 + 1] = False
        if np.count_nonzero(sel) <= 100:
            return 1.0
        return float(np.clip(np.median(f[sel] / b[sel]), 0.25, 4.0))


class AdaptiveBackground:
    """MOG2 (shadows removed) or, when requested and available, bgsegm CNT."""

    def __init__(self, kind: str = "mog2", history: int = 300, var_threshold: float = 16.0) -> None:
        if kind == "cnt" and hasattr(cv2, "bgsegm"):
            self.model: cv2.BackgroundSubtractor = cv2.bgsegm.createBackgroundSubtractorCNT()
        elif kind in ("mog2", "cnt"):
            self.model = cv2.createBackgroundSubtractorMOG2(history=history, varThreshold=var_threshold,
                                                            detectShadows=True)
        else:
            raise ValueError(f"unknown background model {kind!r} (mog2 | cnt)")
        self.kind = kind

    def mask(self, frame: np.ndarray, person_tracked: bool = False) -> MaskResult:
        # -1 = OpenCV's automatic rate; a tracked person gets a 20x slower one.
        rate = 0.0005 if person_tracked else -1.0
        fg = self.model.apply(frame, learningRate=rate)
        raw = np.where(fg == 255, 255, 0).astype(np.uint8)   # 127 = shadow
        m = clean(raw)
        box, area, blob = largest_blob(m)
        return MaskResult(blob, box, area)
