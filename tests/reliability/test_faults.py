"""Fault injection on a running daemon (issue 8): every stage SIGKILLed in turn comes
back while the stream keeps going (held / degraded frames meanwhile, or the fusion
stage's standby taking over); slow and many
subscribers do not block the pipeline; a stalled camera does not stall the upper body.

Only what cannot flake on a loaded machine is asserted here (recovery happens, no seq
gaps, no stall, no frame older than a bound); how fast (restart time, latency with and
without stuck subscribers, frame rate during a camera stall) is measured by
`make bench` (bench/faults.py, bench/subscribers.py).
"""
import os
import signal
import time

import numpy as np
import pytest
import zmq

import harness
from virtooair.bench.subscribers import attach_stuck
from virtooair.protocol import v1

pytestmark = pytest.mark.timeout(240)
RECOVERY_LIMIT_S = 10.0  # a stage that is not back by then is not coming back


def _good(f: v1.PoseFrame, stage: str, t_kill_ns: int) -> bool:
    """Does this frame show the killed stage's own work again?  Only a sample taken after
    the kill counts: frames already queued (rings, ZeroMQ) when it died say nothing."""
    if f.t_sample <= t_kill_ns or f.flags & (v1.Flag.STALE_INPUT | v1.Flag.DEGRADED):
        return False
    if stage in ("upper_body", "fusion"):      # fusion solves the upper body (merged topology)
        return bool((f.src == v1.JointSource.LEARNED_IK).any() or (f.src == v1.JointSource.CCD).any())
    return True


def test_each_stage_killed_recovers_and_stream_never_stops(daemon):
    d = daemon()
    sub = harness.Subscriber(d.zmq_port)
    try:
        assert sub.wait_first(30), d.log()
        time.sleep(1.0)
        pids = harness.stage_pids(sub)
        # merged topology (the default): the upper body runs inside fusion, which has a standby
        assert {"tracking", "fusion"} <= set(pids) and "upper_body" not in pids, pids
        report = {}
        for stage in ("tracking", "fusion"):
            before, _ = sub.frames(0.3)
            t_kill, t_kill_ns = time.monotonic(), time.monotonic_ns()
            os.kill(pids[stage], signal.SIGKILL)
            recovered, degraded_seen, seen = None, 0, []
            while time.monotonic() - t_kill < RECOVERY_LIMIT_S and recovered is None:
                p, _ = sub.frames(0.02)
                seen += p
                for f in p:
                    if _good(f, stage, t_kill_ns):
                        recovered = time.monotonic() - t_kill
                        break
                    degraded_seen += 1
            assert recovered is not None, f"{stage} never came back\n{d.log()}"
            report[stage] = (recovered, degraded_seen, harness.longest_silence_s(before[-1:] + seen))
            sub.frames(1.0)
            pids = harness.stage_pids(sub)
        print("recovery (s, degraded frames, longest silence s)", report)
        # while the tracking process was down, clients got held frames; the fusion process
        # (upper body + publisher) was replaced by its standby: in both cases no stall
        assert report["tracking"][1] > 0
        for stage in ("tracking", "fusion"):
            assert report[stage][2] <= harness.STALL_S, (stage, report[stage])
    finally:
        sub.close()
    d.stop()
    assert d.proc.returncode == 0 and d.segments() == []


def _check_window(sub: harness.Subscriber, seconds: float) -> None:
    """The good subscriber's view: every seq number, no stall, no frame older than the stall bound."""
    p, _ = sub.frames(seconds)
    harness.assert_flowing(p, seconds)
    fresh = [f for f in p if not f.flags & v1.Flag.STALE_INPUT]
    assert fresh, "only held frames: the pipeline stopped"
    oldest = max((f.t_pub - f.t_sample) / 1e9 for f in fresh)
    assert oldest <= harness.STALL_S, f"a frame published {oldest:.3f} s after its sample"


def test_slow_and_many_subscribers_never_block_the_pipeline(daemon):
    d = daemon()
    sub = harness.Subscriber(d.zmq_port)
    ctx = zmq.Context()
    stuck: list[zmq.Socket] = []

    try:
        assert sub.wait_first(30), d.log()
        time.sleep(1.0)
        _check_window(sub, 2.0)
        stuck += attach_stuck(ctx, d.zmq_port, 10)  # ten subscribers, none of which ever reads
        _check_window(sub, 4.0)  # publishing goes on for the good one while they are stuck
    finally:
        for s in stuck:
            s.close(0)
        ctx.term()
        sub.close()
    assert d.proc.poll() is None, d.log()


def test_camera_stall_does_not_stall_the_upper_body(daemon, tmp_path):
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
        pids = harness.stage_pids(sub)
        os.kill(pids["camera"], signal.SIGSTOP)  # the camera process hangs (driver stall)
        try:
            sub.frames(0.5)
            p, _ = sub.frames(3.0)
        finally:
            os.kill(pids["camera"], signal.SIGCONT)
        fresh = [f for f in p if not f.flags & v1.Flag.STALE_INPUT]
        assert fresh, "no fresh frame while the camera hung"
        assert harness.longest_silence_s(fresh) <= harness.STALL_S, "the upper body stalled with the camera"
        assert all((f.src == v1.JointSource.LEARNED_IK).any() or (f.src == v1.JointSource.CCD).any()
                   for f in fresh[-50:])
        assert all(f.flags & v1.Flag.LEGS_FALLBACK for f in fresh[-50:])
    finally:
        sub.close()
