"""The 90 Hz path (tracker sample -> published frame) A/B, and a long run beside a camera.

``live_ab`` (run by ``bench --only upper_body``): one daemon after another in the same
run, devices-only samples (what a real headset gives: the fusion does the stance or
learned legs, spine, grounding), measured at a subscriber from the frames themselves:

- the ground-truth-only daemon (no learned upper body): the baseline;
- ``hot_path.topology`` split (upper body its own process) vs merged (solved in the
  fusion process), each with ``hot_path.compiled`` off (Python) and on (the C library);
- merged and compiled without the pre-warm (``fusion.prewarm_lead_ms = 0``): what the
  pre-warm's extra wake-up per period buys in latency and costs in CPU.

Per configuration: sample -> published p50/p99 and each stage's CPU (``/proc``, both
processes of a stage with a standby summed).  ``run`` (``bench --only hot_path``): 10
minutes at 90 Hz with one 30 fps camera (a video file), whole-daemon CPU.
"""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from ..metrics import proc_stats
from ..publish.subscriber import POSE_AND_STATUS, Subscriber, publish_latency_ms
from . import BenchOptions, Result
from .pipeline import start_daemon, stop_daemon

G_AB = "hot path: sample -> published at 90 Hz, devices only (live daemons, A/B in one run)"
G_LONG = "hot path: long run at 90 Hz + one 30 fps camera (whole daemon)"
BASELINE = "ground truth only (no learned upper body)"
DEVICES = ["--set", "source.synthetic.ground_truth=false"]
CONFIGS: tuple[tuple[str, list[str]], ...] = (
    (BASELINE, ["--set", "upper_body.enabled=false"]),
    ("split, Python", DEVICES + ["--set", 'hot_path.topology="split"', "--set", 'hot_path.compiled="off"']),
    ("split, compiled", DEVICES + ["--set", 'hot_path.topology="split"', "--set", 'hot_path.compiled="on"']),
    ("merged, Python", DEVICES + ["--set", 'hot_path.topology="merged"', "--set", 'hot_path.compiled="off"']),
    ("merged, compiled", DEVICES + ["--set", 'hot_path.topology="merged"', "--set", 'hot_path.compiled="on"']),
    ("merged, compiled, no pre-warm", DEVICES + ["--set", 'hot_path.topology="merged"', "--set",
                                                 'hot_path.compiled="on"', "--set", "fusion.prewarm_lead_ms=0"]),
)
TARGET = "merged, compiled"
CHAIN = ("tracking", "upper_body", "fusion")


def _children(pid: int) -> dict[int, str]:
    """The daemon's stage processes: pid -> stage name (from ``virtooair stage NAME``)."""
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat", "rb") as f:
                ppid = int(f.read().rsplit(b")", 1)[1].split()[1])
            if ppid != pid:
                continue
            with open(f"/proc/{d}/cmdline", "rb") as f:
                argv = f.read().split(b"\0")
        except (OSError, ValueError, IndexError):
            continue
        if b"stage" in argv:
            out[int(d)] = argv[argv.index(b"stage") + 1].decode()
    return out


def _cpu(pid: int) -> dict[str, float]:
    """CPU seconds by stage (processes of one stage summed) and of the supervisor."""
    out: dict[str, float] = {"supervisor": (proc_stats(pid) or (0.0, 0))[0]}
    for child, name in _children(pid).items():
        ps = proc_stats(child)
        if ps is not None:
            out[name] = out.get(name, 0.0) + ps[0]
    return out


def _window(port: int, pid: int, seconds: float, warmup: float) -> tuple[np.ndarray, dict[str, float], int]:
    """(sample -> published ms, CPU % of a core by stage over the window, seq gaps)."""
    with Subscriber(port, topics=POSE_AND_STATUS) as sub:
        if not sub.wait_first(60):
            raise RuntimeError("the daemon published no frame in 60 s")
        sub.frames(warmup)
        gaps0 = sub.stats.gaps
        c0, t0 = _cpu(pid), time.monotonic()
        poses, _ = sub.frames(seconds)
        c1, dt = _cpu(pid), time.monotonic() - t0
        gaps = sub.stats.gaps - gaps0
    lat = np.array([publish_latency_ms(p) for p in poses])
    return lat, {k: 100.0 * (v - c0.get(k, 0.0)) / dt for k, v in c1.items()}, gaps


def live_ab(secs: float) -> list[Result]:
    out: list[Result] = []
    lat: dict[str, np.ndarray] = {}
    for label, args in CONFIGS:
        proc, zport, _, _ = start_daemon(args)
        try:
            lat[label], cpu, gaps = _window(zport, proc.pid, secs, warmup=4.0)
        finally:
            stop_daemon(proc)
        chain = sum(v for k, v in cpu.items() if k in CHAIN)
        st = {"p50": float(np.median(lat[label])), "p99": float(np.percentile(lat[label], 99))} \
            if lat[label].size else {"p50": float("inf"), "p99": float("inf")}
        target, ok = "", None
        extra: dict = {"seq_gaps": gaps, "frames_per_s": lat[label].size / secs,
                       "cpu_percent": {k: round(v, 2) for k, v in cpu.items()}, "cpu_90hz_path_percent": chain}
        if label == TARGET and BASELINE in lat and lat[BASELINE].size:
            base = {"p50": float(np.median(lat[BASELINE])), "p99": float(np.percentile(lat[BASELINE], 99))}
            extra["over_baseline_p50"] = st["p50"] / base["p50"]
            extra["over_baseline_p99"] = st["p99"] / base["p99"]
            target = "p50 <= 0.4 ms, p99 <= 1.0 ms, <= 1.5x baseline (p50 and p99), 90 Hz path CPU <= 10 %"
            ok = (st["p50"] <= 0.4 and st["p99"] <= 1.0 and extra["over_baseline_p50"] <= 1.5
                  and extra["over_baseline_p99"] <= 1.5 and chain <= 10.0)
        out.append(Result(G_AB, f"sample -> published: {label}", "ms", lat[label], target=target, target_ok=ok,
                          baseline=None if label == BASELINE else f"sample -> published: {BASELINE}", extra=extra))
        for stage in CHAIN:
            if stage in cpu:
                out.append(Result(G_AB, f"CPU {stage}: {label}", "%", np.array([cpu[stage]])))
        out.append(Result(G_AB, f"CPU 90 Hz path (tracking + upper body + fusion): {label}", "%",
                          np.array([chain]), target="<= 10 %" if label == TARGET else "",
                          target_ok=chain <= 10.0 if label == TARGET else None))
    return out


def long_run(secs: float) -> list[Result]:
    from .camera import make_video
    with tempfile.TemporaryDirectory(prefix="vtbench-") as tmp:
        video = Path(tmp) / "v.avi"
        what = make_video(video)
        proc, zport, _, _ = start_daemon(DEVICES + ["--set", "camera.enabled=true", "--set", 'camera.source="video"',
                                                    "--set", f'camera.video_path="{video}"'])
        try:
            lat, cpu, gaps = _window(zport, proc.pid, secs, warmup=8.0)
        finally:
            stop_daemon(proc)
    total = sum(cpu.values())
    g = f"{G_LONG}, {secs / 60:.0f} min, camera: {what}"
    out = [Result(g, "sample -> published", "ms", lat, target="p99 <= 1.0 ms",
                  target_ok=bool(lat.size) and float(np.percentile(lat, 99)) <= 1.0,
                  extra={"seq_gaps": gaps, "frames_per_s": lat.size / secs}),
           Result(g, "CPU whole daemon (all processes)", "%", np.array([total]),
                  extra={"cpu_percent": {k: round(v, 2) for k, v in cpu.items()}})]
    out += [Result(g, f"CPU {k}", "%", np.array([v])) for k, v in sorted(cpu.items())]
    return out


def run(opts: BenchOptions) -> list[Result]:
    return long_run(30.0 if opts.quick else 600.0)
