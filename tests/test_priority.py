"""The 90 Hz chain's scheduling: what is planned from the OS's permissions, and what the
stage processes (and their threads) of a running daemon really get."""
import logging
import os
import time
from pathlib import Path

import harness
import pytest

from virtooair import priority

pytestmark = pytest.mark.timeout(120)


def _deny_all(monkeypatch, rtprio: int = 0, nice_lim: int = 0) -> None:
    monkeypatch.setattr(priority, "_has_cap_sys_nice", lambda: False)
    monkeypatch.setattr(priority, "_limit", lambda name: {"RLIMIT_RTPRIO": rtprio, "RLIMIT_NICE": nice_lim}[name])


def test_auto_falls_back_from_realtime_to_nice_to_normal(monkeypatch):
    if not hasattr(os, "sched_setscheduler"):
        pytest.skip("no SCHED_FIFO on this OS")
    _deny_all(monkeypatch, rtprio=10)
    assert priority.plan("auto", 10, -5).kind == "realtime"       # ulimit -r 10 is enough for 10
    p = priority.plan("auto", 20, -5)                             # ... but not for 20
    assert p.kind == "none" and "RLIMIT_RTPRIO 10 < 20" in p.why
    _deny_all(monkeypatch, rtprio=0, nice_lim=25)                 # RLIMIT_NICE 25: niceness down to -5
    assert (priority.plan("auto", 10, -5).kind, priority.plan("auto", 10, -6).kind) == ("nice", "none")
    _deny_all(monkeypatch)
    p = priority.plan("auto", 10, -5)
    assert p.kind == "none" and "SCHED_FIFO refused" in p.why and "niceness -5 refused" in p.why


def test_explicit_modes(monkeypatch):
    monkeypatch.setattr(priority, "_has_cap_sys_nice", lambda: True)
    assert priority.plan("off", 10, -5).kind == "none"
    assert priority.plan("nice", 10, -5).kind == "nice"              # never realtime when nice is asked for
    assert priority.plan("realtime", 10, -5, platform="win32").kind == "windows"
    _deny_all(monkeypatch)
    assert priority.plan("realtime", 10, -5).kind == "none"          # no silent fallback to nice


def test_refusal_is_one_warning_that_says_what_to_do(monkeypatch, caplog):
    _deny_all(monkeypatch)
    with caplog.at_level(logging.INFO, logger="virtooair.priority"):
        priority.log_plan(priority.plan("auto", 10, -5), "auto")
    warn = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warn) == 1 and "cap_sys_nice" in warn[0].getMessage()
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="virtooair.priority"):
        priority.log_plan(priority.plan("off", 10, -5), "off")
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]   # off is what was asked for


def test_apply_refused_never_raises():
    assert priority.apply(priority.Plan("realtime", 1000, "bad priority")) is False


def _stages(pid: int) -> dict[str, int]:
    out = {}
    for child in Path(f"/proc/{pid}/task/{pid}/children").read_text().split():
        args = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")
        if b"stage" in args:
            out[args[args.index(b"stage") + 1].decode()] = int(child)
    return out


def _settled(pid: int, chain: tuple[str, ...], wait_s: float = 20.0) -> dict[str, int]:
    """The stage processes once every chain stage's threads are all SCHED_FIFO, or after
    ``wait_s``.  A stage process found while it starts (the fusion's hot standby is spawned
    after the active one is up) has its command line before it has applied the policy; on
    a loaded machine that window is seconds long."""
    end = time.monotonic() + wait_s
    while True:
        stages = _stages(pid)
        try:
            if all(_policies(stages[n]) == {os.SCHED_FIFO} for n in chain if n in stages) or time.monotonic() > end:
                return stages
        except FileNotFoundError:      # a process went away between the listing and the look
            pass
        time.sleep(0.2)


def _running(daemon, *args: str):
    """A daemon started with ``args`` once it publishes, and its stage processes' pids."""
    d = daemon(*args)
    sub = harness.Subscriber(d.zmq_port)
    try:
        assert sub.wait_first(60), d.log()
    finally:
        sub.close()
    return d, _stages(d.proc.pid)


def _policies(pid: int) -> set[int]:
    """The scheduling policy of every thread of ``pid``."""
    return {os.sched_getscheduler(int(t)) for t in os.listdir(f"/proc/{pid}/task")}


@pytest.mark.skipif(not hasattr(os, "sched_getscheduler") or not priority.realtime_permitted(10)[0],
                    reason="SCHED_FIFO not permitted for this user (no CAP_SYS_NICE, ulimit -r 0)")
def test_daemon_chain_runs_realtime_and_camera_path_does_not(daemon, tmp_path):
    video = tmp_path / "v.avi"
    import cv2
    import numpy as np
    w = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (64, 48))
    for _ in range(30):
        w.write(np.zeros((48, 64, 3), np.uint8))
    w.release()
    d, stages = _running(daemon, "--set", "camera.enabled=true", "--set", 'camera.source="video"', "--set",
                         f'camera.video_path="{video}"', "--set", "camera.width=64", "--set", "camera.height=48")
    assert {"tracking", "fusion", "camera", "legs"} <= set(stages), (stages, d.log())
    stages = _settled(d.proc.pid, ("tracking", "upper_body", "fusion"))
    for name in ("tracking", "upper_body", "fusion"):
        if name in stages:      # every thread (ZeroMQ's, onnxruntime's) inherited the policy
            assert _policies(stages[name]) == {os.SCHED_FIFO}, (name, d.log())
    for name in ("camera", "legs"):
        assert os.SCHED_FIFO not in _policies(stages[name]), name
        # priority.camera_path = auto: normal priority beside a real-time chain, not nice +10
        assert os.getpriority(os.PRIO_PROCESS, stages[name]) == 0, name
    assert "90 Hz chain: SCHED_FIFO priority 10" in d.log()


def test_daemon_chain_priority_off(daemon):
    if not hasattr(os, "sched_getscheduler"):
        pytest.skip("no sched_getscheduler on this OS")
    d, stages = _running(daemon, "--set", 'priority.chain="off"')
    assert "fusion" in stages, (stages, d.log())
    assert all(_policies(pid) == {os.SCHED_OTHER} for pid in stages.values())


def test_camera_path_nice_follows_the_chain(monkeypatch):
    from virtooair.config import Config
    cfg = Config()
    monkeypatch.setattr(priority, "_has_cap_sys_nice", lambda: True)
    assert priority.camera_path_nice(cfg, 10) == 0                  # chain real-time: the pose model need not yield
    cfg.priority.camera_path = "configured"
    assert priority.camera_path_nice(cfg, 10) == 10
    cfg.priority.camera_path = "auto"
    _deny_all(monkeypatch)                                          # chain at normal priority: keep nice +10
    assert priority.camera_path_nice(cfg, 10) == 10
    monkeypatch.setattr(priority, "_has_cap_sys_nice", lambda: True)
    cfg.priority.chain = "nice"                                     # only a raised niceness: keep it too
    assert priority.camera_path_nice(cfg, 10) == 10
