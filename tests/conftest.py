import os
import signal
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_CMU = Path(os.environ.get("VIRTOOAIR_CMU", ROOT.parent / "shared" / "data" / "cmu"))
SHARED_HDM05 = Path(os.environ.get("VIRTOOAIR_HDM05", ROOT.parent / "shared" / "data" / "hdm05"))


@pytest.fixture
def daemon(tmp_path):
    """Factory of real daemons (tests/harness.py) on free ports; all are stopped and their
    shared memory removed at the end, even when the test failed."""
    import harness
    started = []

    def make(*extra, **kw):
        d = harness.start(tmp_path, *extra, **kw)
        started.append(d)
        return d
    yield make
    for d in started:
        d.stop(signal.SIGKILL if d.proc.poll() is None else signal.SIGTERM)
        for name in d.segments():
            try:
                os.unlink(f"/dev/shm/{name}")
            except FileNotFoundError:
                pass
