"""The legs stage's frame budget in a real daemon: a camera faster than any pose model can
follow (240 fps of noise: the person detector runs on every frame) makes the legs stage
step down, visibly in the status frame and in /metrics, and its estimates keep coming.
(The stepping logic itself: tests/camera_legs/test_adapt.py.)"""
import time
import urllib.request

import cv2
import harness
import numpy as np
import pytest
from virtooair.camera_legs.adapt import ladder

pytestmark = pytest.mark.timeout(150)


def _metric(port: int, name: str) -> list[tuple[dict, float]]:
    from prometheus_client.parser import text_string_to_metric_families
    body = urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=5).read().decode()
    return [(s.labels, s.value) for f in text_string_to_metric_families(body) for s in f.samples if s.name == name]


def test_a_camera_too_fast_for_the_pose_model_steps_the_budget_down(daemon, tmp_path):
    video = tmp_path / "fast.avi"
    rng = np.random.default_rng(0)
    w = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"MJPG"), 240.0, (160, 120))
    for _ in range(240):
        w.write(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8))
    w.release()
    d = daemon("--set", "camera.enabled=true", "--set", 'camera.source="video"', "--set",
               f'camera.video_path="{video}"', "--set", "camera.width=160", "--set", "camera.height=120",
               "--set", "camera.fps=240", "--set", "legs.nice=0", "--set", "camera.nice=0")
    rungs = {r.describe() for r in ladder("full", 240.0, 10.0)}
    sub = harness.Subscriber(d.zmq_port)
    seen: set[str] = set()
    try:
        assert sub.wait_first(60), d.log()
        end = time.monotonic() + 60
        while time.monotonic() < end and not any("lite" in b for b in seen):
            _, statuses = sub.frames(1.0)
            seen |= {s.stages["legs"]["budget"] for s in statuses if "budget" in s.stages.get("legs", {})}
    finally:
        sub.close()
    assert seen and seen <= rungs, (seen, d.log())
    assert any("lite" in b for b in seen), (seen, d.log())       # stepped down to the lighter model
    steps = {lab["direction"]: v for lab, v in _metric(d.metrics_port, "virtooair_legs_budget_steps_total")
             if lab["stage"] == "legs"}
    assert steps["down"] >= 2, steps                                # background off, then lite
    rung = [v for lab, v in _metric(d.metrics_port, "virtooair_legs_budget_rung") if lab["stage"] == "legs"]
    assert rung and rung[0] >= 1
    out0 = [v for lab, v in _metric(d.metrics_port, "virtooair_stage_frames_out_total") if lab["stage"] == "legs"]
    time.sleep(2.0)
    out1 = [v for lab, v in _metric(d.metrics_port, "virtooair_stage_frames_out_total") if lab["stage"] == "legs"]
    assert out1[0] > out0[0], d.log()                               # never frozen
    assert "frame budget: down to" in d.log()
