"""Config flags shared by commands that start a pipeline (run, replay, record)."""
from __future__ import annotations

import argparse
import logging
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
        v = getattr(args, "cfg_" + key.replace(".", "__"))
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
