"""Replay of the embedded demo session through the real daemon: sample -> publish latency
at the recorded timing (baseline) and at --speed max (lossless lock-step), plus replay
throughput; numbers from each run's own JSON report."""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path

import numpy as np

from ..net import free_port
from . import BenchOptions, Result


def _replay(speed: str, duration: float) -> dict:
    with tempfile.TemporaryDirectory(prefix="vtbench-") as tmp:
        rep = Path(tmp) / "r.json"
        cmd = [sys.executable, "-m", "virtooair", "replay", "--speed", speed, "--report", str(rep),
               "--instance", "bench-" + uuid.uuid4().hex[:6], "--zmq-port", str(free_port()),
               "--metrics-port", str(free_port())]
        if duration:
            cmd += ["--duration", str(duration)]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        if r.returncode != 0 or not rep.exists():
            raise RuntimeError(f"replay --speed {speed} failed ({r.returncode}): {r.stderr[-2000:]}")
        return json.loads(rep.read_text())


def run(opts: BenchOptions) -> list[Result]:
    rt = _replay("1", 4.0 if opts.quick else 0.0)
    mx = _replay("max", 0.0)
    g = "replay of the demo session (real daemon, sample -> publish)"

    def series(d: dict) -> np.ndarray:
        return np.asarray(d["series"]["sample_to_publish_ms"], dtype=float)

    def extra(d: dict) -> dict:
        return {"frames_per_s": d["run"]["publish_rate_hz"], "samples": d["run"]["samples_injected"],
                "dropped": sum(v for k, v in d["dropped"].items() if k != "subscriber_seq_gaps"),
                "wall_s": d["run"]["wall_s"]}
    mx_extra = extra(mx)
    return [
        Result(g, "recorded timing (--speed 1)", "ms", series(rt), extra=extra(rt)),
        Result(g, "as fast as lossless (--speed max)", "ms", series(mx), baseline="recorded timing (--speed 1)",
               target="0 dropped", target_ok=mx_extra["dropped"] == 0, extra=mx_extra),
    ]
