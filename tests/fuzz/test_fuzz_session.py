"""Property-based fuzzing of the session reader: mutated golden session files and
random bytes either load (with warnings) or raise SessionError — never another
exception, never a hang, and memory stays bounded by the file size."""
import os
import resource
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mutate import mutate
from virtooair.session import format as fmt
from virtooair.session.reader import load

GOLDEN = Path(__file__).resolve().parents[2] / "proto" / "session_v1"
EXAMPLES = int(os.environ.get("VIRTOOAIR_FUZZ_EXAMPLES", "120"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SEEDS = sorted(GOLDEN.glob("*.vts"))


def _load_bytes(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "s.vts"
        p.write_bytes(data)
        try:
            s = load(p)
        except fmt.SessionError:
            return
        assert len(s.samples) <= len(data) // 16  # every sample needs a chunk of its own in the file
        for i in range(min(len(s.camera), 3)):
            try:
                s.frame(i)
            except fmt.SessionError:
                pass


@FUZZ
@given(st.data())
def test_mutated_sessions(data):
    raw = bytearray(SEEDS[data.draw(st.integers(0, len(SEEDS) - 1))].read_bytes())
    _load_bytes(mutate(data, raw, max_ops=10, max_dup=256))


@FUZZ
@given(st.binary(max_size=4000))
def test_random_bytes(data):
    _load_bytes(data)


def test_memory_bounded_on_lying_lengths():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for seed in SEEDS:
        raw = bytearray(seed.read_bytes())
        for i in range(0, max(0, len(raw) - 4), 7):
            bad = bytearray(raw)
            bad[i:i + 4] = (0x7FFFFFFF).to_bytes(4, "little")
            _load_bytes(bytes(bad))
    grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    assert grown_mb < 200, f"max RSS grew {grown_mb:.0f} MB"
