"""Camera-side per-frame costs at 640 x 480: BlazePose detector and landmark model
(ONNX Runtime, 1 and 2 intra-op threads; 1 thread is the baseline), the whole
tracking-path step (crop -> landmarks -> heatmap refinement -> back-projection),
the leg solver, frame-quality and background masks; then the
landmark inference and tracking step of each pose model (legs.model), 1 thread, timed
in turns so that the machine's load drifts alike for all three (full is the baseline),
and each int8 encoding found (``int8_files``: models/, or the converter's work folder
.cache/blazepose after ``models/convert_blazepose.py --int8``) against its float model in
the same turns.

The frame is the bus.jpg photograph when tests have fetched it (.cache/test-assets),
else a synthetic frame — inference cost does not depend on the content.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import cv2
import numpy as np

from . import BenchOptions, Result

GROUP = "vision (640x480)"
_PHOTO = Path(__file__).resolve().parents[3] / ".cache" / "test-assets" / "bus.jpg"


def _frame() -> np.ndarray:
    img = cv2.imread(str(_PHOTO)) if _PHOTO.is_file() else None
    if img is None:
        rng = np.random.default_rng(0)
        img = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    # Letterbox the portrait photo into a 640x480 webcam frame.
    h, w = img.shape[:2]
    s = 480 / h
    small = cv2.resize(img, (int(w * s), 480), interpolation=cv2.INTER_AREA)
    out = np.zeros((480, 640, 3), np.uint8)
    x0 = (640 - small.shape[1]) // 2
    out[:, x0:x0 + small.shape[1]] = small
    return out


def _time(fn, n: int, warmup: int = 3) -> np.ndarray:
    for _ in range(warmup):
        fn()
    out = np.empty(n)
    for i in range(n):
        t = time.perf_counter()
        fn()
        out[i] = (time.perf_counter() - t) * 1e3
    return out


def _interleaved(fns: dict[str, Callable[[], object]], n: int, warmup: int = 3) -> dict[str, np.ndarray]:
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    out = {k: np.empty(n) for k in fns}
    for i in range(n):
        for k, fn in fns.items():
            t = time.perf_counter()
            fn()
            out[k][i] = (time.perf_counter() - t) * 1e3
    return out


def int8_files() -> dict[str, Path]:
    """Int8 landmark models to time: models/ first, else the converter's work folder."""
    from ..camera_legs.vision.blazepose import LANDMARK_MODELS, landmark_file
    from ..model_files import models_dir
    out = {}
    for m in LANDMARK_MODELS:
        name = landmark_file(m + "_int8")
        for d in (models_dir(), _PHOTO.parents[1] / "blazepose"):
            if (d / name).is_file():
                out[m] = d / name
                break
    return out


def per_model(frame: np.ndarray, n: int) -> list[Result]:
    """Landmark inference and tracking step of lite / full / heavy on the same frame and ROI."""
    from ..camera_legs.vision.blazepose import LANDMARK_MODELS, BlazePose
    from ..camera_legs.vision.roi import RotatedRect
    from ..camera_legs.vision.roi_tracker import RoiTracker

    group = f"{GROUP}, per pose model (legs.model), 1 thread"
    models = {m: BlazePose(intra_op_threads=1, model=m) for m in LANDMARK_MODELS}
    dets = models["full"].detect(frame)
    roi = models["full"].roi_from_detection(dets[0]) if dets else RotatedRect(320, 240, 400, 400)
    inputs = {m: bp.landmark_input(frame, roi)[0] for m, bp in models.items()}
    trackers = {m: RoiTracker(bp) for m, bp in models.items()}
    for t in trackers.values():
        t.step(frame)
    from ..camera_legs.vision.blazepose import _session
    int8 = {m + "_int8": _session(p, 1) for m, p in int8_files().items()}
    runs: dict[str, Callable[[], object]] = {
        m: partial(bp.landmarker.run, None, {"input_1": inputs[m]}) for m, bp in models.items()}
    runs.update({m: partial(sess.run, None, {"input_1": inputs[m.removesuffix("_int8")]}) for m, sess in int8.items()})
    lmk = _interleaved(runs, n)
    step = _interleaved({m: partial(t.step, frame) for m, t in trackers.items()}, n)
    out = []
    for m in LANDMARK_MODELS:
        base = None if m == "full" else "full"
        out.append(Result(group, f"landmark inference, {m}", "ms", lmk[m],
                          baseline=None if base is None else f"landmark inference, {base}"))
    for m in int8:
        out.append(Result(group, f"landmark inference, {m}", "ms", lmk[m],
                          baseline=f"landmark inference, {m.removesuffix('_int8')}",
                          target="p50 <= 11 ms (issue 29)" if m == "full_int8" else "",
                          target_ok=bool(np.median(lmk[m]) <= 11.0) if m == "full_int8" else None,
                          extra={"file": str(int8_files()[m.removesuffix("_int8")])}))
    for m in LANDMARK_MODELS:
        base = None if m == "full" else "full"
        out.append(Result(group, f"tracking step (landmarks+post), {m}", "ms", step[m],
                          baseline=None if base is None else f"tracking step (landmarks+post), {base}",
                          extra={"source": trackers[m].step(frame).source}))
    return out


def run(opts: BenchOptions) -> list[Result]:
    from ..camera_legs import solver
    from ..camera_legs.vision.background import AdaptiveBackground, EmptySceneModel
    from ..camera_legs.vision.blazepose import BlazePose
    from ..camera_legs.vision.frame_quality import FrameQuality
    from ..camera_legs.vision.roi_tracker import RoiTracker

    n = 20 if opts.quick else max(50, min(300, opts.samples // 10))
    frame = _frame()
    results: list[Result] = []
    for threads in (1, 2):
        bp = BlazePose(intra_op_threads=threads)
        tag = f"{threads} thread{'s' if threads > 1 else ''}"
        det_x, _ = bp.detector_input(frame)
        dets = bp.detect(frame)
        if not dets:
            from ..camera_legs.vision.roi import RotatedRect
            roi = RotatedRect(320, 240, 400, 400)
        else:
            roi = bp.roi_from_detection(dets[0])
        lmk_x, _ = bp.landmark_input(frame, roi)
        base = None if threads == 1 else "1 thread"
        results += [
            Result(GROUP, f"detector inference, {tag}", "ms",
                   _time(lambda bp=bp, x=det_x: bp.detector.run(None, {"input_1": x}), n),
                   baseline=None if threads == 1 else "detector inference, 1 thread"),
            Result(GROUP, f"detector + decode + NMS, {tag}", "ms", _time(lambda bp=bp: bp.detect(frame), n),
                   baseline=None if threads == 1 else "detector + decode + NMS, 1 thread"),
            Result(GROUP, f"landmark inference, {tag}", "ms",
                   _time(lambda bp=bp, x=lmk_x: bp.landmarker.run(None, {"input_1": x}), n),
                   baseline=None if threads == 1 else "landmark inference, 1 thread"),
        ]
        tracker = RoiTracker(bp)
        tracker.step(frame)
        step = _time(lambda tracker=tracker: tracker.step(frame), n)
        results.append(Result(GROUP, f"tracking step (landmarks+post), {tag}", "ms", step,
                              target="p50 <= 25 ms (frame -> legs budget)",
                              target_ok=bool(np.median(step) <= 25.0),
                              baseline=None if base is None else "tracking step (landmarks+post), 1 thread",
                              extra={"source": tracker.step(frame).source}))
    res = bp.landmarks(frame, roi)
    results.append(Result(GROUP, "leg solver (1 frame)", "ms",
                          _time(lambda: solver.solve(res.world, res.visibility), n * 5)))
    fq = FrameQuality()
    results.append(Result(GROUP, "frame quality check", "ms", _time(lambda: fq.check(frame), n * 5)))
    empty = EmptySceneModel.record([frame, frame, frame])
    results.append(Result(GROUP, "empty-scene mask + morphology + blob", "ms", _time(lambda: empty.mask(frame), n)))
    mog = AdaptiveBackground()
    results.append(Result(GROUP, "MOG2 mask + morphology + blob", "ms", _time(lambda: mog.mask(frame), n)))
    return results + per_model(frame, n)
