"""Camera -> legs -> fusion in the real daemon, fed by a video file made from a real
photograph (fetched at test time, see tests/camera_legs/vision/conftest.py), and bad video."""
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

import harness
from virtooair.core import smpl
from virtooair.protocol import v1

from camera_legs.vision.conftest import fetch_bus_photo

pytestmark = pytest.mark.timeout(180)
LEG = list(smpl.LOWER_BODY)


def _video(path: Path, frames: list[np.ndarray], fps: float = 30.0) -> Path:
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (640, 480))
    assert w.isOpened()
    for f in frames:
        w.write(f)
    w.release()
    return path


def _letterbox(img: np.ndarray) -> np.ndarray:
    s = 480 / img.shape[0]
    small = cv2.resize(img, (int(img.shape[1] * s), 480), interpolation=cv2.INTER_AREA)
    out = np.full((480, 640, 3), 90, np.uint8)
    out[:, :small.shape[1]] = small
    return out


# The legs process runs at niceness +10: on a loaded machine its models load and its first
# estimate arrive late, so the tests wait for the state they check (up to this long)
# instead of a fixed time.
SETTLE_S = 90.0


def _bad_frames(d: "harness.Daemon") -> float:
    """virtooair_camera_frames_bad_total of the legs stage (0 until it has judged a frame)."""
    import urllib.request
    body = urllib.request.urlopen(f"http://127.0.0.1:{d.metrics_port}/metrics", timeout=5).read().decode()
    for line in body.splitlines():
        if line.startswith('virtooair_camera_frames_bad_total{stage="legs"}'):
            return float(line.split()[-1])
    return 0.0


def _run(tmp_path, video: Path, seconds: float, settled=lambda f: True,
         daemon_settled=lambda d: True) -> tuple[list[v1.PoseFrame], list[v1.PoseFrame], str, "harness.Daemon"]:
    """Frames of ``seconds`` after the first frame for which ``settled`` holds (and the
    daemon, for ``daemon_settled``), preceded by the frames seen while waiting for it."""
    d = harness.start(tmp_path, "--set", "camera.enabled=true", "--set", "camera.source=\"video\"",
                      "--set", f"camera.video_path=\"{video}\"")
    sub = harness.Subscriber(d.zmq_port)
    try:
        assert sub.wait_first(30), d.log()
        deadline = time.monotonic() + SETTLE_S
        waited: list[v1.PoseFrame] = []
        while time.monotonic() < deadline:
            got, _ = sub.frames(0.2)
            waited += got
            if any(settled(f) for f in got) and daemon_settled(d):
                break
        poses, _ = sub.frames(seconds)
    finally:
        sub.close()
        d.stop()
    return waited, poses, d.log(), d


def test_real_photo_video_drives_the_legs(tmp_path):
    p = fetch_bus_photo()          # fails when `make test-assets` has not run
    base = _letterbox(cv2.imread(str(p)))
    rng = np.random.default_rng(0)
    frames = [np.clip(base.astype(int) + rng.integers(-4, 5, base.shape), 0, 255).astype(np.uint8)
              for _ in range(60)]
    # settled: a frame whose legs all come from a fresh camera estimate (on a loaded machine
    # the nice +10 legs process can take many seconds to deliver one in time)
    waited, poses, log, d = _run(tmp_path, _video(tmp_path / "person.avi", frames), 3.0,
                                 settled=lambda f: bool(f.flags & v1.Flag.PERSON_VISIBLE)
                                 and bool((f.src[LEG] == v1.JointSource.CAMERA).all()))
    harness.assert_flowing(poses, 3.0)
    every = waited + poses
    cam = [f for f in every if f.flags & v1.Flag.CAMERA_OK]
    assert cam, "no frame says the camera is OK\n" + log
    seen = [f for f in every if f.flags & v1.Flag.PERSON_VISIBLE]
    assert seen, log
    assert any((f.src[LEG] == v1.JointSource.CAMERA).all() for f in seen), log
    assert d.proc.returncode == 0 and d.segments() == []


def test_black_video_degrades_to_stance_without_crashing(tmp_path):
    frames = [np.zeros((480, 640, 3), np.uint8)] * 30
    _, poses, log, d = _run(tmp_path, _video(tmp_path / "black.avi", frames), 2.0,
                         daemon_settled=lambda d: _bad_frames(d) > 0)   # the legs stage judged frames
    harness.assert_flowing(poses, 2.0)
    assert all(not f.flags & v1.Flag.CAMERA_OK for f in poses[-50:])
    assert all(f.flags & v1.Flag.LEGS_FALLBACK for f in poses[-50:])
    assert "Traceback" not in log, log
    assert d.proc.returncode == 0


def test_camera_commands_record_background_and_probe(tmp_path):
    import subprocess
    import sys
    from virtooair.camera_legs.vision.background import EmptySceneModel
    video = _video(tmp_path / "empty.avi", [np.full((480, 640, 3), 100, np.uint8)] * 20)
    common = ["--set", 'camera.source="video"', "--set", f'camera.video_path="{video}"']
    out = tmp_path / "bg.npz"
    r = subprocess.run([sys.executable, "-m", "virtooair", "camera", "background", "--delay", "0",
                        "--out", str(out), *common], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    m = EmptySceneModel.load(out)
    assert m.median.shape == (480, 640, 3)
    r = subprocess.run([sys.executable, "-m", "virtooair", "camera", "probe", *common],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "640x480" in r.stdout, r.stdout + r.stderr
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "virtooair", "camera", "probe", "--seconds", "1",
                        "--set", 'camera.device="/dev/video99"'], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "not present" in r.stdout + r.stderr
    assert time.monotonic() - t0 < 30
