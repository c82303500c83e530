"""kill -9 of the whole daemon while it records: the file replays up to its last
complete chunk (issue 8, durable recording)."""
import os
import signal
import subprocess
import sys
import time
import uuid

import pytest

import harness
from virtooair.net import free_port
from virtooair.session.reader import load

pytestmark = pytest.mark.timeout(120)


def test_sigkill_while_recording_keeps_every_complete_chunk(tmp_path):
    out = tmp_path / "crash.vts"
    instance = "t-" + uuid.uuid4().hex[:8]
    cmd = [sys.executable, "-m", "virtooair", "run", "--instance", instance,
           "--zmq-port", str(free_port()), "--metrics-port", str(free_port()),
           "--set", f'record.file="{out}"', "--set", 'record.fsync="never"']
    # own process group, so one killpg takes the supervisor and every stage at once
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (not out.exists() or out.stat().st_size < 200_000):
            time.sleep(0.2)
        assert out.exists() and out.stat().st_size >= 200_000, proc.stderr.read().decode() if proc.poll() else ""
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    size = out.stat().st_size
    s = load(out)
    assert len(s.samples) > 100
    # every sample up to the last complete chunk: consecutive source counters, no holes
    seqs = s.samples["source_seq"]
    assert (seqs[1:] - seqs[:-1] == 1).all()
    assert s.end is None  # no end marker: the recorder never got to close the file
    print(f"{size} bytes, {len(s.samples)} samples recovered, truncated={s.truncated}, warnings={s.warnings[:2]}")
    # the next daemon with the same instance starts fine after the crash
    d = harness.start(tmp_path, instance=instance)
    sub = harness.Subscriber(d.zmq_port)
    try:
        assert sub.wait_first(30), d.log()
    finally:
        sub.close()
        d.stop()
    assert d.proc.returncode == 0 and d.segments() == []
