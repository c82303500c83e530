"""Multi-user relay: one XSUB connected to several daemons, one XPUB for clients.

Every client of a shared VR session subscribes to the relay and sees every user's
frames (each frame names its ``user``).  Subscriptions flow upstream, so daemons only
send what someone wants.  The loop is ours rather than ``zmq.proxy`` so that it can
stop on a signal and count what it forwards.
"""
from __future__ import annotations

import logging
from pathlib import Path

import zmq

from . import security

log = logging.getLogger("virtooair.relay")


class Relay:
    def __init__(self, upstreams: list[str], bind: str, *, auth: str = "none", curve_secret_key: str = "",
                 curve_clients_dir: str = "", allow_ips: list[str] | None = None,
                 upstream_server_key: Path | None = None, client_secret: Path | None = None,
                 hwm: int = 64) -> None:
        self.ctx = zmq.Context(1)
        self.xsub = self.ctx.socket(zmq.XSUB)
        self.xpub = self.ctx.socket(zmq.XPUB)
        for s in (self.xsub, self.xpub):
            s.setsockopt(zmq.LINGER, 0)
            s.setsockopt(zmq.SNDHWM, hwm)
            s.setsockopt(zmq.RCVHWM, hwm)
        self.xpub.setsockopt(zmq.XPUB_VERBOSE, 1)
        if upstream_server_key is not None:
            if client_secret is None:
                raise security.KeyError_("--upstream-server-key needs --client-secret")
            security.apply_client_curve(self.xsub, upstream_server_key, client_secret)
        for u in upstreams:
            self.xsub.connect(u)
        self.auth = security.apply_server_auth(self.xpub, self.ctx, auth, curve_secret_key,
                                               curve_clients_dir, allow_ips or [])
        self.xpub.bind(bind)
        self.forwarded = 0
        self._stop = False

    def stop(self, *_: object) -> None:
        self._stop = True

    def run(self) -> None:
        poller = zmq.Poller()
        poller.register(self.xsub, zmq.POLLIN)
        poller.register(self.xpub, zmq.POLLIN)
        while not self._stop:
            for sock, _ in poller.poll(100):
                if sock is self.xsub:
                    msg = self.xsub.recv_multipart(copy=False)
                    try:
                        self.xpub.send_multipart(msg, flags=zmq.NOBLOCK, copy=False)
                        self.forwarded += 1
                    except zmq.Again:
                        pass
                else:  # a subscription (or unsubscription) from a client
                    self.xsub.send_multipart(self.xpub.recv_multipart())

    def close(self) -> None:
        if self.auth is not None:
            self.auth.stop()
        self.xsub.close(0)
        self.xpub.close(0)
        self.ctx.term()
