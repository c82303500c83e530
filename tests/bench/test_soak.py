"""The short soak, run by `make soak` before its 30-minute run; not part of `make test`
(marker ``soak``: two minutes of wall clock is a benchmark's budget, not a test's).

It asserts what cannot flake on a loaded machine (clean exit, memory growth, no frame
lost on the way to a subscriber); the p99 drift check is a timing comparison and is
judged by `make soak` only.  The publisher's queue is deep here (1000 frames instead of
8): with the default, a subscriber the scheduler leaves waiting ~90 ms loses frames by
design, which says something about the machine's load, not about the pipeline.
"""
import os

import pytest

from virtooair.bench.soak import format_report, soak

SECONDS = float(os.environ.get("VIRTOOAIR_SOAK_S", "120"))


@pytest.mark.soak
@pytest.mark.timeout(SECONDS + 120)
def test_short_soak(tmp_path):
    r = soak(SECONDS, camera=True, out=tmp_path / "soak.json", send_hwm=1000)
    print(format_report(r))
    assert r["checks"]["clean_exit"], r.get("daemon_stderr_tail")
    assert r["checks"]["rss_growth"], r["rss_growth_mb"]
    assert r["checks"]["dropped"], (r["dropped"], r["expected"])
