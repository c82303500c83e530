"""Authentication of ZeroMQ links (see README "Security").

- ``curve``: the publisher is a CURVE server (encrypted, the client proves it holds a
  secret key whose public half is in ``curve_clients_dir``).  For daemon-to-daemon and
  relay links.
- ``ip``: NULL mechanism, but a ZAP handler accepts only ``allow_ips``.  For clients
  that cannot do CURVE (the dependency-free Unity client).

Key files are the ZeroMQ certificate text format (``public-key = "..."``), written by
`virtooair keys`; they are parsed, never executed.  Secret files are created 0600.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import zmq
import zmq.auth
from zmq.auth.thread import ThreadAuthenticator

_KEY_RE = re.compile(rb'^\s*(public|secret)-key\s*=\s*"([0-9A-Za-z.:+=^!/*?&<>()\[\]{}@%$#-]{40})"\s*$', re.M)


class KeyError_(ValueError):
    """A key file is missing or malformed."""


def create_keypair(directory: Path, name: str) -> tuple[Path, Path]:
    """Write NAME.key (public) and NAME.key_secret (0600) into ``directory``."""
    if not re.fullmatch(r"[A-Za-z0-9_.-]{1,64}", name) or name.startswith("."):
        raise KeyError_(f"key name {name!r}: use letters, digits, '_', '-', '.'")
    directory.mkdir(parents=True, exist_ok=True)
    public, secret = zmq.curve_keypair()
    pub_path, sec_path = directory / f"{name}.key", directory / f"{name}.key_secret"
    for p in (pub_path, sec_path):
        if p.exists():
            raise KeyError_(f"{p} exists; refusing to overwrite a key")
    header = "#   ZeroMQ CURVE certificate made by `virtooair keys`\n"
    pub_path.write_text(f"{header}metadata\ncurve\n    public-key = \"{public.decode()}\"\n")
    fd = os.open(sec_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(f"{header}metadata\ncurve\n    public-key = \"{public.decode()}\"\n"
                f"    secret-key = \"{secret.decode()}\"\n")
    return pub_path, sec_path


def load_keys(path: Path) -> tuple[bytes, bytes | None]:
    """(public, secret or None) from a certificate file; strict about the format."""
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise KeyError_(f"cannot read key file {path}: {e.strerror}") from None
    if len(data) > 4096:
        raise KeyError_(f"{path}: too large to be a key file")
    found = {m.group(1).decode(): m.group(2) for m in _KEY_RE.finditer(data)}
    if "public" not in found:
        raise KeyError_(f"{path}: no public-key line (make keys with `virtooair keys`)")
    try:
        zmq.utils.z85.decode(found["public"])
        if "secret" in found:
            zmq.utils.z85.decode(found["secret"])
    except (ValueError, KeyError):
        raise KeyError_(f"{path}: key is not valid Z85") from None
    return found["public"], found.get("secret")


def apply_server_auth(sock: zmq.Socket, ctx: zmq.Context, auth: str, secret_key_file: str,
                      clients_dir: str, allow_ips: list[str]) -> ThreadAuthenticator | None:
    """Configure ``sock`` (before bind) as an authenticating server; returns the ZAP
    authenticator thread, which the caller must stop on close."""
    if auth == "none":
        return None
    authenticator = ThreadAuthenticator(ctx)
    authenticator.start()
    if auth == "ip":
        authenticator.allow(*allow_ips)
        sock.zap_domain = b"virtooair"  # ZAP is consulted for NULL only with a domain
        return authenticator
    if auth == "curve":
        public, secret = load_keys(Path(secret_key_file))
        if secret is None:
            authenticator.stop()
            raise KeyError_(f"{secret_key_file}: no secret-key line (use the .key_secret file)")
        _check_clients_dir(Path(clients_dir))
        authenticator.configure_curve(domain="*", location=str(clients_dir))
        sock.curve_secretkey = secret
        sock.curve_publickey = public
        sock.curve_server = True
        return authenticator
    authenticator.stop()
    raise ValueError(f"unknown auth {auth!r}")


def _check_clients_dir(d: Path) -> None:
    keys = list(d.glob("*.key"))
    if not keys:
        raise KeyError_(f"{d}: no client .key files; copy each client's public key there")
    for k in keys:
        load_keys(k)


def apply_client_curve(sock: zmq.Socket, server_key_file: Path, client_secret_file: Path) -> None:
    """Make ``sock`` a CURVE client of the server whose public key file is given."""
    server_public, _ = load_keys(server_key_file)
    public, secret = load_keys(client_secret_file)
    if secret is None:
        raise KeyError_(f"{client_secret_file}: no secret-key line (use the .key_secret file)")
    sock.curve_serverkey = server_public
    sock.curve_publickey = public
    sock.curve_secretkey = secret
