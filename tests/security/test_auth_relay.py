"""Security defaults, CURVE and IP allow-list authentication, and the multi-user relay."""
import signal
import subprocess
import sys
import time

import pytest

import harness
from virtooair.net import free_port
from virtooair.protocol import v1
from virtooair.publish import security
from virtooair.publish.subscriber import Subscriber
from virtooair.publish.zmq_publisher import PosePublisher

pytestmark = pytest.mark.timeout(120)


def _publish_some(pub: PosePublisher, n: int = 40) -> None:
    import numpy as np
    q = np.zeros((24, 4), np.float32)
    q[:, 3] = 1
    for _ in range(n):
        pub.send_pose(time.monotonic_ns(), np.zeros(3), q, np.zeros(24, np.uint8), np.zeros(24, np.uint8), 0)
        time.sleep(0.01)


def _receive(sub: Subscriber, seconds: float) -> list[v1.PoseFrame]:
    return sub.frames(seconds)[0]


def test_curve_accepts_known_client_and_rejects_others(tmp_path):
    server_pub, server_sec = security.create_keypair(tmp_path / "server", "daemon")
    good_pub, good_sec = security.create_keypair(tmp_path / "clients", "unity")
    _, bad_sec = security.create_keypair(tmp_path / "strangers", "mallory")
    assert oct(bad_sec.stat().st_mode & 0o777) == "0o600"
    port = free_port()
    pub = PosePublisher("127.0.0.1", port, 8, "u", auth="curve", curve_secret_key=str(server_sec),
                        curve_clients_dir=str(tmp_path / "clients"))
    good = Subscriber(port, curve=(server_pub, good_sec))
    bad = Subscriber(port, curve=(server_pub, bad_sec))
    plain = Subscriber(port)
    time.sleep(0.5)
    _publish_some(pub)
    assert len(_receive(good, 1.0)) > 10
    assert _receive(bad, 0.3) == [] and _receive(plain, 0.3) == []
    for s in (good, bad, plain):
        s.close()
    pub.close()


def test_ip_allow_list(tmp_path):
    for allowed, expect in ((["127.0.0.1"], True), (["127.0.0.2"], False)):
        port = free_port()
        pub = PosePublisher("127.0.0.1", port, 8, "u", auth="ip", allow_ips=allowed)
        s = Subscriber(port)
        time.sleep(0.4)
        _publish_some(pub, 30)
        got = _receive(s, 0.8)
        assert bool(got) == expect, (allowed, len(got))
        s.close()
        pub.close()


def test_malformed_key_files_are_clear_errors(tmp_path):
    f = tmp_path / "x.key"
    f.write_text("public-key = \"short\"\n")
    with pytest.raises(security.KeyError_, match="no public-key"):
        security.load_keys(f)
    with pytest.raises(security.KeyError_, match="cannot read"):
        security.load_keys(tmp_path / "missing.key")
    f.write_bytes(b"\0" * 10000)
    with pytest.raises(security.KeyError_, match="too large"):
        security.load_keys(f)


def test_daemon_refuses_remote_bind_without_auth(tmp_path):
    r = subprocess.run([sys.executable, "-m", "virtooair", "run", "--zmq-host", "0.0.0.0"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "allow_remote" in r.stderr
    r = subprocess.run([sys.executable, "-m", "virtooair", "run", "--zmq-host", "0.0.0.0",
                        "--set", "publish.allow_remote=true"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "publish.auth" in r.stderr


def test_relay_shows_every_users_frames(tmp_path):
    daemons = [harness.start(tmp_path, "--user", name) for name in ("alice", "bob", "carol")]
    relay_port = free_port()
    relay = subprocess.Popen([sys.executable, "-m", "virtooair", "relay", "--port", str(relay_port),
                              *sum((["--upstream", f"tcp://127.0.0.1:{d.zmq_port}"] for d in daemons), [])],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    s = Subscriber(relay_port)
    try:
        users: dict[str, int] = {}
        end = time.monotonic() + 40
        while time.monotonic() < end and (len(users) < 3 or min(users.values()) < 50):
            for f in _receive(s, 0.5):
                users[f.user] = users.get(f.user, 0) + 1
        assert set(users) == {"alice", "bob", "carol"}, users
        assert min(users.values()) >= 50
    finally:
        s.close()
        relay.send_signal(signal.SIGTERM)
        relay.wait(10)
        for d in daemons:
            d.stop()
    assert relay.returncode == 0
    assert all(d.proc.returncode == 0 and d.segments() == [] for d in daemons)


def test_keys_command(tmp_path):
    r = subprocess.run([sys.executable, "-m", "virtooair", "keys", "laptop", "--dir", str(tmp_path)],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    pub, sec = security.load_keys(tmp_path / "laptop.key_secret")
    assert sec is not None and security.load_keys(tmp_path / "laptop.key")[1] is None
    r = subprocess.run([sys.executable, "-m", "virtooair", "keys", "laptop", "--dir", str(tmp_path)],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "refusing to overwrite" in r.stderr
