"""Config flags shared by commands that start a pipeline (run, replay, record), and by the
tools that talk to a running daemon (listen, view, relay): those take the daemon's own
``--config`` — its ``[publish]`` host and port say where it is — and run's ``--zmq-host`` /
``--zmq-port`` to override it, so one spelling names the daemon's address everywhere."""
from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path
from typing import Any

from .. import config, exit_codes
from ..sources import registry

log = logging.getLogger("virtooair")

# flag -> (dotted config key, type, help)
FLAGS: dict[str, tuple[str, type, str]] = {
    "--source": ("source.kind", str, "tracking source: " + " | ".join(registry.kinds())),
    "--rate": ("source.rate_hz", float, "tracker sample rate (Hz)"),
    "--seed": ("source.synthetic.seed", int, "seed of the synthetic motion"),
    "--zmq-host": ("publish.host", str, "address the ZeroMQ publisher binds"),
    "--zmq-port": ("publish.port", int, "ZeroMQ publisher port"),
    "--metrics-host": ("metrics.host", str, "address of the Prometheus endpoint"),
    "--metrics-port": ("metrics.port", int, "Prometheus endpoint port"),
    "--instance": ("daemon.instance", str, "instance name (shared-memory namespace)"),
    "--user": ("daemon.user", str, "user id in published frames"),
}


def add(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, help="TOML config file (defaults: --print-config)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any config key, e.g. --set publish.send_hwm=4 (repeatable)")
    for flag, (key, typ, help_) in FLAGS.items():
        p.add_argument(flag, type=typ, dest="cfg_" + key.replace(".", "__"), help=f"{help_} [{key}]")
    p.add_argument("--print-config", action="store_true", help="print the effective config and exit")


def load(args: argparse.Namespace, extra: dict[str, Any] | None = None) -> config.Config:
    """Config file + --set + flags + ``extra`` (a command's own options); raises ConfigError."""
    overrides: dict[str, Any] = {}
    for text in args.set:
        k, v = config.parse_override(text)
        overrides[k] = v
    for key, _, _ in FLAGS.values():
        v = getattr(args, "cfg_" + key.replace(".", "__"), None)   # the daemon tools take only some
        if v is not None:
            overrides[key] = v
    overrides.update(extra or {})
    return config.load(args.config, overrides)


def resolve(args: argparse.Namespace, extra: dict[str, Any] | None = None) -> tuple[config.Config | None, int]:
    """The config for a command, or why to stop: (cfg, OK) to go on; (None, CONFIG)
    after logging a config error; (None, 0) after printing it for --print-config."""
    try:
        cfg = load(args, extra)
    except config.ConfigError as e:
        log.error("config: %s", e)
        return None, exit_codes.CONFIG
    if getattr(args, "print_config", False):
        print(config.to_toml(cfg), end="")
        return None, 0
    return cfg, 0


# ---- tools that talk to a running daemon ----------------------------------------------
DAEMON_FLAGS = ("--zmq-host", "--zmq-port")
"""run's flags for the publisher; for a tool they name the daemon it connects to."""


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 1 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"{v} is not a port (1-65535)")
    return v


class _Deprecated(argparse.Action):
    """An old spelling: stores into the new flag's destination, with a line on stderr."""

    def __init__(self, option_strings: list[str], dest: str, *, new: str, command: str, **kw: Any) -> None:
        self.new, self.command = new, command
        super().__init__(option_strings, dest, **kw)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        print(f"virtooair {self.command}: {option_string} is deprecated, use {self.new} (the flag `virtooair run` "
              "takes); it will be removed", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_daemon(p: argparse.ArgumentParser, command: str, deprecated: dict[str, str] | None = None) -> None:
    """--config (the daemon's file), --set, --zmq-host / --zmq-port (where the daemon is) and
    --print-config; ``deprecated`` maps old spellings (listen's --port) onto the new flags."""
    p.add_argument("--config", type=Path,
                   help="the daemon's TOML config file: its [publish] host and port say where the daemon is")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key, e.g. --set publish.port=6000 (repeatable)")
    p.add_argument("--zmq-host", dest="daemon_host", metavar="HOST",
                   help="the daemon's ZeroMQ publisher address (an IP or host name) [publish.host; "
                        "0.0.0.0 / :: are reached on loopback]")
    p.add_argument("--zmq-port", dest="daemon_port", type=_port, metavar="PORT",
                   help="the daemon's ZeroMQ publisher port [publish.port]")
    for old, new in (deprecated or {}).items():
        p.add_argument(old, dest={"--zmq-host": "daemon_host", "--zmq-port": "daemon_port"}[new],
                       type=_port if new == "--zmq-port" else str, action=_Deprecated, new=new, command=command,
                       help=argparse.SUPPRESS)
    p.add_argument("--print-config", action="store_true", help="print the effective config and exit")


def resolve_daemon(args: argparse.Namespace, extra: dict[str, Any] | None = None) -> tuple[config.Config | None, int]:
    """The daemon's config (--config, --set, ``extra``), validated as the daemon validates
    it, with ``publish.host`` / ``publish.port`` then replaced by where this tool connects:
    --zmq-host / --zmq-port when given, a wildcard bind address turned into loopback.  The
    connect address is not a bind, so a remote address or a host name needs no allow_remote.
    Returns like ``resolve``."""
    from ..net import connect_host
    try:
        cfg = load(args, extra)
    except config.ConfigError as e:
        log.error("config: %s", e)
        return None, exit_codes.CONFIG
    host = args.daemon_host or connect_host(cfg.publish.host)
    port = args.daemon_port or cfg.publish.port
    cfg = dataclasses.replace(cfg, publish=dataclasses.replace(cfg.publish, host=host, port=port))
    if getattr(args, "print_config", False):
        print(config.to_toml(cfg), end="")
        return None, 0
    return cfg, 0
