"""What every stage process shares: start-up, rings, telemetry, stopping.

The supervisor runs each stage as ``python -m virtooair stage NAME --config-json F
--topology-json T`` and the stage gets the topology the supervisor resolved
(``self.topology``, its own ``self.spec``).  A stage subclass implements ``run()``:
loop until ``self.stopping``, waiting on its input ring (never spinning), writing its
output ring, updating its telemetry row.  Exit codes (``exit_codes``): OK clean stop,
CONFIG configuration problem (the supervisor then stops the daemon instead of
restarting forever), FINISHED a finite stage is done, anything else is a crash and
gets restarted.
"""
from __future__ import annotations

import ctypes
import json
import logging
import os
import signal
import sys
import time
from pathlib import Path

from .. import config as config_mod
from .. import exit_codes, priority
from ..pipeline import StageSpec, Topology
from ..shm.ring import Ring, RingError, segment_name
from ..shm.telemetry import StageStats, State, Telemetry
from .standby import StandbyLock

_PR_SET_PDEATHSIG = 1


class StageConfigError(RuntimeError):
    """The stage cannot run with this configuration (exit code CONFIG)."""


class Stage:
    name = "?"

    def __init__(self, cfg: config_mod.Config, stats: StageStats, topology: Topology,
                 name: str | None = None) -> None:
        if name is not None:   # one class runs several stages (camera i: camera, camera1, ...)
            self.name = name
        self.cfg = cfg
        self.stats = stats
        self.topology = topology
        self.spec: StageSpec = topology.stage(self.name)
        self.log = logging.getLogger(f"virtooair.stage.{self.name}")
        self._stop = False
        self._parent = os.getppid()
        self._rings: list[Ring] = []
        self.standby: StandbyLock | None = None
        """Set for a stage with a warm standby (``stages.standby``): it runs only once it
        holds the lock (``await_active``)."""

    @property
    def stopping(self) -> bool:
        # Also stop if the supervisor vanished without signalling us (PDEATHSIG unsupported).
        return self._stop or os.getppid() != self._parent

    def request_stop(self, *_: object) -> None:
        self._stop = True

    def ring(self, name: str) -> Ring:
        spec = self.topology.ring(name)
        if spec is None:
            raise StageConfigError(f"ring {name!r} is not part of this configuration")
        r = Ring.attach(segment_name(self.cfg.daemon.instance, name), spec.dtype, timeout_s=5.0)
        self._rings.append(r)
        return r

    def await_active(self) -> bool:
        """A stage with a standby calls this once it is loaded, before it binds or writes
        anything: it returns when this process holds the lock (at once for the first
        process; for the standby, the moment the active one dies), now owning the stage's
        telemetry row (pid, state).  False: stopped while waiting."""
        if self.standby is None:
            return True
        if not self.standby.acquire(lambda: self.stopping):
            return False
        self.stats.set_state(State.RUNNING, os.getpid())
        self.stats.heartbeat()
        self.log.info("active (pid %d)", os.getpid())
        return True

    def run(self) -> int:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> None:
        for r in self._rings:
            r.close()


def _die_with_parent() -> None:
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - non-Linux
        pass


def stage_main(name: str, config_json: Path, topology_json: Path, standby_lock: Path | None = None) -> int:
    """Entry point of a stage process."""
    _die_with_parent()
    log = logging.getLogger(f"virtooair.stage.{name}")
    try:
        cfg = config_mod.from_dict(json.loads(Path(config_json).read_text()))
        topology = Topology.from_json(cfg, Path(topology_json).read_text())
        spec = topology.stage(name)
        tel = Telemetry.attach(segment_name(cfg.daemon.instance, "telemetry"))
    except (OSError, ValueError, KeyError, TypeError) as e:
        log.error("cannot start: %s", e)
        return exit_codes.CONFIG
    if spec.chain:  # before any thread exists, so ZeroMQ's and onnxruntime's inherit it
        pr = cfg.priority
        priority.apply(priority.plan(pr.chain, pr.realtime_priority, pr.chain_nice))
    stats = tel.stage(name)
    stage: Stage | None = None
    try:
        stage = spec.load()(cfg, stats, topology, name)
        signal.signal(signal.SIGTERM, stage.request_stop)
        signal.signal(signal.SIGINT, stage.request_stop)
        if standby_lock is not None and spec.standby:
            stage.standby = StandbyLock(standby_lock)   # heartbeats once it is the active one
        else:
            stats.heartbeat()
        return int(stage.run() or 0)
    except StageConfigError as e:
        log.error("%s", e)
        return exit_codes.CONFIG
    except RingError as e:
        log.error("%s", e)
        return exit_codes.FAIL
    finally:
        if stage is not None:
            stage.close()
        del stats
        tel.close()
        sys.stdout.flush()


def sleep_until(deadline_ns: int) -> None:
    d = deadline_ns - time.monotonic_ns()
    if d > 0:
        time.sleep(d * 1e-9)


def lower_priority(nice: int) -> None:
    """Add ``nice`` to this process's niceness (never raises: a refused nice is harmless)."""
    if nice > 0:
        try:
            os.nice(nice)
        except OSError:
            pass
