"""Property-based fuzzing of everything that parses outside input: the proto v1
decoders and the config loader.  Properties: no exception other than the module's
own error type, no hang, and a size bound checked before allocation.

The corpus (tests/fuzz/corpus/pose) holds inputs that once broke something or are
interesting edge cases; every file is replayed on each run.
"""
import os
import tempfile
from pathlib import Path

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mutate import mutate
from virtooair import config
from virtooair.protocol import v1

CORPUS = Path(__file__).parent / "corpus"
VECTORS = Path(__file__).resolve().parents[2] / "proto" / "v1" / "vectors"
# `make test` runs a short fuzz; `make fuzz` sets VIRTOOAIR_FUZZ_EXAMPLES for a long one.
EXAMPLES = int(os.environ.get("VIRTOOAIR_FUZZ_EXAMPLES", "120"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])

scalars = st.one_of(st.none(), st.booleans(), st.integers(-(2**64), 2**64 - 1), st.floats(allow_nan=True),
                    st.text(max_size=70), st.binary(max_size=400))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=30), st.dictionaries(st.text(max_size=10), inner, max_size=12)), max_leaves=25)
pose_keys = st.sampled_from(["v", "user", "seq", "t_sample", "t_pub", "t_wall", "root", "quats", "src",
                             "conf", "flags", "trk", "stages"])


def _decode_all(data: bytes) -> None:
    for dec in (v1.decode_pose, v1.decode_status):
        try:
            dec(data)
        except v1.ProtocolError:
            pass


@FUZZ
@given(st.binary(max_size=2000))
def test_random_bytes(data):
    _decode_all(data)


@FUZZ
@given(st.dictionaries(st.one_of(pose_keys, st.text(max_size=8)), values, max_size=16))
def test_structured_maps(m):
    try:
        data = msgpack.packb(m, use_bin_type=True)
    except (OverflowError, ValueError):
        return
    _decode_all(data)


@FUZZ
@given(st.data())
def test_mutated_golden_vectors(data):
    seeds = sorted(VECTORS.glob("*.msgpack"))
    raw = bytearray(seeds[data.draw(st.integers(0, len(seeds) - 1))].read_bytes())
    _decode_all(mutate(data, raw))


def test_corpus_replays():
    files = sorted((CORPUS / "pose").glob("*"))
    assert files, "fuzz corpus is empty"
    for f in files:
        _decode_all(f.read_bytes())


def test_oversized_message_rejected_before_parsing():
    big = msgpack.packb({"v": 1, "pad": b"x" * 70000}, use_bin_type=True)
    with pytest.raises(v1.ProtocolError, match="exceeds"):
        v1.decode_pose(big)


config_values = st.recursive(
    st.one_of(st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True), st.text(max_size=20)),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=12), inner, max_size=5)),
    max_leaves=20)
sections = st.sampled_from(["daemon", "source", "publish", "metrics", "rings", "supervisor"])


@FUZZ
@given(st.dictionaries(sections, st.dictionaries(
    st.sampled_from(["instance", "user", "kind", "rate_hz", "host", "port", "send_hwm", "allow_remote",
                     "auth", "allow_ips", "tracker_slots", "enabled", "stop_timeout_s", "synthetic", "x"]),
    config_values, max_size=6), max_size=6))
def test_config_never_raises_other_errors(d):
    try:
        config.from_dict(d)
    except config.ConfigError:
        pass


@FUZZ
@given(st.one_of(st.text(max_size=300), st.binary(max_size=300)))
def test_config_text_never_raises_other_errors(text):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "c.toml"
        p.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8", errors="replace"))
        try:
            config.load(p)
        except config.ConfigError:
            pass
