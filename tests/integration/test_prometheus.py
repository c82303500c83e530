"""The daemon's /metrics scraped by a real Prometheus server (Debian package
`prometheus`, installed by `make test`), queried through Prometheus's HTTP API."""
import json
import math
import shutil
import signal
import subprocess
import time
import urllib.error
import urllib.parse
import urllib.request

import pytest

import harness
from virtooair.net import free_port
from conftest import ROOT

pytestmark = pytest.mark.timeout(120)
PROMETHEUS = shutil.which("prometheus") or ("/usr/bin/prometheus" if shutil.os.path.exists("/usr/bin/prometheus")
                                            else None)


def _get(url: str, timeout: float = 5.0) -> tuple[int, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=timeout) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()
    except OSError:
        return 0, b""


def _query(port: int, q: str) -> list[dict]:
    status, body = _get(f"http://127.0.0.1:{port}/api/v1/query?" + urllib.parse.urlencode({"query": q}))
    if status != 200:
        return []
    doc = json.loads(body)
    assert doc["status"] == "success", doc
    return doc["data"]["result"]


def _wait_value(port: int, q: str, ok, timeout: float) -> float:
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        res = _query(port, q)
        if res:
            last = float(res[0]["value"][1])
            if ok(last):
                return last
        time.sleep(0.5)
    raise AssertionError(f"{q}: last value {last}")


def _check_dashboard(port: int) -> None:
    """Every query of the Grafana dashboard is valid PromQL on this Prometheus, and the
    panels about the pose stream show data."""
    dash = json.loads((ROOT / "docker" / "grafana" / "dashboards" / "virtooair.json").read_text())
    with_data = 0
    for panel in dash["panels"]:
        for t in panel["targets"]:
            status, body = _get(f"http://127.0.0.1:{port}/api/v1/query?" + urllib.parse.urlencode({"query": t["expr"]}))
            assert status == 200, (panel["title"], t["expr"], body[:300])
            res = json.loads(body)["data"]["result"]
            with_data += bool(res)
            if "published" in t["expr"] or "publish_latency" in t["expr"] or "stage_up" in t["expr"]:
                assert res, (panel["title"], t["expr"])
    assert with_data >= 10


def _check_readme_documents(metrics_text: str) -> None:
    """Every metric family the daemon exports has a row in README.md's Metrics table."""
    import re
    from prometheus_client.parser import text_string_to_metric_families
    readme = (ROOT / "README.md").read_text()
    documented = {t.removesuffix("_total") for t in re.findall(r"virtooair_\w+", readme)}
    documented |= {("virtooair_stage" + t).removesuffix("_total") for t in re.findall(r"`(_\w+)`", readme)}
    exported = {f.name.removesuffix("_total") for f in text_string_to_metric_families(metrics_text)}
    assert exported and exported <= documented, f"not in README: {sorted(exported - documented)}"


@pytest.fixture
def daemon(tmp_path):
    d = harness.start(tmp_path)
    yield d
    d.stop(signal.SIGTERM)


@pytest.mark.skipif(PROMETHEUS is None, reason="the prometheus server is not installed (Debian package "
                                               "'prometheus'; `make test` installs it when run as root)")
def test_prometheus_scrapes_frames_and_latency_quantile(daemon, tmp_path):
    sub = harness.Subscriber(daemon.zmq_port)
    try:
        assert sub.wait_first(30), daemon.log()
    finally:
        sub.close()
    port = free_port()
    cfg = tmp_path / "prometheus.yml"
    cfg.write_text(f"""global:
  scrape_interval: 1s
  evaluation_interval: 1s
scrape_configs:
  - job_name: virtooair
    static_configs:
      - targets: ["127.0.0.1:{daemon.metrics_port}"]
""")
    log = open(tmp_path / "prometheus.log", "wb")
    prom = subprocess.Popen([PROMETHEUS, f"--config.file={cfg}", f"--storage.tsdb.path={tmp_path / 'tsdb'}",
                             f"--web.listen-address=127.0.0.1:{port}", "--log.level=warn"],
                            stdout=log, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        while _get(f"http://127.0.0.1:{port}/-/ready")[0] != 200:
            assert prom.poll() is None, (tmp_path / "prometheus.log").read_text()
            assert time.monotonic() < deadline, "prometheus not ready in 60 s"
            time.sleep(0.3)
        assert _wait_value(port, 'up{job="virtooair"}', lambda v: v == 1, 30) == 1
        published = _wait_value(port, 'virtooair_frames_published_total{stage="fusion"}', lambda v: v > 0, 30)
        # two scrapes a second apart are needed for rate(); the daemon publishes at 90 Hz
        rate = _wait_value(port, 'rate(virtooair_frames_published_total{stage="fusion"}[5s])',
                           lambda v: v > 0, 30)
        # 90 Hz nominal: a loaded machine publishes fewer (how many is `make bench`'s), never
        # more than the source's rate (150: rate()'s extrapolation over a 5 s window included)
        assert 0 < rate < 150, rate
        p99 = _wait_value(port, "histogram_quantile(0.99, sum by (le) "
                                "(rate(virtooair_publish_latency_seconds_bucket[5s])))",
                          lambda v: not math.isnan(v), 30)
        assert 0 < p99 < math.inf, f"p99 publish latency {p99} s"  # a value, not a target: make bench
        p50 = float(_query(port, "histogram_quantile(0.5, sum by (le) "
                                 "(rate(virtooair_publish_latency_seconds_bucket[5s])))")[0]["value"][1])
        assert 0 < p50 <= p99
        later = _wait_value(port, 'virtooair_frames_published_total{stage="fusion"}', lambda v: v > published, 10)
        # what Prometheus stored is what the daemon exported (scraped directly just after)
        from prometheus_client.parser import text_string_to_metric_families
        body = _get(f"http://127.0.0.1:{daemon.metrics_port}/metrics")[1].decode()
        direct = next(s.value for f in text_string_to_metric_families(body) for s in f.samples
                      if s.name == "virtooair_frames_published_total" and s.labels["stage"] == "fusion")
        assert published < later <= direct
        states = _query(port, 'virtooair_stage_up')
        assert {r["metric"]["stage"] for r in states} >= {"tracking", "fusion"}
        _check_dashboard(port)
        _check_readme_documents(body)
    finally:
        prom.send_signal(signal.SIGTERM)
        try:
            prom.wait(10)
        except subprocess.TimeoutExpired:
            prom.kill()
            prom.wait()
        log.close()
