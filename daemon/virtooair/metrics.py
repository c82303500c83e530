"""Prometheus endpoint of the daemon, served by the supervisor.

Stage processes write counters and histograms into the shared telemetry table; this
collector turns the table, the supervisor's restart bookkeeping and /proc CPU/RSS of
every stage process into metrics at scrape time (no per-frame cost).  Names and
meanings are listed in README.md ("Metrics").

``serve`` puts prometheus-client's own WSGI app on a threaded HTTP server, optionally
behind TLS (certificate, and a client CA for mutual TLS) and HTTP basic auth (a
PBKDF2 password hash read from a file, compared in constant time).  Config
validation refuses a non-loopback endpoint without TLS and client authentication.
"""
from __future__ import annotations

import base64
import hashlib
import hmac
import os
import secrets
import socket
import ssl
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING
from wsgiref.simple_server import WSGIRequestHandler, make_server

import numpy as np
from prometheus_client.core import (
    CounterMetricFamily,
    GaugeMetricFamily,
    HistogramMetricFamily,
)
from prometheus_client.exposition import ThreadingWSGIServer, make_wsgi_app
from prometheus_client.registry import Collector, CollectorRegistry

from .pipeline import camera_index
from .shm.telemetry import BUCKETS, COUNTERS, HISTOGRAMS, State, Telemetry, status_names

if TYPE_CHECKING:
    from wsgiref.types import StartResponse, WSGIApplication, WSGIEnvironment

    from .camera_legs.adapt import Rung
    from .config import MetricsConfig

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
    "frames_bad": ("virtooair_camera_frames_bad_total",
                   "Camera frames that were black, overexposed, frozen or invalid"),
    "person_missing": ("virtooair_camera_person_missing_total", "Usable camera frames without a person found"),
    "held": ("virtooair_frames_held_total", "Frames re-published from the last pose while input stopped (STALE_INPUT)"),
    "messages": ("virtooair_output_messages_sent_total", "OSC messages an output stage handed to the network"),
    "send_errors": ("virtooair_output_send_errors_total",
                    "Datagrams an output stage could not send (receiver refused, network unreachable)"),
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
                 stage_restarts: Callable[[], dict[str, int]], legs_ladder: tuple[Rung, ...] = (),
                 standbys: Callable[[], dict[str, int]] | None = None) -> None:
        self.tel = telemetry
        self.standbys = standbys
        """Warm standby processes (label -> pid): not in the table until they take over."""
        self.sup_pid = supervisor_pid
        self.restarts = stage_restarts
        self.legs_ladder = legs_ladder
        """The legs stages' frame-budget rungs (``camera_legs.adapt.ladder_for``): names the rung index in
        their rows."""

    def _budget(self, rows: list) -> Iterator:
        rung = GaugeMetricFamily("virtooair_legs_budget_rung", "A legs stage's frame-budget rung (0 = the "
                                 "configured model at the camera's rate; higher = stepped down)", labels=["stage"])
        what = GaugeMetricFamily("virtooair_legs_budget", "1 for the legs stage's current rung",
                                 labels=["stage", "model", "fps", "background"])
        steps = CounterMetricFamily("virtooair_legs_budget_steps", "Frame-budget steps of a legs stage",
                                    labels=["stage", "direction"])
        down, up = COUNTERS.index("budget_down"), COUNTERS.index("budget_up")
        for stage, r in rows:
            if not self.legs_ladder or not stage.startswith("legs") or camera_index(stage) is None:
                continue
            i = min(int(r["budget_rung"]), len(self.legs_ladder) - 1)
            rung.add_metric([stage], float(i))
            cur = self.legs_ladder[i]
            what.add_metric([stage, cur.model, f"{cur.fps:g}", "on" if cur.background else "off"], 1.0)
            steps.add_metric([stage, "down"], float(r["counters"][down]))
            steps.add_metric([stage, "up"], float(r["counters"][up]))
        yield rung
        yield what
        yield steps

    def collect(self) -> Iterator:
        rows = [(bytes(r["name"]).decode(), r) for r in self.tel.rows if bytes(r["name"])]
        for h, (name, doc) in _HIST_META.items():
            hfam = HistogramMetricFamily(name, doc, labels=["stage"])
            hi = HISTOGRAMS.index(h)
            for stage, r in rows:
                count = int(r["hist_count"][hi])
                if count == 0:
                    continue
                cum, buckets = 0, []
                for edge, n in zip(list(BUCKETS) + [float("inf")], r["hist_buckets"][hi], strict=True):
                    cum += int(n)
                    buckets.append(("+Inf" if edge == float("inf") else repr(edge), cum))
                hfam.add_metric([stage], buckets, float(r["hist_sum"][hi]))
            yield hfam
        for c, (name, doc) in _COUNTER_META.items():
            cfam = CounterMetricFamily(name.removesuffix("_total"), doc, labels=["stage"])
            ci = COUNTERS.index(c)
            for stage, r in rows:
                cfam.add_metric([stage], float(r["counters"][ci]))
            yield cfam
        restarts = self.restarts()
        rfam = CounterMetricFamily("virtooair_stage_restarts", "Times the supervisor restarted a stage",
                                   labels=["stage"])
        for stage, _ in rows:
            rfam.add_metric([stage], float(restarts.get(stage, 0)))
        yield rfam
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
            names = status_names(stage)
            if names:
                for i, n in enumerate(names):
                    status.add_metric([stage, n], 1.0 if int(r["status"]) == i else 0.0)
        yield status
        yield from self._budget(rows)
        age = GaugeMetricFamily("virtooair_output_last_send_age_seconds",
                                "Seconds since an output stage last sent a datagram", labels=["stage"])
        now = time.monotonic_ns()
        for stage, r in rows:
            if int(r["last_send_ns"]):
                age.add_metric([stage], max(0.0, (now - int(r["last_send_ns"])) * 1e-9))
        yield age
        yield from _per_camera(rows)
        cpu = CounterMetricFamily("virtooair_process_cpu_seconds", "CPU time of each daemon process",
                                  labels=["process"])
        rss = GaugeMetricFamily("virtooair_process_resident_memory_bytes", "Resident memory of each daemon process",
                                labels=["process"])
        procs = [("supervisor", self.sup_pid)] + [(s, int(r["pid"])) for s, r in rows if int(r["pid"])]
        if self.standbys is not None:
            procs += list(self.standbys().items())
        for label, pid in procs:
            ps = proc_stats(pid)
            if ps is not None:
                cpu.add_metric([label], ps[0])
                rss.add_metric([label], float(ps[1]))
        yield cpu
        yield rss


def _per_camera(rows: list[tuple[str, np.ndarray]]) -> Iterator:
    """The camera and legs stages' rows again, labelled by camera (0 = ``camera`` /
    ``legs``, 1 = ``camera1`` / ``legs1``, ...), with how the fusion used each view."""
    fams: dict[str, GaugeMetricFamily | CounterMetricFamily] = {
        "up": GaugeMetricFamily("virtooair_camera_up", "1 while the camera's capture and legs stages both run",
                                labels=["camera"]),
        "capture": GaugeMetricFamily("virtooair_camera_capture_status", "The camera's capture state (1 for the "
                                     "current one)", labels=["camera", "status"]),
        "legs": GaugeMetricFamily("virtooair_camera_legs_status", "The camera's legs state (1 for the current one)",
                                  labels=["camera", "status"]),
        "frames": CounterMetricFamily("virtooair_camera_frames", "Frames the camera delivered", labels=["camera"]),
        "legs_frames": CounterMetricFamily("virtooair_camera_legs_frames", "Leg estimates made from the camera",
                                           labels=["camera"]),
        "weight": GaugeMetricFamily("virtooair_camera_view_weight", "The camera's share of the combined legs "
                                    "(several cameras)", labels=["camera"]),
        "dropped": CounterMetricFamily("virtooair_camera_view_dropped", "Estimates of the camera the fusion dropped "
                                       "for disagreeing with the other views and the body", labels=["camera"]),
        "rejected": CounterMetricFamily("virtooair_camera_view_rejected", "Estimates of the camera the fusion left "
                                        "out: its person does not fit the upper body", labels=["camera"]),
    }
    running: dict[str, list[bool]] = {}
    for stage, r in rows:
        i = camera_index(stage)
        if i is None:
            continue
        cam, kind = str(i), stage.rstrip("0123456789")
        running.setdefault(cam, []).append(int(r["state"]) == State.RUNNING)
        names = status_names(stage) or ()
        for k, n in enumerate(names):
            fams["capture" if kind == "camera" else "legs"].add_metric([cam, n], 1.0 if int(r["status"]) == k else 0.0)
        out = float(r["counters"][COUNTERS.index("frames_out")])
        if kind == "camera":
            fams["frames"].add_metric([cam], out)
        else:
            fams["legs_frames"].add_metric([cam], out)
            fams["weight"].add_metric([cam], float(r["view_weight"]))
            fams["dropped"].add_metric([cam], float(r["view_dropped"]))
            fams["rejected"].add_metric([cam], float(r["view_rejected"]))
    for cam, up in running.items():
        fams["up"].add_metric([cam], 1.0 if all(up) and len(up) == 2 else 0.0)
    yield from fams.values()


def make_registry(collector: DaemonCollector) -> CollectorRegistry:
    reg = CollectorRegistry(auto_describe=False)
    reg.register(collector)
    return reg


# ---- serving ------------------------------------------------------------------------
_HASH = "pbkdf2_sha256"
_ITERATIONS = 200_000


class BasicAuthError(ValueError):
    """Unreadable or malformed basic-auth file; the message says what is wrong."""


def hash_password(password: str, iterations: int = _ITERATIONS) -> str:
    """``pbkdf2_sha256$iterations$salt_hex$hash_hex`` of ``password``, for the basic-auth file."""
    salt = secrets.token_bytes(16)
    digest = hashlib.pbkdf2_hmac("sha256", password.encode(), salt, iterations)
    return f"{_HASH}${iterations}${salt.hex()}${digest.hex()}"


class BasicAuth:
    """One user's credentials, as read from ``user:pbkdf2_sha256$iterations$salt$hash``."""

    def __init__(self, user: str, iterations: int, salt: bytes, digest: bytes) -> None:
        self.user, self.iterations, self.salt, self.digest = user.encode(), iterations, salt, digest
        # PBKDF2 is slow on purpose: a verified header is remembered (as its hash) so a
        # scraper costs one derivation, and the lock keeps failed guesses to one core.
        self._lock = threading.Lock()
        self._accepted: bytes | None = None

    def check(self, header: str) -> bool:
        """True when ``header`` (an Authorization value) carries this user and password."""
        seen = hashlib.sha256(header.encode("utf-8", "replace")).digest()
        with self._lock:
            if self._accepted is not None and hmac.compare_digest(seen, self._accepted):
                return True
            scheme, _, b64 = header.partition(" ")
            if scheme.lower() != "basic":
                return False
            try:
                user, sep, password = base64.b64decode(b64.strip(), validate=True).partition(b":")
            except ValueError:
                return False
            derived = hashlib.pbkdf2_hmac("sha256", password, self.salt, self.iterations)
            ok = bool(sep) & hmac.compare_digest(user, self.user) & hmac.compare_digest(derived, self.digest)
            if ok:
                self._accepted = seen
            return ok


def read_basic_auth(path: Path) -> BasicAuth:
    try:
        text = path.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as e:
        raise BasicAuthError(f"cannot read {path}: {e}") from None
    user, _, spec = text.partition(":")
    parts = spec.split("$")
    if not user or "\n" in text or len(parts) != 4 or parts[0] != _HASH:
        raise BasicAuthError(f"{path}: expected one line \"user:{_HASH}$iterations$salt_hex$hash_hex\" "
                             "(see virtooair.metrics.hash_password)")
    try:
        iterations, salt, digest = int(parts[1]), bytes.fromhex(parts[2]), bytes.fromhex(parts[3])
    except ValueError:
        raise BasicAuthError(f"{path}: iterations, salt or hash is not a number / hex") from None
    if not 1 <= iterations <= 10_000_000 or not salt or len(digest) != 32:
        raise BasicAuthError(f"{path}: iterations outside 1..10000000, empty salt or a hash that is not SHA-256")
    return BasicAuth(user, iterations, salt, digest)


def _with_basic_auth(app: WSGIApplication, auth: BasicAuth) -> WSGIApplication:
    def guarded(environ: WSGIEnvironment, start_response: StartResponse) -> Iterable[bytes]:
        if auth.check(environ.get("HTTP_AUTHORIZATION", "")):
            return app(environ, start_response)
        start_response("401 Unauthorized", [("WWW-Authenticate", 'Basic realm="virtooair", charset="UTF-8"'),
                                            ("Content-Type", "text/plain; charset=utf-8")])
        return [b"authentication required\n"]
    return guarded


class _QuietHandler(WSGIRequestHandler):
    # A client that connects and sends nothing (or stalls the TLS handshake) costs one
    # request thread for this long, never the accepting thread.
    timeout = 10

    def log_message(self, format: str, *args: object) -> None:
        """Scrapes are not logged (one line per scrape would flood the daemon's log)."""


def _tls_context(m: MetricsConfig) -> ssl.SSLContext:
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    ctx.minimum_version = ssl.TLSVersion.TLSv1_2
    ctx.load_cert_chain(m.tls_cert_file, m.tls_key_file)
    if m.tls_client_ca_file:
        ctx.load_verify_locations(cafile=m.tls_client_ca_file)
        ctx.verify_mode = ssl.CERT_REQUIRED
    return ctx


def serve(m: MetricsConfig, registry: CollectorRegistry) -> tuple[ThreadingWSGIServer, threading.Thread]:
    """Serve /metrics as ``m`` says (TLS and basic auth when configured) on a daemon
    thread; stop it with ``server.shutdown(); server.server_close()``.  Raises OSError
    (port taken, unreadable certificate), ssl.SSLError or BasicAuthError."""
    app = make_wsgi_app(registry)
    if m.basic_auth_file:
        app = _with_basic_auth(app, read_basic_auth(Path(m.basic_auth_file)))

    class Server(ThreadingWSGIServer):
        address_family = socket.AF_INET6 if ":" in m.host else socket.AF_INET

    ctx = _tls_context(m) if m.tls_cert_file else None
    httpd = make_server(m.host, m.port, app, Server, handler_class=_QuietHandler)
    if ctx is not None:
        # The handshake runs on the request's first read, in its own thread.
        httpd.socket = ctx.wrap_socket(httpd.socket, server_side=True, do_handshake_on_connect=False)
    thread = threading.Thread(target=httpd.serve_forever, name="metrics", daemon=True)
    thread.start()
    return httpd, thread
