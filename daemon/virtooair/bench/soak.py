"""Soak run: the daemon on a looping replay (90 Hz) plus a 30 fps camera for a long
time, watched from outside like a user would: a subscriber records every frame and
/metrics is scraped every few seconds.

Pass criteria (README "Reliability"): resident memory growth <= 5 MB per process
(after a warm-up tenth of the run), dropped frames <= 0.1 %, and a stable p99 latency
(the last window's p99 at most 1.5x the first window's + 0.5 ms).
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..net import free_port
from ..publish.subscriber import Subscriber, is_held, publish_latency_ms

RSS_GROWTH_MB = 5.0
DROPPED_FRACTION = 0.001


@dataclass
class _Log:
    t: list[float] = field(default_factory=list)
    seq: list[int] = field(default_factory=list)
    lat_ms: list[float] = field(default_factory=list)
    stale: int = 0


def _subscribe(port: int, log: _Log, stop: threading.Event) -> None:
    with Subscriber(port, rcvhwm=100000) as sub:
        while not stop.is_set():
            for m in sub.recv(0.1):
                if m.pose is None:
                    continue
                log.t.append(m.t_recv / 1e9)
                log.seq.append(m.pose.seq)  # held frames use seq numbers too: keep them for the gap count
                if is_held(m.pose):
                    log.stale += 1
                    log.lat_ms.append(np.nan)  # a re-sent pose has no fresh sample latency
                else:
                    log.lat_ms.append(publish_latency_ms(m.pose))


def _rss(port: int) -> dict[str, float]:
    from prometheus_client.parser import text_string_to_metric_families
    body = urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=5).read().decode()
    for fam in text_string_to_metric_families(body):
        if fam.name == "virtooair_process_resident_memory_bytes":
            return {s.labels["process"]: s.value / 1e6 for s in fam.samples}
    return {}


def _camera_video(path: Path) -> None:
    import cv2
    rng = np.random.default_rng(0)
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (640, 480))
    base = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    for _ in range(90):
        w.write(np.clip(base.astype(int) + rng.integers(-6, 7, base.shape), 0, 255).astype(np.uint8))
    w.release()


def soak(seconds: float, camera: bool = True, out: Path | None = None, window_s: float | None = None,
         send_hwm: int | None = None) -> dict:
    """``send_hwm`` overrides publish.send_hwm (the default 8 frames drop whenever the
    subscriber is not scheduled for ~90 ms, which a loaded machine does now and then)."""
    window = window_s or min(300.0, max(10.0, seconds / 4))
    zport, mport = free_port(), free_port()
    with tempfile.TemporaryDirectory() as tmp:
        args = [sys.executable, "-m", "virtooair", "run", "--instance", "soak-" + uuid.uuid4().hex[:6],
                "--zmq-port", str(zport), "--metrics-port", str(mport), "--source", "replay",
                "--set", 'source.replay.file="demo"', "--set", "source.replay.loop=true"]
        if send_hwm is not None:
            args += ["--set", f"publish.send_hwm={send_hwm}"]
        if camera:
            video = Path(tmp) / "cam.avi"
            _camera_video(video)
            args += ["--set", "camera.enabled=true", "--set", 'camera.source="video"',
                     "--set", f'camera.video_path="{video}"']
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        log, stop = _Log(), threading.Event()
        th = threading.Thread(target=_subscribe, args=(zport, log, stop), daemon=True)
        th.start()
        rss: list[tuple[float, dict[str, float]]] = []
        t0 = time.monotonic()
        try:
            time.sleep(5.0)  # start-up
            t_start = time.monotonic()
            while time.monotonic() - t_start < seconds and proc.poll() is None:
                time.sleep(min(5.0, max(0.0, seconds - (time.monotonic() - t_start))))
                try:
                    rss.append((time.monotonic() - t_start, _rss(mport)))
                except OSError:
                    pass
            t_end = time.monotonic()
        finally:
            stop.set()
            th.join(5)
            proc.send_signal(signal.SIGTERM)
            try:
                _, err = proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                _, err = proc.communicate()
    t = np.array(log.t)
    keep = t >= t_start
    seq, lat, t = np.array(log.seq)[keep], np.array(log.lat_ms)[keep], t[keep]
    expected = int(seq[-1] - seq[0] + 1) if seq.size else 0
    dropped = expected - int(np.unique(seq).size)
    first = lat[(t < t_start + window) & np.isfinite(lat)]
    last = lat[(t >= t_end - window) & np.isfinite(lat)]
    lat = lat[np.isfinite(lat)]
    p99_first = float(np.percentile(first, 99)) if first.size else float("nan")
    p99_last = float(np.percentile(last, 99)) if last.size else float("nan")
    warm = [r for ts, r in rss if ts >= seconds * 0.1]
    growth = {}
    if len(warm) >= 2:
        for k in warm[0]:
            if k in warm[-1]:
                growth[k] = warm[-1][k] - warm[0][k]
    report: dict[str, Any] = {
        "seconds": seconds, "camera": camera, "frames": int(lat.size), "expected": expected, "dropped": dropped,
        "dropped_fraction": dropped / expected if expected else 1.0, "stale_frames": log.stale,
        "window_s": window, "p99_ms_first": p99_first, "p99_ms_last": p99_last,
        "p50_ms": float(np.median(lat)) if lat.size else float("nan"),
        "rss_mb_first": warm[0] if warm else {}, "rss_mb_last": warm[-1] if warm else {},
        "rss_growth_mb": growth, "daemon_exit": proc.returncode, "wall_s": time.monotonic() - t0,
    }
    report["checks"] = {
        "rss_growth": bool(growth) and max(growth.values()) <= RSS_GROWTH_MB,
        "dropped": report["dropped_fraction"] <= DROPPED_FRACTION,
        "p99_stable": p99_last <= 1.5 * p99_first + 0.5,
        "clean_exit": proc.returncode == 0,
    }
    report["ok"] = all(report["checks"].values())
    if not report["ok"]:
        report["daemon_stderr_tail"] = (err or "")[-3000:]
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(report, indent=1) + "\n")
    return report


def format_report(r: dict) -> str:
    lines = [f"soak {r['seconds']:.0f} s ({'replay 90 Hz + camera 30 fps' if r['camera'] else 'replay 90 Hz'}): "
             f"{r['frames']} frames, dropped {r['dropped']} ({100 * r['dropped_fraction']:.3f} %), "
             f"{r['stale_frames']} held",
             f"latency p50 {r['p50_ms']:.3f} ms; p99 first {r['window_s']:.0f} s {r['p99_ms_first']:.3f} ms, "
             f"last {r['window_s']:.0f} s {r['p99_ms_last']:.3f} ms",
             "RSS growth (MB): " + ", ".join(f"{k} {v:+.2f}" for k, v in sorted(r["rss_growth_mb"].items())),
             "checks: " + ", ".join(f"{k} {'ok' if v else 'FAILED'}" for k, v in r["checks"].items())]
    return "\n".join(lines)
