"""`virtooair relay`: forward several daemons' streams to every client (multi-user)."""
from __future__ import annotations

import argparse
import ipaddress
import logging
import signal
from pathlib import Path

import zmq

from .. import exit_codes
from . import _config_args

log = logging.getLogger("virtooair.relay")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("relay", help="XSUB/XPUB relay so every client sees every daemon's user",
                       description="Forwards the daemons' streams to its own clients. The daemons: each "
                                   "--upstream endpoint, and the daemon that --config / --zmq-host / --zmq-port "
                                   "name (run's flags; with no --upstream at all, that daemon, default "
                                   "127.0.0.1:5556). --host / --port are the relay's own address, as they are "
                                   "the page's in `view`.")
    p.add_argument("--upstream", action="append", default=[], metavar="ENDPOINT",
                   help="another daemon's publisher, e.g. tcp://192.168.1.7:5556 (repeatable)")
    _config_args.add_daemon(p, "relay")
    p.add_argument("--host", default="127.0.0.1", help="address the relay binds for its clients")
    p.add_argument("--port", type=int, default=5560, help="port the relay binds for its clients")
    p.add_argument("--allow-remote", action="store_true", help="allow binding a non-loopback address")
    p.add_argument("--auth", choices=("none", "curve", "ip"), default="none")
    p.add_argument("--curve-secret-key", default="", help="this relay's .key_secret (auth curve)")
    p.add_argument("--curve-clients-dir", default="", help="allowed clients' public keys (auth curve)")
    p.add_argument("--allow-ip", action="append", default=[], help="allowed client address (auth ip)")
    p.add_argument("--upstream-server-key", type=Path, help="daemons' public .key when they use CURVE")
    p.add_argument("--client-secret", type=Path, help="this relay's .key_secret for CURVE upstreams")
    p.set_defaults(func=main)


def upstreams(args: argparse.Namespace) -> tuple[list[str] | None, int]:
    """The daemons to relay: --upstream, plus the one --config / --zmq-host / --zmq-port
    describe (always when there is no --upstream).  (None, code) when the config is bad."""
    from ..publish.zmq_publisher import endpoint
    out = list(args.upstream)
    if out and args.config is None and not args.set and args.daemon_host is None and args.daemon_port is None \
            and not args.print_config:
        return out, exit_codes.OK
    cfg, code = _config_args.resolve_daemon(args)
    if cfg is None:
        return None, code
    if cfg.publish.auth == "curve" and args.upstream_server_key is None:
        log.warning("publish.auth = curve: pass the daemon's public key with --upstream-server-key "
                    "(and --client-secret), else it will not let the relay in")
    own = endpoint(cfg.publish.host, cfg.publish.port)
    return out + ([own] if own not in out else []), exit_codes.OK


def main(args: argparse.Namespace) -> int:
    from ..publish.relay import Relay
    from ..publish.security import KeyError_
    from ..publish.zmq_publisher import endpoint
    ups, code = upstreams(args)
    if ups is None or getattr(args, "print_config", False):
        return code
    try:
        remote = not ipaddress.ip_address(args.host).is_loopback
    except ValueError:
        log.error("--host %r is not an IP address", args.host)
        return exit_codes.CONFIG
    if remote and not args.allow_remote:
        log.error("--host %s is not loopback: add --allow-remote (and --auth curve|ip)", args.host)
        return exit_codes.CONFIG
    if remote and args.auth == "none":
        log.error("binding %s needs --auth curve or --auth ip", args.host)
        return exit_codes.CONFIG
    try:
        relay = Relay(ups, endpoint(args.host, args.port), auth=args.auth,
                      curve_secret_key=args.curve_secret_key, curve_clients_dir=args.curve_clients_dir,
                      allow_ips=args.allow_ip, upstream_server_key=args.upstream_server_key,
                      client_secret=args.client_secret)
    except (KeyError_, zmq.ZMQError, ValueError) as e:
        log.error("relay: %s", e)
        return exit_codes.CONFIG
    signal.signal(signal.SIGTERM, relay.stop)
    signal.signal(signal.SIGINT, relay.stop)
    log.info("relaying %s -> %s", ", ".join(ups), endpoint(args.host, args.port))
    try:
        relay.run()
    finally:
        relay.close()
    log.info("relay stopped after %d messages", relay.forwarded)
    return 0
