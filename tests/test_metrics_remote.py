"""/metrics served over HTTPS, with basic auth and with client certificates: real
scrapes on loopback against certificates made by the openssl CLI for the test."""
from __future__ import annotations

import base64
import shutil
import ssl
import subprocess
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from prometheus_client import CollectorRegistry, Gauge

from virtooair import config, metrics

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl CLI")


def _self_signed(d: Path, name: str) -> tuple[str, str]:
    cert, key = d / f"{name}.pem", d / f"{name}.key"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
                    "-nodes", "-days", "2", "-subj", f"/CN={name}", "-addext", "subjectAltName=IP:127.0.0.1",
                    "-keyout", str(key), "-out", str(cert)], check=True, capture_output=True, timeout=60)
    return str(cert), str(key)


@pytest.fixture
def registry() -> CollectorRegistry:
    reg = CollectorRegistry(auto_describe=False)
    Gauge("virtooair_test_value", "a value to scrape", registry=reg).set(42)
    return reg


@pytest.fixture
def server_cert(tmp_path):
    return _self_signed(tmp_path, "server")


def _serve(m: config.MetricsConfig, reg: CollectorRegistry):
    m.port = 0        # any free port; the server says which
    httpd, _ = metrics.serve(m, reg)
    return httpd, httpd.server_address[1]


def _scrape(port: int, ca: str | None, auth: tuple[str, str] | None = None,
            client: tuple[str, str] | None = None) -> tuple[int, bytes]:
    ctx = ssl.create_default_context(cafile=ca) if ca else None
    if ctx is not None and client is not None:
        ctx.load_cert_chain(*client)
    req = urllib.request.Request(f"{'https' if ctx else 'http'}://127.0.0.1:{port}/metrics")
    if auth is not None:
        req.add_header("Authorization", "Basic " + base64.b64encode(f"{auth[0]}:{auth[1]}".encode()).decode())
    try:
        with urllib.request.urlopen(req, timeout=10, context=ctx) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        assert e.code != 401 or e.headers["WWW-Authenticate"].startswith("Basic ")
        return e.code, e.read()


def test_https_scrape(registry, server_cert):
    cert, key = server_cert
    httpd, port = _serve(config.MetricsConfig(tls_cert_file=cert, tls_key_file=key), registry)
    try:
        status, body = _scrape(port, cert)
        assert status == 200 and b"virtooair_test_value 42.0" in body
        with pytest.raises((urllib.error.URLError, ConnectionError)):   # plain HTTP gets no metrics
            _scrape(port, None)
        with pytest.raises(urllib.error.URLError, match="CERTIFICATE_VERIFY_FAILED"):
            _scrape(port, _self_signed(Path(cert).parent, "other")[0])
    finally:
        httpd.shutdown()
        httpd.server_close()


def test_basic_auth_401_and_200(registry, server_cert, tmp_path):
    cert, key = server_cert
    auth = tmp_path / "metrics.auth"
    auth.write_text("prometheus:" + metrics.hash_password("correct horse", iterations=2000) + "\n")
    m = config.from_dict({"metrics": {"host": "0.0.0.0", "allow_remote": True, "tls_cert_file": cert,
                                      "tls_key_file": key, "basic_auth_file": str(auth)}}).metrics
    m.host = "127.0.0.1"   # validated as a remote endpoint; served on loopback for the test
    httpd, port = _serve(m, registry)
    try:
        assert _scrape(port, cert)[0] == 401
        assert _scrape(port, cert, ("prometheus", "wrong"))[0] == 401
        assert _scrape(port, cert, ("someone", "correct horse"))[0] == 401
        status, body = _scrape(port, cert, ("prometheus", "correct horse"))
        assert status == 200 and b"virtooair_test_value" in body
        assert _scrape(port, cert, ("prometheus", "correct horse"))[0] == 200     # the remembered header
        assert _scrape(port, cert, ("prometheus", "correct horsE"))[0] == 401
    finally:
        httpd.shutdown()
        httpd.server_close()


def test_client_certificate_required(registry, server_cert, tmp_path):
    cert, key = server_cert
    client = _self_signed(tmp_path, "scraper")
    stranger = _self_signed(tmp_path, "stranger")
    httpd, port = _serve(config.MetricsConfig(tls_cert_file=cert, tls_key_file=key,
                                              tls_client_ca_file=client[0]), registry)
    try:
        assert _scrape(port, cert, client=client)[0] == 200
        for who in (None, stranger):
            with pytest.raises((urllib.error.URLError, ConnectionError, ssl.SSLError)):
                _scrape(port, cert, client=who)
    finally:
        httpd.shutdown()
        httpd.server_close()


@pytest.mark.timeout(120)
def test_daemon_serves_its_metrics_over_https(tmp_path, server_cert):
    import time

    import harness
    cert, key = server_cert
    d = harness.start(tmp_path, "--set", f'metrics.tls_cert_file="{cert}"', "--set", f'metrics.tls_key_file="{key}"')
    try:
        deadline, body = time.monotonic() + 60, b""
        while time.monotonic() < deadline and b'virtooair_stage_up{stage="fusion"} 1.0' not in body:
            assert d.proc.poll() is None, d.log()
            try:
                body = _scrape(d.metrics_port, cert)[1]
            except (urllib.error.URLError, ConnectionError):
                time.sleep(0.3)
        assert b'virtooair_stage_up{stage="fusion"} 1.0' in body, d.log()
        assert f"https://127.0.0.1:{d.metrics_port}/metrics" in d.log()
    finally:
        d.stop()
