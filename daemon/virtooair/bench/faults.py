"""Fault handling of a live daemon, timed: how long each stage takes to be back after a
SIGKILL, the upper body's frame rate while the camera process hangs (SIGSTOP), and how
long SIGTERM takes to stop the daemon.  tests/reliability checks that these things
happen; here is how fast.
"""
from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from ..protocol import v1
from ..publish.subscriber import POSE_AND_STATUS, Subscriber, is_held
from . import BenchOptions, Result
from .pipeline import start_daemon, stop_daemon

G_RESTART = "faults: SIGKILLed stage -> its own frames again (live daemon, 90 Hz)"
G_CAMERA = "faults: camera process hung (SIGSTOP) -> upper body keeps its rate"
G_STOP = "faults: SIGTERM -> daemon exited"
TOPOLOGIES = {"merged": ("tracking", "fusion"), "split": ("tracking", "upper_body", "fusion")}
"""hot_path.topology -> the 90 Hz path's stages killed in turn (merged: fusion solves the
upper body and has a warm standby)."""
RESTART_BUDGET_MS = 1000.0
RATE_HZ = 90.0


def _pids(sub: Subscriber) -> dict[str, int]:
    for _ in range(50):
        _, st = sub.frames(0.2)
        if st and all(s["pid"] for s in st[-1].stages.values()):
            return {k: int(s["pid"]) for k, s in st[-1].stages.items()}
    raise RuntimeError("no status frame with every stage's pid")


def _own_work(f: v1.PoseFrame, stage: str) -> bool:
    """Does this frame show the killed stage's own work again?"""
    if f.flags & (v1.Flag.STALE_INPUT | v1.Flag.DEGRADED):
        return False
    if stage in ("upper_body", "fusion"):          # fusion solves it in the merged topology
        return bool((f.src == v1.JointSource.LEARNED_IK).any() or (f.src == v1.JointSource.CCD).any())
    return True


def _recovery_ms(sub: Subscriber, pid: int, stage: str) -> float:
    sub.frames(0.3)
    t_kill = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    while time.monotonic() - t_kill < 10:
        for f in sub.frames(0.02)[0]:
            if _own_work(f, stage):
                return (time.monotonic() - t_kill) * 1e3
    return float("inf")  # not back in 10 s: counts against the budget


def _sigterm_ms(proc: subprocess.Popen) -> float:
    t0 = time.monotonic()
    stop_daemon(proc)
    return (time.monotonic() - t0) * 1e3 if proc.returncode == 0 else float("inf")


def _restarts(rounds: int, topology: str) -> tuple[dict[str, list[float]], float]:
    # Each kill is a crash of its own, not a crash loop: with the default 10 s the third
    # kill of a stage would wait out the doubled restart backoff (0.8 s), which is the
    # supervisor protecting itself, not the restart time this measures.
    proc, zport, _, _ = start_daemon(["--set", f'hot_path.topology="{topology}"',
                                      "--set", "supervisor.stable_after_s=1.0"])
    stages = TOPOLOGIES[topology]
    out: dict[str, list[float]] = {s: [] for s in stages}
    try:
        with Subscriber(zport, topics=POSE_AND_STATUS) as sub:
            if not sub.wait_first(30):
                raise RuntimeError("the daemon published no frame in 30 s")
            time.sleep(1.0)
            for _ in range(rounds):
                for stage in stages:
                    time.sleep(1.0)          # a standby started after the last kill has loaded
                    out[stage].append(_recovery_ms(sub, _pids(sub)[stage], stage))
                    sub.frames(1.0)
    finally:
        stop_ms = _sigterm_ms(proc)
    return out, stop_ms


def _camera_stall(seconds: float) -> tuple[float, float]:
    import cv2
    with tempfile.TemporaryDirectory(prefix="vtbench-") as tmp:
        video = Path(tmp) / "v.avi"
        w = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (640, 480))
        rng = np.random.default_rng(0)
        for _ in range(30):
            w.write(rng.integers(0, 255, (480, 640, 3), dtype=np.uint8))
        w.release()
        proc, zport, _, _ = start_daemon(["--set", "camera.enabled=true", "--set", 'camera.source="video"',
                                          "--set", f'camera.video_path="{video}"'])
        try:
            with Subscriber(zport, topics=POSE_AND_STATUS) as sub:
                if not sub.wait_first(30):
                    raise RuntimeError("the daemon published no frame in 30 s")
                time.sleep(3.0)
                cam = _pids(sub)["camera"]
                os.kill(cam, signal.SIGSTOP)
                try:
                    sub.frames(0.5)
                    poses, _ = sub.frames(seconds)
                finally:
                    os.kill(cam, signal.SIGCONT)
        finally:
            stop_ms = _sigterm_ms(proc)
    fresh = [f for f in poses if not is_held(f)]
    return len(fresh) / seconds, stop_ms


def run(opts: BenchOptions) -> list[Result]:
    rounds = 1 if opts.quick else 3
    results = []
    stops = []
    for topology in TOPOLOGIES:
        restarts, stop_ms = _restarts(rounds, topology)
        stops.append(stop_ms)
        results += [Result(G_RESTART, f"{stage} ({topology} topology)", "ms", np.array(ms),
                           target=f"max <= {RESTART_BUDGET_MS:.0f} ms", target_ok=max(ms) <= RESTART_BUDGET_MS)
                    for stage, ms in restarts.items()]
    rate, stop_b = _camera_stall(3.0)
    stops.append(stop_b)
    results.append(Result(G_CAMERA, "fresh frames/s during a 3 s stall", "Hz", np.array([rate]),
                          target=f">= {0.9 * RATE_HZ:.0f} Hz (90 % of {RATE_HZ:.0f})",
                          target_ok=rate >= 0.9 * RATE_HZ))
    results.append(Result(G_STOP, "SIGTERM -> exit 0", "ms", np.array(stops), target="max <= 2000 ms",
                          target_ok=max(stops) <= 2000.0))
    return results
