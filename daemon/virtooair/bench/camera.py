"""Camera frame arrival -> legs published at 640x480, 30 fps, with the whole pipeline
running (tracking, upper body, camera, legs, fusion): a real daemon fed by a video
file of a real photograph (bus.jpg, as `make test-assets` fetches it for the tests) or, offline, of
noise (no person: measures the detector path).  Latencies come from the daemon's own
histograms (quantiles interpolated within buckets, as Prometheus does), rates and CPU
from /metrics."""
from __future__ import annotations

import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

from . import BenchOptions, Result
from .pipeline import start_daemon, stop_daemon

ASSETS = Path(__file__).resolve().parents[3] / ".cache" / "test-assets"


def _photo(cache: Path = ASSETS) -> np.ndarray | None:
    """bus.jpg as `make test-assets` leaves it (models/convert_blazepose.py --test-assets,
    which is run here when it is missing); None offline."""
    import cv2
    out = cache / "bus.jpg"
    if not out.is_file():
        script = Path(__file__).resolve().parents[3] / "models" / "convert_blazepose.py"
        try:
            subprocess.run([sys.executable, str(script), "--test-assets", str(cache)], check=True, timeout=300,
                           capture_output=True)
        except (subprocess.SubprocessError, OSError):
            return None
    return cv2.imread(str(out)) if out.is_file() else None


def make_video(path: Path, seconds: float = 4.0) -> str:
    import cv2
    img = _photo()
    rng = np.random.default_rng(0)
    if img is not None:
        s = 480 / img.shape[0]
        small = cv2.resize(img, (int(img.shape[1] * s), 480), interpolation=cv2.INTER_AREA)
        base = np.full((480, 640, 3), 90, np.uint8)
        base[:, :small.shape[1]] = small
        what = "real photograph (bus.jpg)"
    else:
        base = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
        what = "noise (no person; photograph unavailable offline)"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (640, 480))
    for _ in range(int(30 * seconds)):
        w.write(np.clip(base.astype(int) + rng.integers(-4, 5, base.shape), 0, 255).astype(np.uint8))
    w.release()
    return what


def _scrape(port: int) -> dict:
    from prometheus_client.parser import text_string_to_metric_families
    body = urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=5).read().decode()
    return {f.name: f for f in text_string_to_metric_families(body)}


def _hist(m: dict, name: str, stage: str) -> tuple[list[float], list[float], float]:
    edges, counts, total = [], [], 0.0
    for s in m[name].samples:
        if s.labels.get("stage") != stage:
            continue
        if s.name.endswith("_bucket"):
            edges.append(float(s.labels["le"]))
            counts.append(s.value)
        elif s.name.endswith("_count"):
            total = s.value
    return edges, counts, total


def quantile(edges: list[float], cum: list[float], q: float) -> float:
    """histogram_quantile: linear interpolation inside the bucket holding quantile q."""
    total = cum[-1] if cum else 0.0
    if total <= 0:
        return float("nan")
    rank = q * total
    prev_edge, prev = 0.0, 0.0
    for e, c in zip(edges, cum, strict=True):
        if c >= rank:
            if e == float("inf"):
                return prev_edge
            return prev_edge + (e - prev_edge) * (rank - prev) / max(c - prev, 1e-12)
        prev_edge, prev = e, c
    return edges[-2]


def _delta(a, b):
    return [y - x for x, y in zip(a, b, strict=True)]


def _measure(video: Path, secs: float, threads: int, nice: int, model: str | None = None,
             devices: list[Path] | None = None) -> tuple[dict, dict, float]:
    """Metrics before and after ``secs`` of a daemon on ``video`` (or one camera per
    file of ``devices``), with pose model ``model`` (None: the configured default)."""
    # a given model is measured as such: its frame budget off (it would step to another model)
    pose_model = [] if model is None else ["--set", f'legs.model="{model}"', "--set", "legs.adapt=false"]
    cams = ["--set", f'camera.video_path="{video}"'] if devices is None else \
        ["--set", "camera.devices=[" + ", ".join(f'"{d}"' for d in devices) + "]"]
    proc, _, mport, _ = start_daemon(["--set", "camera.enabled=true", "--set", 'camera.source="video"',
                                      *cams, "--set", f"legs.threads={threads}",
                                      "--set", f"camera.nice={nice}", "--set", f"legs.nice={nice}",
                                      "--set", "source.synthetic.ground_truth=false", *pose_model])  # as a real Vive
    try:
        time.sleep(6.0)  # models loaded, extrinsics warming up
        m0, t0 = _scrape(mport), time.monotonic()
        time.sleep(secs)
        m1, t1 = _scrape(mport), time.monotonic()
    finally:
        stop_daemon(proc)
    return m0, m1, t1 - t0


def _quantiles(m0: dict, m1: dict, hist: str, stage: str) -> tuple[dict, int]:
    # Edges from the later scrape: on a loaded machine the first may precede the first sample.
    _, c0, _ = _hist(m0, hist, stage)
    e, c1, _ = _hist(m1, hist, stage)
    cum = _delta(c0, c1) if c0 else c1
    q = {k: quantile(e, cum, k / 100) * 1e3 for k in (50, 90, 99, 100)}
    return q, int(cum[-1]) if cum else 0


def capture_decode(video: Path, n: int) -> list[Result]:
    """The capture stage's per-frame decode, in this process on the bench video: the
    compressed MJPG frame decoded by libjpeg-turbo (what sources/driver_video and
    driver_camera do) against OpenCV's FFmpeg path decoding and converting it (before),
    interleaved frame by frame."""
    import cv2

    from ..sources.driver_video import VideoFileSource
    group = "camera capture 640x480 MJPG, one frame read + decoded, 1 thread"
    ffmpeg = cv2.VideoCapture(str(video))
    ours = VideoFileSource(video, loop=True)
    ours.open()
    ts: dict[str, list[float]] = {"ffmpeg": [], "ours": []}
    for _ in range(n):
        t = time.perf_counter()
        ok, _img = ffmpeg.read()
        ts["ffmpeg"].append((time.perf_counter() - t) * 1e3)
        if not ok:
            ffmpeg.set(cv2.CAP_PROP_POS_FRAMES, 0)
        t = time.perf_counter()
        ours.read()
        ts["ours"].append((time.perf_counter() - t) * 1e3)
    ffmpeg.release()
    ours.close()
    base = "FFmpeg decode + convert (OpenCV's default, before)"
    return [Result(group, base, "ms", np.array(ts["ffmpeg"])),
            Result(group, "compressed frame + libjpeg-turbo decode (sources/driver_video)", "ms",
                   np.array(ts["ours"]), baseline=base)]


def run(opts: BenchOptions) -> list[Result]:
    """The whole daemon (devices-only samples, as from a real Vive) as configured by
    default — legs on 1 intra-op thread, camera and legs processes at niceness +10 —
    then with the camera processes at normal priority, then on 2 threads, then the default
    with each pose model (``per_model``): same video, same run."""
    secs = 8.0 if opts.quick else max(opts.seconds, 15.0)
    out = []
    with tempfile.TemporaryDirectory() as d:
        video = Path(d) / "person.avi"
        what = make_video(video)
        out += capture_decode(video, 90 if opts.quick else 300)
        for threads, nice in ((1, 10), (1, 0), (2, 10)):
            out += _one(video, secs, threads, nice, what)
        out += per_model(video, secs, what)
        out += two_cameras(video, secs, what)
    return out


def per_model(video: Path, secs: float, what: str) -> list[Result]:
    """The default configuration (1 thread, nice +10) with each pose model (legs.model),
    one daemon after the other on the same video."""
    from ..camera_legs.vision.blazepose import LANDMARK_MODELS
    out = []
    for model in LANDMARK_MODELS:
        out += _one(video, secs, 1, 10, what, model)
    return out


def two_cameras(video: Path, secs: float, what: str) -> list[Result]:
    """One camera, then two (``camera.devices``, the same video twice), as configured by
    default, in the same run: sustained legs estimates per second of each camera, total
    daemon CPU, and the 90 Hz path's p99 beside one camera's."""
    import shutil
    second = video.with_name(video.stem + "-1" + video.suffix)
    shutil.copyfile(video, second)
    g = f"two cameras 640x480 @ 30 fps each, whole daemon running, defaults ({what})"
    out: list[Result] = []
    p99 = {}
    for n, devices in ((1, [video]), (2, [video, second])):
        m0, m1, dt = _measure(video, secs, 1, 10, devices=devices)
        q, count = _quantiles(m0, m1, "virtooair_publish_latency_seconds", "fusion")
        p99[n] = q[99]
        name = f"{n} camera(s): tracker sample -> published"
        out.append(Result(g, name, "ms", np.array([]), baseline="1 camera(s): tracker sample -> published"
                          if n == 2 else None, target="p99 within +0.5 ms of 1 camera" if n == 2 else "",
                          target_ok=(q[99] <= p99[1] + 0.5) if n == 2 else None,
                          extra={"quantiles": {"n": count, "median": q[50], "p90": q[90], "p99": q[99],
                                               "max": q[100], "mean": float("nan")},
                                 "note": "quantiles interpolated within the daemon's histogram buckets"}))
        for cam in range(n):
            fps = _per_camera_rate(m0, m1, "virtooair_camera_legs_frames", cam) / dt
            out.append(Result(g, f"{n} camera(s): camera {cam} legs estimates per second", "fps", np.array([fps]),
                              target=">= 25 fps each" if n == 2 else "", target_ok=(fps >= 25.0) if n == 2 else None,
                              extra={"camera_fps": _per_camera_rate(m0, m1, "virtooair_camera_frames", cam) / dt}))
        out.append(Result(g, f"{n} camera(s): CPU whole daemon", "%", np.array([100 * _total_cpu(m0, m1) / dt])))
    return out


def _per_camera_rate(m0: dict, m1: dict, family: str, cam: int) -> float:
    def val(m):
        return next((s.value for s in m[family].samples if s.labels.get("camera") == str(cam)
                     and s.name.endswith("_total")), 0.0) if family in m else 0.0
    return val(m1) - val(m0)


def _total_cpu(m0: dict, m1: dict) -> float:
    """CPU seconds of every daemon process (supervisor and stages) between the scrapes."""
    def val(m):
        return sum(s.value for s in m["virtooair_process_cpu_seconds"].samples if s.name.endswith("_total"))
    return val(m1) - val(m0)


def _one(video: Path, secs: float, threads: int, nice: int, what: str, model: str | None = None) -> list[Result]:
    m0, m1, dt = _measure(video, secs, threads, nice, model)
    out = []
    g = (f"camera pipeline 640x480 @ 30 fps, whole daemon running, legs on {threads} thread(s), "
         f"camera processes nice +{nice}{'' if model is None else f', legs.model={model}, legs.adapt=false'} ({what})")
    base = ""
    for hist, stage, label in (("virtooair_camera_latency_seconds", "fusion", "camera frame -> legs published"),
                               ("virtooair_stage_latency_seconds", "legs", "camera frame -> legs estimate"),
                               ("virtooair_publish_latency_seconds", "fusion", "tracker sample -> published")):
        q, n = _quantiles(m0, m1, hist, stage)
        target = {"camera frame -> legs published": "p50 <= 25 ms",
                  "tracker sample -> published": "p99 <= 1 ms"}.get(label, "")
        ok = None
        if target:
            ok = q[50] <= 25.0 if "legs" in label else q[99] <= 1.0
        out.append(Result(g, label + base, "ms", np.array([]), target=target, target_ok=ok,
                          extra={"quantiles": {"n": n, "median": q[50], "p90": q[90], "p99": q[99], "max": q[100],
                                               "mean": float("nan")},
                                 "note": "quantiles interpolated within the daemon's histogram buckets"}))

    def rate(stage: str, counter: str) -> float:
        def val(m):
            return next((s.value for s in m[counter].samples if s.labels.get("stage") == stage
                         and s.name.endswith("_total")), 0.0)
        return (val(m1) - val(m0)) / dt

    def cpu(proc_label: str) -> float:
        def val(m):
            return next((s.value for s in m["virtooair_process_cpu_seconds"].samples
                         if s.labels.get("process") == proc_label and s.name.endswith("_total")), 0.0)
        return 100 * (val(m1) - val(m0)) / dt

    legs_fps = rate("legs", "virtooair_stage_frames_out")
    cam_fps = rate("camera", "virtooair_stage_frames_out")
    out.append(Result(g, "legs estimates per second", "fps", np.array([legs_fps]), target=">= 30 fps sustained",
                      target_ok=legs_fps >= 29.0, extra={"camera_fps": cam_fps}))
    for p in ("camera", "legs", "fusion", "upper_body", "tracking"):
        out.append(Result(g, f"CPU {p}", "%", np.array([cpu(p)])))
    return out
