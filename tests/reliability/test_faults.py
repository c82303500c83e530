"""Fault injection on a running daemon (issue 8): every stage SIGKILLed in turn is
back within 1 s while the stream keeps going (held / degraded frames meanwhile); slow
and many subscribers do not slow the pipeline; a stalled camera does not slow the
upper body."""
import os
import signal
import time

import numpy as np
import pytest
import zmq

import harness
from virtooair.protocol import v1

pytestmark = pytest.mark.timeout(240)
RESTART_BUDGET_S = 1.0


def _pids(sub: harness.Subscriber) -> dict[str, int]:
    for _ in range(30):
        _, st = sub.frames(0.2)
        if st and all(s["pid"] for s in st[-1].stages.values()):
            return {k: s["pid"] for k, s in st[-1].stages.items()}
    raise AssertionError("no status frame with all stage pids")


def _good(f: v1.PoseFrame, stage: str) -> bool:
    """Does this frame show the killed stage's own work again?"""
    if f.flags & (v1.Flag.STALE_INPUT | v1.Flag.DEGRADED):
        return False
    if stage == "upper_body":
        return bool((f.src == v1.JointSource.LEARNED_IK).any() or (f.src == v1.JointSource.CCD).any())
    return True


def test_each_stage_killed_recovers_within_1s_and_stream_never_stops(daemon):
    d = daemon()
    sub = harness.Subscriber(d.zmq_port)
    try:
        assert sub.wait_first(30), d.log()
        time.sleep(1.0)
        pids = _pids(sub)
        assert {"tracking", "upper_body", "fusion"} <= set(pids), pids
        report = {}
        for stage in ("tracking", "upper_body", "fusion"):
            sub.frames(0.3)
            t_kill = time.monotonic()
            os.kill(pids[stage], signal.SIGKILL)
            recovered, degraded_seen = None, 0
            while time.monotonic() - t_kill < 10 and recovered is None:
                p, _ = sub.frames(0.02)
                for f in p:
                    if _good(f, stage):
                        recovered = time.monotonic() - t_kill
                        break
                    degraded_seen += 1
            assert recovered is not None, f"{stage} never came back\n{d.log()}"
            report[stage] = (recovered, degraded_seen)
            sub.frames(1.0)
            pids = _pids(sub)
        print("recovery", report)
        for stage, (t, n) in report.items():
            assert t <= RESTART_BUDGET_S, f"{stage} took {t:.2f} s to recover"
        # while the tracking or upper-body process was down, clients still got frames
        assert report["tracking"][1] > 0 and report["upper_body"][1] > 0
    finally:
        sub.close()
    d.stop()
    assert d.proc.returncode == 0 and d.segments() == []


def _latencies(sub: harness.Subscriber, seconds: float) -> np.ndarray:
    p, _ = sub.frames(seconds)
    lat = np.array([(f.t_pub - f.t_sample) / 1e6 for f in p if not f.flags & v1.Flag.STALE_INPUT])
    assert lat.size > 0.8 * 90 * seconds
    return lat


def test_slow_and_many_subscribers_do_not_slow_the_pipeline(daemon):
    d = daemon()
    sub = harness.Subscriber(d.zmq_port)
    ctx = zmq.Context()
    extra: list[zmq.Socket] = []

    def attach() -> None:  # ten subscribers, none of which ever reads
        for _ in range(10):
            s = ctx.socket(zmq.SUB)
            s.setsockopt(zmq.RCVHWM, 10)
            s.setsockopt(zmq.SUBSCRIBE, b"")
            s.setsockopt(zmq.LINGER, 0)
            s.connect(f"tcp://127.0.0.1:{d.zmq_port}")
            extra.append(s)

    def detach() -> None:
        while extra:
            extra.pop().close(0)

    try:
        assert sub.wait_first(30), d.log()
        time.sleep(1.0)
        # alternate windows (A B A B) so drift of this shared machine hits both sides alike
        base, loaded = [], []
        for _ in range(2):
            base.append(_latencies(sub, 3.0))
            attach()
            time.sleep(0.5)
            loaded.append(_latencies(sub, 3.0))
            detach()
            time.sleep(0.5)
        b, l_ = float(np.percentile(np.concatenate(base), 99)), float(np.percentile(np.concatenate(loaded), 99))
        print(f"sample->publish p99: {b:.3f} ms alone, {l_:.3f} ms with 10 stuck subscribers")
        # within 10 % of the baseline, plus 0.3 ms for this shared machine's jitter
        assert l_ <= 1.10 * b + 0.3
    finally:
        detach()
        ctx.term()
        sub.close()


def test_camera_stall_keeps_upper_body_at_full_rate(daemon, tmp_path):
    import cv2
    video = tmp_path / "v.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 480))
    rng = np.random.default_rng(0)
    for _ in range(30):
        w.write(rng.integers(0, 255, (480, 640, 3), dtype=np.uint8))
    w.release()
    d = daemon("--set", "camera.enabled=true", "--set", 'camera.source="video"',
               "--set", f'camera.video_path="{video}"')
    sub = harness.Subscriber(d.zmq_port)
    try:
        assert sub.wait_first(30), d.log()
        time.sleep(3.0)
        pids = _pids(sub)
        os.kill(pids["camera"], signal.SIGSTOP)  # the camera process hangs (driver stall)
        try:
            sub.frames(0.5)
            p, _ = sub.frames(3.0)
        finally:
            os.kill(pids["camera"], signal.SIGCONT)
        fresh = [f for f in p if not f.flags & v1.Flag.STALE_INPUT]
        assert len(fresh) >= 0.9 * 90 * 3.0, len(fresh)
        assert all((f.src == v1.JointSource.LEARNED_IK).any() or (f.src == v1.JointSource.CCD).any()
                   for f in fresh[-50:])
        assert all(f.flags & v1.Flag.LEGS_FALLBACK for f in fresh[-50:])
    finally:
        sub.close()
