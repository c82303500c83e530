"""Latency report maths and budget gate on synthetic inputs (no daemon)."""
import json

import numpy as np
import pytest

from virtooair.replay import latency_report as lr
from virtooair.replay.collect import Frames
from virtooair.shm.telemetry import BUCKETS, COUNTERS, HISTOGRAMS, MAX_STAGES, ROW

pytestmark = pytest.mark.timeout(30)


def _rows(**stages):
    rows = np.zeros(MAX_STAGES, ROW)
    for i, (name, (lat_s, counters)) in enumerate(stages.items()):
        rows[i]["name"] = name.encode()
        for s in lat_s:
            b = int(np.searchsorted(BUCKETS, s, side="left"))
            rows[i]["hist_buckets"][HISTOGRAMS.index("stage"), b] += 1
            rows[i]["hist_sum"][HISTOGRAMS.index("stage")] += s
        for c, v in counters.items():
            rows[i]["counters"][COUNTERS.index(c)] = v
    return rows


def test_bucket_quantile_interpolates_like_histogram_quantile():
    counts = np.zeros(len(BUCKETS) + 1, np.int64)
    counts[BUCKETS.index(200e-6)] = 100  # all in (100 us, 200 us]
    assert lr.bucket_quantile(0.5, counts) == pytest.approx(150e-6)
    assert lr.bucket_quantile(0.99, counts) == pytest.approx(199e-6)
    counts[-1] = 100  # half above the last edge: the quantile is capped there, as Prometheus does
    assert lr.bucket_quantile(0.99, counts) == BUCKETS[-1]
    assert np.isnan(lr.bucket_quantile(0.5, np.zeros_like(counts)))


def _report(pub_ms, injected=None, published=None):
    n = len(pub_ms)
    t_sample = np.arange(n, dtype=np.int64) * 11_111_111
    frames = Frames(np.arange(1, n + 1), t_sample, t_sample + (np.asarray(pub_ms) * 1e6).astype(np.int64),
                    t_sample + (np.asarray(pub_ms) * 1e6).astype(np.int64) + 50_000, [], 0)
    rows = _rows(tracking=([20e-6] * n, {"frames_out": injected or n}),
                 fusion=([p * 1e-3 for p in pub_ms], {"published": published or n, "frames_in": n}))
    return lr.build(frames, rows, {"file": "x.vts", "samples": n, "duration_s": 1.0, "speed": 1}, 1.0)


def test_build_exact_end_to_end_and_drops():
    pub = np.linspace(0.1, 1.0, 100)
    rep = _report(pub, injected=103)
    e2e = rep["end_to_end"]["sample_to_publish_ms"]
    assert e2e["n"] == 100 and e2e["p50"] == pytest.approx(np.percentile(pub, 50), abs=1e-5)
    assert e2e["p99"] == pytest.approx(np.percentile(pub, 99), abs=1e-5) and e2e["max"] == pytest.approx(1.0, 1e-4)
    assert rep["end_to_end"]["sample_to_subscriber_ms"]["p50"] == pytest.approx(e2e["p50"] + 0.05, abs=1e-4)
    assert rep["dropped"]["not_published"] == 3 and lr.total_dropped(rep) == 3
    st = rep["stages"]["fusion"]["latency_ms"]["stage"]
    assert st["bucketed"] and st["n"] == 100 and 0.5 <= st["p99"] <= 1.0
    json.loads(lr.to_json(rep))  # NaN/inf free
    text = lr.table(rep)
    assert "sample -> publish" in text and "3 not published" in text


def test_budgets_parse_and_gate():
    b = lr.parse_budgets(["p99=1ms,max=2500us", "fusion.p90=0.5ms", "dropped=0", "camera.p50=40ms"])
    assert [(x.scope, x.stat, x.limit) for x in b] == [("e2e", "p99", 1.0), ("e2e", "max", 2.5),
                                                        ("fusion", "p90", 0.5), ("e2e", "dropped", 0.0),
                                                        ("camera", "p50", 40.0)]
    for bad in ("p99", "p99=1", "p42=1ms", "dropped=1ms", "p99=fast", "; rm -rf"):
        with pytest.raises(ValueError):
            lr.parse_budgets([bad])
    rep = _report(np.full(50, 0.4), injected=51)
    res = {c["budget"]: c for c in lr.check(rep, b)}
    assert res["p99=1ms"]["ok"] and res["max=2500us"]["ok"]
    assert not res["dropped=0"]["ok"] and res["dropped=0"]["value"] == 1
    assert not res["camera.p50=40ms"]["ok"] and "no camera" in res["camera.p50=40ms"]["why"]
    assert not lr.check(rep, lr.parse_budgets(["p99=100us"]))[0]["ok"]


def test_html_is_self_contained():
    rep = _report(np.abs(np.random.default_rng(0).normal(0.5, 0.2, 500)))
    rep["budget"] = {"ok": False, "checks": []}
    html = lr.to_html(rep)
    assert html.count("<svg") == 2 and "BUDGET EXCEEDED" in html
    assert "<script" not in html and "src=" not in html and "href=" not in html
    empty = lr.to_html(_report(np.zeros(0)))
    assert "no frames" in empty
