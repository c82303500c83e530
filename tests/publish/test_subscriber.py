"""The shared subscriber against a real ZeroMQ PUB socket on loopback: seq gaps, held
frames, exact topic match, bad payloads, timeouts, and `virtooair listen` on top of it."""
import contextlib
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import zmq
from virtooair.cli import build_parser
from virtooair.commands import listen
from virtooair.net import free_port
from virtooair.protocol import v1
from virtooair.publish.subscriber import POSE_AND_STATUS, Subscriber, is_held, publish_latency_ms, receive_latency_ms

pytestmark = pytest.mark.timeout(60)


def _pose(seq: int, flags: int = 0, t_sample: int = 1_000_000, t_pub: int = 1_500_000) -> bytes:
    q = np.zeros((24, 4), np.float32)
    q[:, 3] = 1
    return v1.encode_pose(v1.PoseFrame(seq=seq, t_sample=t_sample, t_pub=t_pub, t_wall=0, root=np.zeros(3),
                                       quats=q, src=np.zeros(24, np.uint8), conf=np.zeros(24, np.uint8),
                                       flags=flags))


def _status(seq: int = 1) -> bytes:
    return v1.encode_status(v1.StatusFrame(seq=seq, t_pub=0, t_wall=0, stages={}))


@pytest.fixture
def pub_port():
    ctx = zmq.Context(1)
    s = ctx.socket(zmq.PUB)
    s.setsockopt(zmq.LINGER, 0)
    port = free_port()
    s.bind(f"tcp://127.0.0.1:{port}")
    yield s, port
    s.close(0)
    ctx.term()


def _joined(pub: zmq.Socket, sub: Subscriber, probe: tuple[bytes, bytes]) -> None:
    """Send ``probe`` until one arrives: from then on nothing sent is lost to the slow joiner."""
    end = time.monotonic() + 20
    while time.monotonic() < end:
        pub.send_multipart(probe)
        if sub.recv(0.05):
            return
    raise AssertionError("the subscriber never received a frame")


def _until(sub: Subscriber, done, seconds: float = 20):
    got, end = [], time.monotonic() + seconds
    while time.monotonic() < end and not done(got):
        got += sub.recv(0.05)
    assert done(got), got
    return got


def test_seq_gaps_and_held_frames_are_counted(pub_port):
    pub, port = pub_port
    with Subscriber(port, topics=POSE_AND_STATUS) as sub:
        _joined(pub, sub, (v1.STATUS_TOPIC, _status()))  # status probes leave the pose accounting alone
        for seq in (1, 2, 3, 5, 6, 9, 2):  # 4 and 7, 8 missing; then a restarted publisher
            pub.send_multipart((v1.POSE_TOPIC, _pose(seq, v1.Flag.STALE_INPUT if seq == 3 else 0)))
        got = _until(sub, lambda g: sum(m.pose is not None for m in g) == 7)
        poses = [m.pose for m in got if m.pose is not None]
        assert [p.seq for p in poses] == [1, 2, 3, 5, 6, 9, 2]
        assert [is_held(p) for p in poses] == [False, False, True, False, False, False, False]
        assert (sub.stats.poses, sub.stats.held, sub.stats.gaps, sub.stats.bad) == (7, 1, 1 + 2 + 1, 0)
        assert sub.stats.last_seq == 2 and sub.stats.statuses >= 1


def test_topic_filter_is_an_exact_match(pub_port):
    pub, port = pub_port
    with Subscriber(port) as sub:  # poses only
        _joined(pub, sub, (v1.POSE_TOPIC, _pose(0)))
        pub.send_multipart((v1.STATUS_TOPIC, _status()))
        pub.send_multipart((v1.POSE_TOPIC + b"x", _pose(77)))  # shares the prefix ZeroMQ filters by
        pub.send_multipart((v1.POSE_TOPIC, _pose(1)))
        got = _until(sub, lambda g: any(m.pose is not None and m.pose.seq == 1 for m in g))
        assert all(m.pose is not None and m.pose.seq in (0, 1) for m in got)
        assert sub.stats.statuses == 0 and sub.stats.bad == 0


def test_status_frames_arrive_when_subscribed(pub_port):
    pub, port = pub_port
    with Subscriber(port, topics=POSE_AND_STATUS) as sub:
        _joined(pub, sub, (v1.STATUS_TOPIC, _status(4)))
        pub.send_multipart((v1.STATUS_TOPIC, _status(5)))
        pub.send_multipart((v1.POSE_TOPIC, _pose(1)))
        poses, statuses = [], []
        end = time.monotonic() + 20
        while time.monotonic() < end and not poses:
            p, s = sub.frames(0.1)
            poses += p
            statuses += s
        assert [p.seq for p in poses] == [1] and statuses[-1].seq == 5


def test_bad_messages_are_counted_not_raised_unless_strict(pub_port):
    pub, port = pub_port
    with Subscriber(port, topics=POSE_AND_STATUS) as sub:
        _joined(pub, sub, (v1.STATUS_TOPIC, _status()))
        pub.send_multipart((v1.POSE_TOPIC, b"\xc1 not msgpack"))
        pub.send_multipart((v1.POSE_TOPIC, _pose(1), b"extra part"))
        pub.send_multipart((v1.POSE_TOPIC, _pose(2)))
        got = _until(sub, lambda g: any(m.pose is not None for m in g))
        errors = [m.error for m in got if m.error is not None]
        assert len(errors) == 1 and "msgpack" in errors[0]
        assert sub.stats.bad == 2 and sub.stats.poses == 1
    with Subscriber(port, strict=True) as strict:
        _joined(pub, strict, (v1.POSE_TOPIC, _pose(0)))
        pub.send_multipart((v1.POSE_TOPIC, b"\xc1"))
        with pytest.raises(v1.ProtocolError):
            _until(strict, lambda g: False, seconds=20)


def test_nothing_to_receive_times_out_empty():
    with Subscriber(free_port(), topics=POSE_AND_STATUS) as sub:  # no publisher on that port
        t0 = time.monotonic()
        assert sub.recv(0.2) == []
        assert sub.frames(0.3) == ([], [])
        assert not sub.wait_first(0.3)
        assert time.monotonic() - t0 < 10  # returns instead of waiting for a publisher
        assert sub.stats.poses == sub.stats.bad == 0 and sub.stats.last_seq is None


def test_latencies_come_from_t_sample():
    f = v1.decode_pose(_pose(1, t_sample=2_000_000, t_pub=2_750_000))
    assert publish_latency_ms(f) == pytest.approx(0.75)
    assert receive_latency_ms(f, 5_000_000) == pytest.approx(3.0)


def test_no_topics_is_an_error():
    with pytest.raises(ValueError, match="topic"):
        Subscriber(free_port(), topics=())


@contextlib.contextmanager
def _publishing(pub):
    """Pose frames published every 5 ms from a thread while the block runs."""
    stop = threading.Event()

    def publish() -> None:
        seq = 0
        while not stop.is_set():
            seq += 1
            pub.send_multipart((v1.POSE_TOPIC, _pose(seq)))
            time.sleep(0.005)

    th = threading.Thread(target=publish, daemon=True)
    th.start()
    try:
        yield
    finally:
        stop.set()
        th.join(5)


def test_listen_counts_frames_and_fails_without_any(pub_port):
    pub, port = pub_port
    with _publishing(pub):
        args = build_parser().parse_args(["listen", "--zmq-port", str(port), "--duration", "30", "--count", "20",
                                          "--json"])
        assert listen.main(args) == 0
    args = build_parser().parse_args(["listen", "--zmq-port", str(free_port()), "--duration", "0.5", "--count", "1"])
    assert listen.main(args) == 1


def test_listen_finds_the_daemon_from_its_config_and_keeps_the_old_flag(pub_port, tmp_path):
    """The file the daemon runs with tells listen where it is (a wildcard bind is reached
    on loopback); the old `listen --port` still works, with a deprecation line."""
    pub, port = pub_port
    conf = tmp_path / "daemon.toml"
    conf.write_text(f'[publish]\nhost = "0.0.0.0"\nport = {port}\nallow_remote = true\nauth = "ip"\n'
                    'allow_ips = ["127.0.0.1"]\n')
    with _publishing(pub):
        cli = [sys.executable, "-m", "virtooair", "listen", "--duration", "30", "--count", "5", "--json"]
        r = subprocess.run([*cli, "--config", str(conf)], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert f"listening to tcp://127.0.0.1:{port}" in r.stderr and "deprecated" not in r.stderr
        r = subprocess.run([*cli, "--port", str(port)], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert "virtooair listen: --port is deprecated, use --zmq-port" in r.stderr
