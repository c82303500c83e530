"""The daemon with the upper-body stage: real processes, rings and ZeroMQ."""
import os
import signal
import time

import numpy as np
import pytest

import committed
import harness
from virtooair.core import fk, rig, smpl
from virtooair.protocol import v1
from virtooair.shm import layouts
from virtooair.shm.ring import Ring, segment_name

pytestmark = pytest.mark.timeout(120)
J = smpl.J


@pytest.fixture(autouse=True)
def _committed_model():
    """A missing committed model fails every test here (tests/committed.py)."""
    committed.model("ik_upper.onnx")


def _samples_by_time(instance: str) -> dict[int, np.ndarray]:
    ring = Ring.attach(segment_name(instance, "tracker"), layouts.TRACKER_SAMPLE)
    try:
        out = {}
        w = ring.write_seq
        for s in range(max(1, w - ring.slots + 2), w + 1):
            rec = ring.read(s)
            if rec is not None:
                out[int(rec["t_sample"])] = rec
        return out
    finally:
        ring.close()


def _wait_learned(sub, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        p, _ = sub.frames(0.2)
        if any(f.src[J["spine3"]] == v1.JointSource.LEARNED_IK for f in p):
            return True
    return False


def test_frames_carry_learned_upper_body_with_hands_on_controllers(daemon):
    d = daemon()
    sub = harness.Subscriber(d.zmq_port)
    try:
        assert _wait_learned(sub, 30), d.log()     # before: ground truth while the model loads
        poses, statuses = sub.frames(1.5)
        samples = _samples_by_time(d.instance)
    finally:
        sub.close()
    # merged (the default): the upper body is solved in the fusion process, no stage of its own
    assert "upper_body" not in statuses[-1].stages and statuses[-1].stages["fusion"]["state"] == "running"
    harness.assert_flowing(poses, 1.5)
    learned = [f for f in poses if f.src[J["spine3"]] == v1.JointSource.LEARNED_IK]
    # The rest are published without the upper body (flagged DEGRADED) when a sample waited
    # > 0.1 s for it — only under heavy CPU contention.
    assert len(learned) >= 0.9 * len(poses), (len(learned), len(poses))
    assert all(f.flags & v1.Flag.DEGRADED for f in poses if f not in learned)
    matched = 0
    resid = []
    for f in learned:
        assert f.src[J["head"]] == v1.JointSource.HEADSET
        assert set(f.src[[J["left_elbow"], J["right_elbow"]]]) <= {v1.JointSource.LEARNED_IK, v1.JointSource.CCD}
        assert f.src[J["left_wrist"]] == v1.JointSource.CONTROLLER
        assert f.src[J["left_knee"]] == v1.JointSource.GROUND_TRUTH        # lower body: synthetic GT
        s = samples.get(f.t_sample)
        if s is None:
            continue
        matched += 1
        gp, gr = fk.forward_kinematics(np.array(f.root), f.quats.astype(np.float64))
        for side, slot in (("left", layouts.LEFT), ("right", layouts.RIGHT)):
            cp, _ = rig.attach(gp[J[f"{side}_wrist"]], gr[J[f"{side}_wrist"]], rig.WRIST_TO_CONTROLLER_POS[side],
                               rig.WRIST_TO_CONTROLLER_ROT[side])
            resid.append(np.linalg.norm(cp - s["dev_pos"][slot]))
    assert matched >= 50
    resid = np.array(resid)
    assert np.mean(resid <= 1.5e-3) >= 0.95, np.percentile(resid, [50, 95, 100])   # float32 wire quats
    assert any((f.src == v1.JointSource.CCD).any() for f in learned)


def test_merged_stage_killed_its_standby_takes_over(daemon):
    """The process that solves, fuses and publishes is SIGKILLed: its warm standby binds
    the publisher and clients get learned frames again without a stall; a new standby is
    started (killed again, the stream survives again)."""
    d = daemon()
    sub = harness.Subscriber(d.zmq_port)
    try:
        assert _wait_learned(sub, 30), d.log()
        for _ in range(2):
            time.sleep(1.0)     # the new standby has loaded
            pid = harness.stage_pids(sub)["fusion"]
            before, _ = sub.frames(0.3)
            t_kill = time.monotonic_ns()
            os.kill(pid, signal.SIGKILL)
            after, _ = sub.frames(1.0)
            learned = [f for f in after if f.t_sample > t_kill and f.src[J["spine3"]] == v1.JointSource.LEARNED_IK
                       and not f.flags & (v1.Flag.DEGRADED | v1.Flag.STALE_INPUT)]
            assert learned, d.log()
            # frames the dead publisher sent just before the kill may still arrive first; the
            # standby's publisher counts seq from 1 again
            cut = next((i for i in range(1, len(after)) if after[i].seq < after[i - 1].seq), 0)
            old, new = before + after[:cut], after[cut:]
            assert (new[0].t_pub - old[-1].t_pub) / 1e9 <= harness.STALL_S, d.log()
            harness.assert_flowing(new, 1.0 - (new[0].t_pub - t_kill) / 1e9)   # every seq, no stall
            assert harness.stage_pids(sub)["fusion"] != pid
        time.sleep(1.0)
        _, st = sub.frames(0.6)
        assert st[-1].stages["fusion"]["restarts"] == 2 and st[-1].stages["fusion"]["state"] == "running"
        import urllib.request
        body = urllib.request.urlopen(f"http://127.0.0.1:{d.metrics_port}/metrics", timeout=5).read().decode()
        assert 'virtooair_process_cpu_seconds_total{process="fusion_standby"}' in body   # the new standby
    finally:
        sub.close()
    assert d.log().count("its standby takes over") == 2, d.log()
    assert d.proc.poll() is None, d.log()


def test_upper_stage_crash_keeps_frames_coming(daemon):
    d = daemon("--set", 'hot_path.topology="split"')
    sub = harness.Subscriber(d.zmq_port)
    try:
        assert _wait_learned(sub, 30), d.log()
        _, st = sub.frames(1.2)
        pid = st[-1].stages["upper_body"]["pid"]
        os.kill(pid, signal.SIGKILL)
        poses, _ = sub.frames(1.0)
        # frames keep coming while the upper stage is down (the stale backlog is skipped)
        harness.assert_flowing(poses, 1.0)
        assert any(f.flags & v1.Flag.DEGRADED for f in poses)
        deadline = time.monotonic() + 20
        back = False
        while time.monotonic() < deadline and not back:
            p, _ = sub.frames(0.5)
            back = any(f.src[J["spine3"]] == v1.JointSource.LEARNED_IK for f in p)
        assert back, d.log()
    finally:
        sub.close()


def test_openvr_without_steamvr_runs_and_reports_stale(daemon, tmp_path):
    d = daemon("--source", "openvr", "--set", f"calibration.file='{tmp_path / 'none.json'}'")
    sub = harness.Subscriber(d.zmq_port)
    try:
        end = time.monotonic() + 30
        while time.monotonic() < end and not sub.frames(0.3)[1]:     # until the daemon is up
            pass
        poses, statuses = sub.frames(2.6)
    finally:
        sub.close()
    assert d.proc.poll() is None, d.log()
    assert statuses and all(s["state"] == "running" for s in statuses[-1].stages.values()), statuses[-1].stages
    assert poses, d.log()                                  # heartbeat frames at 2 Hz
    assert all(f.flags & v1.Flag.STALE_INPUT and not f.flags & v1.Flag.HMD_TRACKED for f in poses)
    assert d.log().count("SteamVR not available") == 1


def test_openvr_with_missing_model_stops_with_exit_2(daemon, tmp_path):
    d = daemon("--source", "openvr", "--set", f"upper_body.model='{tmp_path / 'missing.onnx'}'",
               "--set", f"calibration.file='{tmp_path / 'c.json'}'")
    d.proc.wait(60)
    assert d.proc.returncode == 2, d.log()
    assert "missing.onnx not found" in d.log() and "upper_body.enabled = false" in d.log()
    assert d.segments() == []
