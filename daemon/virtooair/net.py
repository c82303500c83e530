"""Small networking helpers shared by the tools, the benchmarks, the soak and the tests."""
from __future__ import annotations

import socket


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port the OS reports free on ``host`` right now.

    Another process may take it before the caller binds; that race is accepted
    because only benches and tests use this, never the daemon itself.
    """
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def connect_host(bind_host: str) -> str:
    """Where a client on this machine reaches a daemon that binds ``bind_host``: a
    wildcard bind (0.0.0.0, ::) is reached on loopback, any other address as it is."""
    return {"0.0.0.0": "127.0.0.1", "::": "::1", "*": "127.0.0.1", "": "127.0.0.1"}.get(bind_host, bind_host)
