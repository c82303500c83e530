"""Prometheus endpoint of the daemon, served by the supervisor.

Stage processes write counters and histograms into the shared telemetry table; this
collector turns the table, the supervisor's restart bookkeeping and /proc CPU/RSS of
every stage process into metrics at scrape time (no per-frame cost).  Names and
meanings are listed in README.md ("Metrics").
"""
from __future__ import annotations

import os
from typing import Callable, Iterator

from prometheus_client.core import (CounterMetricFamily, GaugeMetricFamily,
                                    HistogramMetricFamily)
from prometheus_client.registry import Collector, CollectorRegistry

from .shm.telemetry import BUCKETS, COUNTERS, HISTOGRAMS, STATUS_NAMES, State, Telemetry

_CLK_TCK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096

_HIST_META = {
    "stage": ("virtooair_stage_latency_seconds", "Input sample time to this stage's output"),
    "publish": ("virtooair_publish_latency_seconds", "Sensor sample time to ZeroMQ send"),
    "camera": ("virtooair_camera_latency_seconds", "Camera frame capture to legs published"),
}
_COUNTER_META = {
    "frames_in": ("virtooair_stage_frames_in_total", "Items a stage read from its input ring"),
    "frames_out": ("virtooair_stage_frames_out_total", "Items a stage wrote to its output ring"),
    "overruns": ("virtooair_ring_overruns_total", "Ring items a slow reader missed (writer lapped it)"),
    "errors": ("virtooair_stage_errors_total", "Recoverable errors inside a stage (bad input, device loss)"),
    "published": ("virtooair_frames_published_total", "Pose frames handed to ZeroMQ"),
    "dropped": ("virtooair_frames_dropped_total", "Frames a stage let go: ZeroMQ send high-water mark "
                "(fusion), camera frames skipped to stay current (legs)"),
    "frames_bad": ("virtooair_camera_frames_bad_total", "Camera frames that were black, overexposed, frozen or invalid"),
    "person_missing": ("virtooair_camera_person_missing_total", "Usable camera frames without a person found"),
    "held": ("virtooair_frames_held_total", "Frames re-published from the last pose while input stopped (STALE_INPUT)"),
}


def proc_stats(pid: int) -> tuple[float, int] | None:
    """(CPU seconds user+system, resident bytes) of a live process from /proc."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            stat = f.read().rsplit(b")", 1)[1].split()
        with open(f"/proc/{pid}/statm", "rb") as f:
            rss_pages = int(f.read().split()[1])
    except (OSError, IndexError, ValueError):
        return None
    # fields after "(comm)": state is index 0, utime index 11, stime index 12
    return (int(stat[11]) + int(stat[12])) / _CLK_TCK, rss_pages * _PAGE


class DaemonCollector(Collector):
    def __init__(self, telemetry: Telemetry, supervisor_pid: int,
                 stage_restarts: Callable[[], dict[str, int]]) -> None:
        self.tel = telemetry
        self.sup_pid = supervisor_pid
        self.restarts = stage_restarts

    def collect(self) -> Iterator:
        rows = [(bytes(r["name"]).decode(), r) for r in self.tel.rows if bytes(r["name"])]
        for h, (name, doc) in _HIST_META.items():
            fam = HistogramMetricFamily(name, doc, labels=["stage"])
            hi = HISTOGRAMS.index(h)
            for stage, r in rows:
                count = int(r["hist_count"][hi])
                if count == 0:
                    continue
                cum, buckets = 0, []
                for edge, n in zip(list(BUCKETS) + [float("inf")], r["hist_buckets"][hi]):
                    cum += int(n)
                    buckets.append(("+Inf" if edge == float("inf") else repr(edge), cum))
                fam.add_metric([stage], buckets, float(r["hist_sum"][hi]))
            yield fam
        for c, (name, doc) in _COUNTER_META.items():
            fam = CounterMetricFamily(name.removesuffix("_total"), doc, labels=["stage"])
            ci = COUNTERS.index(c)
            for stage, r in rows:
                fam.add_metric([stage], float(r["counters"][ci]))
            yield fam
        restarts = self.restarts()
        fam = CounterMetricFamily("virtooair_stage_restarts", "Times the supervisor restarted a stage",
                                  labels=["stage"])
        for stage, _ in rows:
            fam.add_metric([stage], float(restarts.get(stage, 0)))
        yield fam
        up = GaugeMetricFamily("virtooair_stage_up", "1 while the stage process is running", labels=["stage"])
        st = GaugeMetricFamily("virtooair_stage_state", "Stage state (1 for the current one)",
                               labels=["stage", "state"])
        for stage, r in rows:
            state = int(r["state"])
            up.add_metric([stage], 1.0 if state == State.RUNNING else 0.0)
            for s in State:
                st.add_metric([stage, s.name.lower()], 1.0 if s == state else 0.0)
        yield up
        yield st
        status = GaugeMetricFamily("virtooair_stage_status", "A stage's own state (1 for the current one)",
                                   labels=["stage", "status"])
        for stage, r in rows:
            names = STATUS_NAMES.get(stage)
            if names:
                for i, n in enumerate(names):
                    status.add_metric([stage, n], 1.0 if int(r["status"]) == i else 0.0)
        yield status
        cpu = CounterMetricFamily("virtooair_process_cpu_seconds", "CPU time of each daemon process",
                                  labels=["process"])
        rss = GaugeMetricFamily("virtooair_process_resident_memory_bytes", "Resident memory of each daemon process",
                                labels=["process"])
        procs = [("supervisor", self.sup_pid)] + [(s, int(r["pid"])) for s, r in rows if int(r["pid"])]
        for label, pid in procs:
            ps = proc_stats(pid)
            if ps is not None:
                cpu.add_metric([label], ps[0])
                rss.add_metric([label], float(ps[1]))
        yield cpu
        yield rss


def make_registry(collector: DaemonCollector) -> CollectorRegistry:
    reg = CollectorRegistry(auto_describe=False)
    reg.register(collector)
    return reg
