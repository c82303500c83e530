"""The daemon end to end: real processes, shared memory, ZeroMQ and /metrics."""
import os
import signal
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest
from prometheus_client.parser import text_string_to_metric_families

import harness
from virtooair.protocol import v1

pytestmark = pytest.mark.timeout(120)


def scrape(port: int) -> dict:
    body = urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=5).read().decode()
    return {f.name: f for f in text_string_to_metric_families(body)}


def test_publishes_metrics_restarts_and_stops_cleanly(daemon):
    # The ground-truth path (no learned upper body): tests/stages/test_upper_body_daemon.py
    # covers the daemon with the upper-body stage.
    d = daemon("--set", "upper_body.enabled=false")
    sub = harness.Subscriber(d.zmq_port)
    try:
        assert sub.wait_first(20), d.log()
        poses, statuses = sub.frames(2.0)
        harness.assert_flowing(poses, 2.0)
        seqs = [f.seq for f in poses]
        q = np.stack([f.quats for f in poses])
        assert np.allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-5)
        assert all(f.flags & v1.Flag.SYNTHETIC and f.flags & v1.Flag.GROUND_TRUTH for f in poses)
        assert all((f.src == v1.JointSource.GROUND_TRUTH).all() for f in poses)
        assert statuses and set(statuses[-1].stages) == {"tracking", "fusion"}

        m = scrape(d.metrics_port)
        published = next(s.value for s in m["virtooair_frames_published"].samples
                         if s.name == "virtooair_frames_published_total" and s.labels["stage"] == "fusion")
        assert published >= len(poses)
        lat = m["virtooair_publish_latency_seconds"]
        assert any(s.name.endswith("_count") and s.value > 0 for s in lat.samples)
        assert any(s.labels.get("process") == "fusion" for s in m["virtooair_process_resident_memory_bytes"].samples)
        assert "virtooair_stage_restarts" in m and "virtooair_ring_overruns" in m

        # kill the tracking stage: it is restarted, frames keep coming, restart is counted
        pid = statuses[-1].stages["tracking"]["pid"]
        os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 15
        restarted = False
        while time.monotonic() < deadline and not restarted:
            _, st = sub.frames(0.5)
            restarted = any(s.stages["tracking"]["restarts"] >= 1 and s.stages["tracking"]["state"] == "running"
                            and s.stages["tracking"]["pid"] not in (0, pid) for s in st)
        assert restarted, d.log()
        after, _ = sub.frames(1.5)
        harness.assert_flowing(after, 1.5)  # frames resumed after the restart
        assert after[0].seq > seqs[-1]
        assert "killed by SIGKILL" in d.log()
        m = scrape(d.metrics_port)
        assert next(s.value for s in m["virtooair_stage_restarts"].samples
                    if s.labels["stage"] == "tracking" and s.name.endswith("_total")) >= 1
    finally:
        sub.close()
    assert d.segments()  # rings exist while running
    d.stop(signal.SIGTERM)  # a daemon still running 10 s after SIGTERM is killed: returncode -9
    assert d.proc.returncode == 0, d.log()
    assert d.segments() == []


def test_sigkill_of_whole_daemon_then_next_start_cleans_up(daemon, tmp_path):
    d = daemon()
    sub = harness.Subscriber(d.zmq_port)
    assert sub.wait_first(20), d.log()
    sub.close()
    d.proc.kill()  # supervisor gone; its stages die with it (PDEATHSIG)
    d.proc.wait()
    assert d.segments(), "expected stale segments after SIGKILL"
    time.sleep(0.5)
    d2 = daemon(instance=d.instance)
    sub = harness.Subscriber(d2.zmq_port)
    try:
        assert sub.wait_first(20), d2.log()
    finally:
        sub.close()
    assert "stale shared-memory" in d2.log()
    d2.stop()
    assert d2.proc.returncode == 0 and d2.segments() == []


def _run(*args, timeout=30):
    return subprocess.run([sys.executable, "-m", "virtooair", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_bad_config_exits_2_naming_the_key(tmp_path):
    cfg = tmp_path / "bad.toml"
    cases = {
        "[source]\nrate = 90\n": "source.rate",
        "[source]\nrate_hz = 'fast'\n": "source.rate_hz",
        "[publish]\nport = 70000\n": "publish.port",
        "[publish]\nhost = '0.0.0.0'\n": "publish.host",
        "not toml = = =\n": "not valid TOML",
    }
    for text, key in cases.items():
        cfg.write_text(text)
        r = _run("run", "--config", str(cfg), "--instance", "t-badcfg")
        assert r.returncode == 2, (text, r.stderr)
        assert key in r.stderr, (text, r.stderr)
    r = _run("run", "--config", str(tmp_path / "missing.toml"))
    assert r.returncode == 2 and "not found" in r.stderr
    r = _run("run", "--set", "rings.tracker_slots=1")
    assert r.returncode == 2 and "rings.tracker_slots" in r.stderr


def test_port_in_use_exits_2(daemon):
    import socket
    for flag in ("--zmq-port", "--metrics-port"):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            s.listen()
            port = s.getsockname()[1]
            d = daemon(**({"zmq_port": port} if flag == "--zmq-port" else {"metrics_port": port}))
            d.proc.wait(30)
            assert d.proc.returncode == 2, d.log()
            assert str(port) in d.log() and "cannot" in d.log()
            assert d.segments() == []


def test_second_daemon_same_instance_is_refused(daemon):
    d = daemon()
    sub = harness.Subscriber(d.zmq_port)
    assert sub.wait_first(20), d.log()
    sub.close()
    d2 = daemon(instance=d.instance)
    d2.proc.wait(30)
    assert d2.proc.returncode == 2 and "another virtooair daemon" in d2.log()
    assert d.proc.poll() is None and d.segments()  # the first one is untouched


def test_print_config_round_trips(tmp_path):
    r = _run("run", "--print-config", "--rate", "120")
    assert r.returncode == 0 and "rate_hz = 120.0" in r.stdout
    f = tmp_path / "c.toml"
    f.write_text(r.stdout)
    r2 = _run("run", "--print-config", "--config", str(f))
    assert r2.stdout == r.stdout
