"""record -> replay through the real daemon processes: round trip, determinism of two
replays, the latency report and its budget exit code, bad files, and a recording that
hits a write error while the pipeline keeps running."""
import json
import os
import signal
import subprocess
import sys
import time
import uuid

import numpy as np
import pytest

import harness
from virtooair import exit_codes
from virtooair.net import free_port
from virtooair.core import smpl
from virtooair.protocol import v1
from virtooair.session import load
from virtooair.session import format as fmt

pytestmark = pytest.mark.timeout(120)
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def _cli(*args, timeout=90, **kw):
    return subprocess.run([sys.executable, "-m", "virtooair", *args], capture_output=True, text=True,
                          timeout=timeout, env=ENV, **kw)


def _ports():
    return ["--instance", "t-" + uuid.uuid4().hex[:8], "--zmq-port", str(free_port()),
            "--metrics-port", str(free_port())]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "synthetic.vts"
    r = _cli("record", "--out", str(path), "--duration", "1.5", *_ports())
    assert r.returncode == 0, r.stderr
    return path, r


def test_record_synthetic_session(recorded):
    path, r = recorded
    s = load(path)
    assert s.warnings == [], s.warnings
    assert 0 < len(s.samples) <= 150  # 1.5 s at 90 Hz at most (a loaded machine may lose some)
    assert s.end["reason"] == "duration reached" and s.end["tracker_samples"] == len(s.samples)
    assert s.metadata["source"] == "synthetic" and s.metadata["rate_hz"] == 90.0
    assert s.config["source"]["kind"] == "synthetic" and s.calibrations
    dt = np.diff(s.samples["t_sample"]) * 1e-9
    # paced at the source rate, never faster; load may only stretch it, and never to a stall
    assert np.median(dt) > 1 / 90 - 1e-3 and dt.max() < 20 / 90
    assert (s.samples["has_gt"] == 1).all()
    assert "tracker samples" in r.stderr
    # the file exists now: recording again is refused (exit 2), with --force it is not
    r2 = _cli("record", "--out", str(path), "--duration", "0.1", *_ports())
    assert r2.returncode == 2 and "exists" in r2.stderr


def _replay_frames(path, *extra):
    """Run a replay while subscribed; the frames it published and the CLI result."""
    ports = _ports()
    sub = harness.Subscriber(int(ports[3]))
    try:
        proc = subprocess.Popen([sys.executable, "-m", "virtooair", "replay", str(path), *ports, *extra],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        poses = []
        while proc.poll() is None:
            p, _ = sub.frames(0.2)
            poses += p
        p, _ = sub.frames(0.3)
        poses += p
        out, err = proc.communicate(timeout=30)
    finally:
        sub.close()
    # the fusion stage re-sends its last pose (STALE_INPUT) once the replayed samples end
    poses = [f for f in poses if not f.flags & v1.Flag.STALE_INPUT]
    return proc.returncode, out, err, poses


def _content(f: v1.PoseFrame):
    # everything but the timestamps and seq
    return (f.root.tobytes(), f.quats.tobytes(), f.src.tobytes(), f.conf.tobytes(), f.flags,
            tuple(sorted((k, v.tobytes()) for k, v in f.trackers.items())))


def test_two_replays_publish_identical_frames(recorded):
    path, _ = recorded
    n = len(load(path).samples)
    runs = []
    for _ in range(2):
        code, out, err, poses = _replay_frames(path, "--speed", "max")
        assert code == 0, err
        assert all(f.flags & v1.Flag.REPLAY for f in poses)
        # DEGRADED frames are the fusion stage's timing fallback (upper body late), not replayed data
        runs.append([_content(f) for f in poses if not f.flags & v1.Flag.DEGRADED])
    assert len(runs[0]) == n and len(runs[1]) == n, (len(runs[0]), len(runs[1]), n)
    assert runs[0] == runs[1]


@pytest.fixture(scope="module")
def recorded_devices_only(tmp_path_factory):
    """A session of headset + controllers only (no ground truth): replaying it runs the
    learned upper body, the learned lower body, the spine and the grounding."""
    path = tmp_path_factory.mktemp("rec") / "devices.vts"
    r = _cli("record", "--out", str(path), "--duration", "1.5", "--set", "source.synthetic.ground_truth=false",
             *_ports())
    assert r.returncode == 0, r.stderr
    return path


def test_two_replays_of_a_devices_only_session_are_bit_identical(recorded_devices_only):
    """Every time-dependent filter runs on the recorded sample clock (t_clock), not the
    replay's injection times: at full speed those are nothing like the recording's, and two
    runs of the same file publish the same bits (issue 27, item 6)."""
    path = recorded_devices_only
    s = load(path)
    assert (s.samples["has_gt"] == 0).all()
    n = len(s.samples)
    runs = []
    for speed in ("max", "max"):
        code, out, err, poses = _replay_frames(path, "--speed", speed)
        assert code == 0, err
        fused = [f for f in poses if not f.flags & v1.Flag.GROUND_TRUTH]
        assert fused, "the replay published no fused frames"
        # the learned legs ran (not the DEGRADED stance path) on every frame
        assert all(f.src[smpl.J["left_knee"]] == v1.JointSource.LEARNED_IK for f in fused)
        runs.append([_content(f) for f in poses if not f.flags & v1.Flag.DEGRADED])
    assert len(runs[0]) == n and len(runs[1]) == n, (len(runs[0]), len(runs[1]), n)
    for k, (a, b) in enumerate(zip(*runs, strict=True)):
        assert a == b, f"frame {k} differs between the two replays"


def test_replay_report_and_budget_exit_code(recorded, tmp_path):
    path, _ = recorded
    n = len(load(path).samples)
    rep = tmp_path / "r.json"
    code, out, err, poses = _replay_frames(path, "--speed", "4", "--report", str(rep),
                                           "--budget", "p99=10s,dropped=100000")
    assert code == 0, err
    d = json.loads(rep.read_text())
    e2e = d["end_to_end"]["sample_to_publish_ms"]
    assert d["run"]["samples_injected"] == n
    # every published frame reached the report's subscriber and is in the numbers
    assert e2e["n"] == d["run"]["frames_published"] == d["run"]["frames_received"] == len(poses)
    assert 0 < e2e["p50"] <= e2e["p90"] <= e2e["p99"] <= e2e["max"]
    assert d["budget"]["ok"] and {"tracking", "fusion"} <= set(d["stages"])
    # at 4x a slow stage may skip samples (its policy when behind); the report must say so
    skipped = n - sum(1 for f in poses if not f.flags & v1.Flag.DEGRADED)
    assert d["dropped"]["not_published"] >= 0 and d["dropped"]["ring_overruns"] >= skipped
    # 4x speed: the report says so; the pacing itself (sample i due at t0 + (t_i - t_0) / 4, never
    # injected early) is checked without a wall clock in tests/replay/test_replay_pacing.py
    assert d["session"]["speed"] == 4.0 and d["run"]["wall_s"] > 0
    html = rep.with_suffix(".html").read_text()
    assert html.startswith("<!doctype html>") and "<svg" in html and "<polyline" in html and "<rect" in html
    assert "http" not in html.replace('xmlns="http://www.w3.org/2000/svg"', "")  # no external assets
    assert "sample -> publish" in out and "p99" in out
    # a budget nobody meets: exit code 3, named in the message
    code, out, err, _ = _replay_frames(path, "--speed", "max", "--budget", "p99=1ns")
    assert code == 3, err
    assert "EXCEEDED" in out and "p99=1ns" in err


def test_replay_bad_inputs(recorded, tmp_path):
    path, _ = recorded
    data = path.read_bytes()
    newer = tmp_path / "newer.vts"
    import struct, zlib
    head = struct.pack("<8sHH", fmt.MAGIC, 7, 0)
    newer.write_bytes(head + struct.pack("<I", zlib.crc32(head)) + data[16:])
    r = _cli("replay", str(newer), *_ports())
    assert r.returncode == 2 and "newer virtooair" in r.stderr
    r = _cli("replay", str(tmp_path / "missing.vts"), *_ports())
    assert r.returncode == 2 and "source.replay.file" in r.stderr and "is not a file" in r.stderr
    r = _cli("replay", str(path), "--speed", "fast", *_ports())
    assert r.returncode == 2 and "--speed" in r.stderr
    r = _cli("replay", str(path), "--budget", "p99=1", *_ports())
    assert r.returncode == 2 and "unit" in r.stderr
    # cut by a crash: replays what is complete, says so
    # the cut must land inside a chunk: a cut on a chunk boundary is a clean (if unfinished) file, and
    # where the boundaries fall depends on how many samples this run's recording holds
    cut = tmp_path / "cut.vts"
    for end in range(len(data) * 2 // 3, len(data)):
        cut.write_bytes(data[:end])
        if load(cut).truncated:
            break
    else:
        raise AssertionError("no cut inside a chunk")
    n = len(load(cut).samples)
    code, out, err, poses = _replay_frames(cut, "--speed", "max", "--set", "upper_body.enabled=false")
    assert code == 0, err
    assert "file ends inside" in err
    assert len(poses) == n


def test_write_error_stops_recording_not_the_pipeline(tmp_path):
    out = tmp_path / "big.vts"
    limit = 48 * 1024  # RLIMIT_FSIZE: writes past it fail with EFBIG (Python ignores SIGXFSZ)
    ports = _ports()
    log = tmp_path / "log.txt"
    with open(log, "wb") as lf:
        # small rings: the shared-memory segments must fit under the file-size limit too
        # prlimit (util-linux) sets the limit in the child: a preexec_fn would make subprocess
        # fork this test process, whose other threads (JAX's, once a training test ran) can
        # hold locks the child then waits on
        proc = subprocess.Popen(["prlimit", f"--fsize={limit}", sys.executable, "-m", "virtooair", "record",
                                 "--out", str(out), *ports,
                                 "--set", "rings.tracker_slots=16", "--set", "rings.pose_slots=16"],
                                stdout=lf, stderr=subprocess.STDOUT, env=ENV)
    sub = harness.Subscriber(int(ports[3]))
    try:
        deadline = time.monotonic() + 30
        while ("recording stopped" not in log.read_text() and time.monotonic() < deadline
               and proc.poll() is None):
            sub.frames(0.2)
        assert "recording stopped" in log.read_text(), log.read_text()
        poses, _ = sub.frames(1.0)
        harness.assert_flowing(poses, 1.0)  # the pipeline keeps publishing after the recording stopped
        assert proc.poll() is None
    finally:
        sub.close()
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)
    # the recording ended early: a documented non-zero exit and how much the file kept
    text = log.read_text()
    assert proc.returncode == exit_codes.INCOMPLETE == 4, text
    s = load(out)
    assert 10 < len(s.samples) and out.stat().st_size <= limit
    assert any("no end marker" in w or "file ends inside" in w for w in s.warnings)
    assert "recording ended early: a write error stopped it" in text
    assert f"({len(s.samples)} tracker samples, 0 camera frames, {out.stat().st_size} bytes) in {out}" in text


def _children(pid):
    """Direct children of ``pid`` and their command lines (from /proc)."""
    out = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = open(f"/proc/{d}/stat").read()
                if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                    out[int(d)] = open(f"/proc/{d}/cmdline").read().replace("\0", " ")
            except (OSError, ValueError, IndexError):
                pass
    return out


def test_a_recorder_crash_is_an_incomplete_recording(tmp_path):
    out = tmp_path / "crash.vts"
    ports = _ports()
    log = tmp_path / "log.txt"
    with open(log, "wb") as lf:
        proc = subprocess.Popen([sys.executable, "-m", "virtooair", "record", "--out", str(out), "--duration", "4",
                                 "--set", "upper_body.enabled=false", *ports],
                                stdout=lf, stderr=subprocess.STDOUT, env=ENV)
    try:
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline and (not out.exists() or out.stat().st_size < 20_000):
            time.sleep(0.1)
        rec = [p for p, cmd in _children(proc.pid).items() if " stage recorder " in cmd + " "]
        assert rec, log.read_text()
        os.kill(rec[0], signal.SIGKILL)
        proc.wait(60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = log.read_text()
    assert proc.returncode == exit_codes.INCOMPLETE, text
    second = out.with_name("crash.restart1.vts")
    assert "recording ended early: the recorder crashed and was restarted 1 time(s)" in text, text
    assert f"what it recorded after that is in {second}" in text and "of the 4 s asked" in text
    assert load(out).end is None and load(second).end["reason"] == "duration reached"


def _session(path, n, end=True):
    from virtooair.session import SessionWriter
    from virtooair.shm import layouts
    rec = np.zeros((), layouts.TRACKER_SAMPLE)
    w = SessionWriter(path, {"source": "synthetic"})
    for i in range(n):
        rec["t_sample"] = 10_000_000_000 + i * 11_111_111
        w.write_sample(rec)
    if end:
        w.close("duration reached")
    else:
        w._abort()        # as a failed write leaves it: no end marker


def test_record_outcome(tmp_path, caplog):
    from virtooair.commands.record import outcome
    caplog.set_level("INFO", logger="virtooair")
    done, cut = tmp_path / "done.vts", tmp_path / "cut.vts"
    _session(done, 91)
    _session(cut, 46, end=False)
    assert outcome(done, 1.0, {"restarts": 0, "errors": 0}) == exit_codes.OK
    assert "recorded 1.0 s of the 1 s asked (91 tracker samples, 0 camera frames" in caplog.text
    caplog.clear()
    assert outcome(cut, 8.0, {"restarts": 0, "errors": 1}) == exit_codes.INCOMPLETE
    assert ("ended early: a write error stopped it (logged above); kept 0.5 s of the 8 s asked (46 tracker"
            in caplog.text)
    assert outcome(cut, 0.0, {}) == exit_codes.INCOMPLETE and "no end marker" in caplog.text
    assert outcome(tmp_path / "none.vts", 5.0, {}) == exit_codes.INCOMPLETE and "nothing was recorded" in caplog.text
    (tmp_path / "bad.vts").write_bytes(b"not a session")
    assert outcome(tmp_path / "bad.vts", 5.0, {}) == exit_codes.FAIL


def _camera_session(path, n_samples=90, n_frames=30):
    from virtooair.session import SessionWriter
    from virtooair.shm import layouts
    from virtooair.sources.driver_synthetic import SyntheticSource
    src = SyntheticSource(seed=1)
    rec = np.zeros((), layouts.TRACKER_SAMPLE)
    t0, k = 10_000_000_000, 0
    with SessionWriter(path, {"source": "synthetic"}) as w:
        for i in range(n_samples):
            t = t0 + i * 11_111_111
            while k < n_frames and t0 + k * 33_333_333 <= t:  # 30 Hz camera between 90 Hz samples
                img = np.full((120, 160, 3), 60, np.uint8)
                img[40:80, 10 + 4 * k: 40 + 4 * k] = 220
                w.write_frame(img, t0 + k * 33_333_333, k)
                k += 1
            src.read(rec, 0)
            rec["t_sample"] = t
            w.write_sample(rec)


def test_camera_frames_replay_through_camera_and_legs_losslessly(tmp_path):
    path = tmp_path / "cam.vts"
    _camera_session(path)
    rep = tmp_path / "r.json"
    r = _cli("replay", str(path), "--speed", "max", "--report", str(rep), *_ports())
    assert r.returncode == 0, r.stderr
    assert "replaying 30 camera frames" in r.stderr
    st = json.loads(rep.read_text())["stages"]
    assert st["camera"]["counters"]["frames_out"] == 30
    legs = st["legs"]["counters"]
    assert legs["frames_in"] == legs["frames_out"] == 30 and legs["dropped"] == 0 and legs["overruns"] == 0
    assert st["tracking"]["counters"]["errors"] == 0, "a pacing gate timed out"
    assert st["tracking"]["counters"]["frames_out"] == 90
    r = _cli("replay", str(path), "--speed", "max", "--no-camera", "--report", str(rep), *_ports())
    assert r.returncode == 0 and "camera" not in json.loads(rep.read_text())["stages"]


def test_recorder_writes_camera_ring_records(tmp_path):
    from virtooair.session import SessionWriter
    from virtooair.shm import layouts
    from virtooair.stages.recorder import write_camera_record
    rec = np.zeros((), layouts.camera_frame(48, 64))
    rec["pixels"] = np.random.default_rng(2).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    rec["t_capture"], rec["frame_index"], rec["height"], rec["width"] = 77, 5, 48, 64
    with SessionWriter(tmp_path / "c.vts") as w:
        write_camera_record(w, rec, "png", 90)
    s = load(tmp_path / "c.vts")
    img, t, idx, _ = s.frame(0)
    assert (t, idx) == (77, 5) and np.array_equal(img, rec["pixels"])


def test_recorded_config_has_no_secrets():
    from virtooair.stages.recorder import redacted
    d = redacted({"publish": {"curve_secret_key": "/home/u/.virtooair/server.key_secret", "allow_ips": ["10.0.0.2"],
                              "port": 5556, "curve_clients_dir": ""}, "daemon": {"user": "local"},
                  "metrics": {"tls_key_file": "/etc/m.key", "basic_auth_file": "/etc/m.auth", "tls_cert_file": "c.pem"}})
    assert d == {"publish": {"curve_secret_key": "<redacted>", "allow_ips": "<redacted>", "port": 5556,
                             "curve_clients_dir": ""}, "daemon": {"user": "local"},
                 "metrics": {"tls_key_file": "<redacted>", "basic_auth_file": "<redacted>", "tls_cert_file": "c.pem"}}


def test_loop_until_duration(recorded, tmp_path):
    path, _ = recorded
    n = len(load(path).samples)
    rep = tmp_path / "loop.json"
    r = _cli("replay", str(path), "--speed", "4", "--loop", "--duration", "1.5", "--report", str(rep),
             "--set", "upper_body.enabled=false", *_ports())
    assert r.returncode == 0, r.stderr
    injected = json.loads(rep.read_text())["run"]["samples_injected"]
    assert injected > n, f"--loop: {injected} samples injected from a {n}-sample file"


def test_run_with_replay_source_plays_the_demo_and_stops(tmp_path):
    # the daemon itself (not the replay command): source.kind = "replay", the embedded demo, as fast as lossless
    r = _cli("run", "--source", "replay", "--set", 'source.replay.file="demo"', "--set", "source.replay.speed=0",
             "--set", "upper_body.enabled=false", *_ports())
    assert r.returncode == 0, r.stderr
    assert "replay finished: 901 samples injected" in r.stderr and "stopping" in r.stderr


def test_record_camera_frames_from_a_video_source_then_replay_them(tmp_path):
    import cv2
    video = tmp_path / "v.avi"
    vw = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (160, 120))
    assert vw.isOpened()
    for k in range(60):
        img = np.full((120, 160, 3), 50, np.uint8)
        img[30:90, k:k + 40] = 200
        vw.write(img)
    vw.release()
    out = tmp_path / "cam.vts"
    cam = ["--set", "camera.enabled=true", "--set", 'camera.source="video"', "--set", f'camera.video_path="{video}"',
           "--set", "camera.width=160", "--set", "camera.height=120", "--set", "upper_body.enabled=false"]
    r = _cli("record", "--out", str(out), "--duration", "1.5", *cam, *_ports())
    assert r.returncode == 0, r.stderr
    s = load(out)
    assert len(s.camera) >= 20 and len(s.samples) >= 100, (len(s.camera), len(s.samples))
    img, t, idx, _ = s.frame(0)
    assert img.shape == (120, 160, 3) and s.samples["t_sample"][0] - 2e9 < t
    rep = tmp_path / "r.json"
    r = _cli("replay", str(out), "--speed", "max", "--report", str(rep), "--set", "upper_body.enabled=false",
             *_ports())
    assert r.returncode == 0, r.stderr
    st = json.loads(rep.read_text())["stages"]
    assert st["camera"]["counters"]["frames_out"] == len(s.camera)
    assert st["legs"]["counters"]["frames_in"] == len(s.camera)
