"""`virtooair run`: start one process per stage, restart crashed ones, stop cleanly.

Start-up order: take the instance lock (a second daemon with the same instance is
refused), remove stale shared memory of a killed daemon, check the ports, create the
rings and the telemetry table, serve /metrics, spawn the stages.  A stage that exits
unexpectedly is restarted with exponential backoff while the others keep running; a
stage that exits with CONFIG (configuration problem) stops the daemon with CONFIG.
The topology (``pipeline.resolve``) is decided once here and handed to every stage.
SIGINT/SIGTERM stop everything within ``stop_timeout_s`` + a little, then the
segments are unlinked.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from prometheus_client.exposition import ThreadingWSGIServer

from . import exit_codes, pipeline, priority
from .camera_legs.adapt import ladder_for
from .config import Config, to_dict
from .metrics import DaemonCollector, make_registry
from .metrics import serve as serve_metrics
from .native import NativeUnavailable
from .publish.zmq_publisher import BindError, check_bindable
from .shm import registry
from .shm.ring import Ring, RingError, segment_name
from .shm.telemetry import COUNTERS, State, Telemetry

log = logging.getLogger("virtooair.supervisor")


class StartupError(RuntimeError):
    """Cannot start (exit code CONFIG): message says what to do."""


@dataclasses.dataclass
class _Child:
    spec: pipeline.StageSpec
    standby: bool = False
    """One of the two processes of a stage with a warm standby (``stages.standby``):
    whichever holds the lock is active and owns the stage's telemetry row."""
    proc: subprocess.Popen | None = None
    state: State = State.STOPPED
    restarts: int = 0
    consecutive: int = 0
    started_at: float = 0.0
    restart_at: float = 0.0


def _describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with code {code}"


class Supervisor:
    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.instance = cfg.daemon.instance
        self._lock = registry.InstanceLock(self.instance)
        self._rings: list[Ring] = []
        self._tel: Telemetry | None = None
        self._children: dict[str, _Child] = {}
        self._stop = False
        self._tmpdir: Path | None = None
        self._http: tuple[ThreadingWSGIServer, threading.Thread] | None = None
        self.exit_code = exit_codes.OK
        self.final_stats: dict[str, dict[str, int]] = {}
        """Each stage's restarts and counters when the daemon stopped (``record`` reads the recorder's)."""
        try:
            self.topology = pipeline.resolve(cfg)
            self._resolve_error: str | None = None
        except NativeUnavailable as e:     # hot_path.compiled = "on" without the library
            self.topology = pipeline.resolve(dataclasses.replace(cfg, hot_path=dataclasses.replace(
                cfg.hot_path, compiled="off")))
            self._resolve_error = f"{e} (install a C compiler, or set hot_path.compiled = \"auto\")"

    # ---- start-up -------------------------------------------------------------------
    def _start(self) -> None:
        if self._resolve_error is not None:
            raise StartupError(self._resolve_error)
        try:
            got = self._lock.acquire()
        except PermissionError as e:
            raise StartupError(f"cannot create the instance lock in {registry.SHM_DIR}: {e}") from None
        if not got:
            raise StartupError(f"another virtooair daemon (pid {self._lock.holder_pid()}) runs instance "
                               f"{self.instance!r}; stop it or choose another daemon.instance")
        registry.remove_stale(self.instance)
        p, m = self.cfg.publish, self.cfg.metrics
        try:
            check_bindable(p.host, p.port)
        except BindError as e:
            raise StartupError(f"{e} (set publish.port or --zmq-port)") from None
        specs = self.topology.stages
        try:
            for r in self.topology.rings:
                self._rings.append(Ring.create(segment_name(self.instance, r.name), r.dtype, r.slots))
            self._tel = Telemetry.create(segment_name(self.instance, "telemetry"), [s.name for s in specs])
        except (RingError, OSError) as e:
            raise StartupError(f"cannot create shared memory: {e}") from None
        if m.enabled:
            reg = make_registry(DaemonCollector(self._tel, os.getpid(),
                                                self._restart_counts,
                                                ladder_for(self.cfg) if self.topology.parts.camera else (),
                                                self._standby_pids))
            try:
                self._http = serve_metrics(m, reg)
            except (OSError, ValueError) as e:
                raise StartupError(f"cannot serve metrics on {m.host}:{m.port}: {getattr(e, 'strerror', None) or e} "
                                   "(set metrics.port or --metrics-port; check metrics.tls_* files)") from None
        self._tmpdir = Path(tempfile.mkdtemp(prefix=f"virtooair-{self.instance}-"))
        self._config_json = self._tmpdir / "config.json"
        self._config_json.write_text(json.dumps(to_dict(self.cfg)))
        self._topology_json = self._tmpdir / "topology.json"
        self._topology_json.write_text(self.topology.to_json())
        for s in specs:
            self._children[s.name] = _Child(s, standby=s.standby)
            if s.standby:
                self._children[f"{s.name} (standby)"] = _Child(s, standby=True)
        pr = self.cfg.priority
        self.chain_priority = priority.plan(pr.chain, pr.realtime_priority, pr.chain_nice)
        priority.log_plan(self.chain_priority, pr.chain)
        log.info("90 Hz path: %s topology, %s", "merged" if self.topology.parts.merged else "split",
                 "compiled (C)" if self.topology.parts.compiled else "Python reference")
        log.info("instance %r: publishing on tcp://%s:%d, metrics %s", self.instance, p.host, p.port,
                 f"http{'s' if m.tls_cert_file else ''}://{m.host}:{m.port}/metrics" if m.enabled else "off")

    def _spawn(self, c: _Child) -> None:
        assert self._tmpdir is not None
        cmd = [sys.executable, "-m", "virtooair", "stage", c.spec.name, "--config-json", str(self._config_json),
               "--topology-json", str(self._topology_json)]
        if c.standby:
            cmd += ["--standby-lock", str(self._tmpdir / f"{c.spec.name}.active")]
        c.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL)
        c.started_at = time.monotonic()
        c.state = State.RUNNING
        if not c.standby:   # with a standby, the process holding the lock writes the row
            self._row(c).set_state(State.RUNNING, c.proc.pid)
        log.info("stage %s started (pid %d)%s", c.spec.name, c.proc.pid,
                 " (one of two: active or standby)" if c.standby else "")

    def _restart_counts(self) -> dict[str, int]:
        """Restarts per stage (a stage with a standby: both its processes together)."""
        out: dict[str, int] = {}
        for c in self._children.values():
            out[c.spec.name] = out.get(c.spec.name, 0) + c.restarts
        return out

    def _standby_pids(self) -> dict[str, int]:
        """The waiting standby of each stage that has one ("fusion_standby" -> pid): the
        running process of the pair that is not the one in the stage's telemetry row."""
        assert self._tel is not None
        out = {}
        for c in self._children.values():
            if c.standby and c.proc is not None and c.proc.poll() is None:
                if int(self._tel.rows[self._tel.index(c.spec.name)]["pid"]) != c.proc.pid:
                    out[f"{c.spec.name}_standby"] = c.proc.pid
        return out

    def _sibling_alive(self, c: _Child) -> bool:
        """A stage with a standby: is its other process running (it is, or becomes, active)?"""
        return any(o is not c and o.spec.name == c.spec.name and o.proc is not None and o.proc.poll() is None
                   for o in self._children.values())

    def _row(self, c: _Child):
        assert self._tel is not None
        return self._tel.stage(c.spec.name)

    # ---- main loop ------------------------------------------------------------------
    def _on_signal(self, signum: int, _frame: object) -> None:
        if not self._stop:
            log.info("%s: stopping", signal.Signals(signum).name)
        self._stop = True

    def run(self) -> int:
        signal.signal(signal.SIGTERM, self._on_signal)
        signal.signal(signal.SIGINT, self._on_signal)
        try:
            self._start()
        except StartupError as e:
            log.error("%s", e)
            self._cleanup()
            return exit_codes.CONFIG
        try:
            for c in self._children.values():
                self._spawn(c)
            while not self._stop:
                self._poll()
                time.sleep(0.05)
        finally:
            self._shutdown()
        return self.exit_code

    def _poll(self) -> None:
        sup = self.cfg.supervisor
        now = time.monotonic()
        for c in self._children.values():
            if c.state == State.RUNNING and c.proc is not None:
                code = c.proc.poll()
                if code is None:
                    if c.consecutive and now - c.started_at > sup.stable_after_s:
                        c.consecutive = 0
                    continue
                if code == exit_codes.CONFIG:
                    log.error("stage %s cannot run with this configuration (see its message); stopping",
                              c.spec.name)
                    c.state = State.FAILED
                    self._row(c).set_state(State.FAILED, 0)
                    self.exit_code = exit_codes.CONFIG
                    self._stop = True
                    return
                if code == exit_codes.FINISHED:
                    log.info("stage %s finished (end of replay / recording); stopping", c.spec.name)
                    c.state = State.STOPPED
                    self._row(c).set_state(State.STOPPED, 0)
                    self._stop = True
                    return
                delay = min(sup.restart_backoff_s * (2 ** c.consecutive), sup.restart_backoff_max_s)
                c.consecutive += 1
                c.restart_at = now + delay
                c.state = State.RESTARTING
                covered = c.standby and self._sibling_alive(c)
                if covered:          # the standby has taken over: a restart the clients barely see
                    self._row(c).add_restart()
                else:
                    self._row(c).set_state(State.RESTARTING, 0)
                log.warning("stage %s (pid %d) %s; %srestarting in %.1f s", c.spec.name, c.proc.pid,
                            _describe_exit(code), "its standby takes over; " if covered else "", delay)
            elif c.state == State.RESTARTING and now >= c.restart_at:
                c.restarts += 1
                if not (c.standby and self._sibling_alive(c)):   # counted at the takeover
                    self._row(c).add_restart()
                self._spawn(c)

    def _shutdown(self) -> None:
        procs = [c.proc for c in self._children.values() if c.proc is not None and c.proc.poll() is None]
        for p in procs:
            p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + self.cfg.supervisor.stop_timeout_s
        for p in procs:
            try:
                p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log.warning("stage pid %d did not stop in time; killing it", p.pid)
                p.kill()
                p.wait(1.0)
        for c in self._children.values():
            if self._tel is not None:
                self._row(c).set_state(State.STOPPED, 0)
        self._snapshot()
        self._cleanup()
        log.info("stopped")

    def _snapshot(self) -> None:
        if self._tel is None:
            return
        for name in self._tel.names():
            row = self._tel.rows[self._tel.index(name)]
            self.final_stats[name] = {"restarts": int(row["restarts"]),
                                      **{k: int(row["counters"][i]) for i, k in enumerate(COUNTERS)}}

    def _cleanup(self) -> None:
        if self._http is not None:
            server, thread = self._http
            server.shutdown()
            server.server_close()
            self._http = None
        for r in self._rings:
            r.unlink()
            r.close()
        self._rings.clear()
        if self._tel is not None:
            self._tel.unlink()
            self._tel.close()
            self._tel = None
        if self._tmpdir is not None:
            for f in self._tmpdir.iterdir():
                f.unlink()
            self._tmpdir.rmdir()
            self._tmpdir = None
        self._lock.release()
