"""Fuzzing with verdicts: mutants of the valid golden vectors (proto/v1/vectors) whose fate is
known -- must decode, to these values, or must be refused with this ProtocolError -- as the
C# MutationTests / DifferentialTests require of the C# decoder.

Deterministic mutants, built from the exact byte offsets of each key and value (found by
walking the msgpack map): every truncation, trailing bytes, every bit of every root and
quaternion float, every src / conf byte, each key renamed, a value of the wrong type or range,
the map's entry count off by one.  Then random mutants (hypothesis): each one decodes to a
frame that satisfies the protocol's invariants and survives a re-encode, or is refused with a
message of a known class.
"""
from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from pathlib import Path

import msgpack
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mutate import mutate
from test_fuzz_protocol import FUZZ
from virtooair.protocol import v1

VECTORS = Path(__file__).resolve().parents[2] / "proto" / "v1" / "vectors"
INDEX = json.loads((VECTORS / "index.json").read_text())["vectors"]
VALID_POSE = sorted(v["name"] for v in INDEX if v["valid"] and v["topic"] == v1.POSE_TOPIC.decode())
VALID_STATUS = sorted(v["name"] for v in INDEX if v["valid"] and v["topic"] == v1.STATUS_TOPIC.decode())
# Every refusal names its class; a new message must be added here on purpose.
ERROR_CLASSES = ("not valid msgpack", "message is not a msgpack map", "message nests deeper", "missing or non-integer 'v'",
                 "unsupported schema version", "missing key(s)", "'quats' must be a bin", "'src' must be a bin",
                 "'conf' must be a bin", "'quats' has a non-finite value", "'root' must be an array",
                 "'root' has a non-finite value", "'trk' must be a map", "'trk' keys must be",
                 "'trk.", "'user' must be", "'seq' must be", "'t_sample' must be", "'t_pub' must be",
                 "'t_wall' must be", "'flags' must be", "'stages' must be", "each stage must map",
                 "'restarts' must be", "'pid' must be", "stage 'status' must be", "stage 'budget' must be",
                 "message of ")


def _raw(name: str) -> bytes:
    return (VECTORS / f"{name}.msgpack").read_bytes()


@dataclass(frozen=True)
class Entry:
    key: str
    key_at: int          # offset of the key's encoding
    value_at: int        # offset of the value's encoding
    end: int             # one past the value


def entries(raw: bytes) -> tuple[int, list[Entry]]:
    """(offset of the first key, the map's entries with their byte spans)."""
    up = msgpack.Unpacker(raw=False)
    up.feed(raw)
    n = up.read_map_header()
    first = up.tell()
    out = []
    for _ in range(n):
        k_at = up.tell()
        key = up.unpack()
        v_at = up.tell()
        up.skip()
        out.append(Entry(key, k_at, v_at, up.tell()))
    assert up.tell() == len(raw)
    return first, out


def _by_key(raw: bytes) -> dict[str, Entry]:
    return {e.key: e for e in entries(raw)[1]}


def _splice(raw: bytes, start: int, end: int, new: bytes) -> bytes:
    return raw[:start] + new + raw[end:]


def _refused(data: bytes, starts: str, decode=v1.decode_pose) -> None:
    with pytest.raises(v1.ProtocolError) as e:
        decode(data)
    assert str(e.value).startswith(starts), (str(e.value), starts)


def _same(a: v1.PoseFrame, b: v1.PoseFrame, *, but: tuple[str, ...] = ()) -> None:
    for f in ("v", "user", "seq", "t_sample", "t_pub", "t_wall", "flags"):
        if f not in but:
            assert getattr(a, f) == getattr(b, f), f
    for f in ("root", "quats", "src", "conf"):
        if f not in but:
            assert np.array_equal(getattr(a, f), getattr(b, f)), f
    if "trackers" not in but:
        assert a.trackers.keys() == b.trackers.keys()
        assert all(np.array_equal(a.trackers[k], b.trackers[k]) for k in a.trackers)


# ------------------------------------------------------------------ structure
@pytest.mark.parametrize("name", VALID_POSE + VALID_STATUS)
def test_every_truncation_and_any_trailing_byte_is_refused(name):
    raw = _raw(name)
    dec = v1.decode_pose if name in VALID_POSE else v1.decode_status
    dec(raw)                                                   # the vector itself is valid
    for n in range(len(raw)):
        _refused(raw[:n], "not valid msgpack", dec)
    for extra in (b"\x00", b"\xc0", b"\x81\xa1v\x01", raw):
        _refused(raw + extra, "not valid msgpack: ExtraData", dec)


@pytest.mark.parametrize("name", VALID_POSE + VALID_STATUS)
def test_map_entry_count_off_by_one_is_refused(name):
    raw = _raw(name)
    dec = v1.decode_pose if name in VALID_POSE else v1.decode_status
    first, es = entries(raw)
    n = len(es)
    header = bytes([0x80 | n]) if n < 16 else b"\xde" + struct.pack(">H", n)
    assert raw[:first] == header
    more = bytes([0x80 | (n + 1)]) if n + 1 < 16 else b"\xde" + struct.pack(">H", n + 1)
    less = bytes([0x80 | (n - 1)]) if n - 1 < 16 else b"\xde" + struct.pack(">H", n - 1)
    _refused(more + raw[first:], "not valid msgpack", dec)     # the input ends inside the map
    _refused(less + raw[first:], "not valid msgpack: ExtraData", dec)   # one entry left over


# ------------------------------------------------------------------ keys
@pytest.mark.parametrize("name", VALID_POSE)
def test_a_renamed_key_is_refused_when_required_and_ignored_otherwise(name):
    raw = _raw(name)
    good = v1.decode_pose(raw)
    for e in entries(raw)[1]:
        enc = msgpack.packb(e.key)
        assert raw[e.key_at:e.value_at] == enc                 # canonical key encodings in every vector
        renamed = _splice(raw, e.key_at, e.value_at, msgpack.packb(e.key[:-1] + "\x7f"))   # same length
        if e.key == "v":
            _refused(renamed, "missing or non-integer 'v'")
        elif e.key in v1._POSE_REQUIRED:
            _refused(renamed, f"missing key(s): {e.key}")
        elif e.key == "trk":
            _same(v1.decode_pose(renamed), good, but=("trackers",))
            assert v1.decode_pose(renamed).trackers == {}
        else:                                                  # an unknown key stays unknown
            _same(v1.decode_pose(renamed), good)


# ------------------------------------------------------------------ values
@pytest.mark.parametrize("name", VALID_POSE)
def test_every_bit_of_every_root_number(name):
    raw = _raw(name)
    good = v1.decode_pose(raw)
    e = _by_key(raw)["root"]
    up = msgpack.Unpacker()
    up.feed(raw[e.value_at:e.end])
    assert up.read_array_header() == 3
    checked = 0
    for i in range(3):
        at = e.value_at + up.tell()
        up.skip()
        end = e.value_at + up.tell()
        kind = raw[at]
        if kind not in (0xca, 0xcb):                            # an integer root coordinate: no float bits
            continue
        fmt = ">f" if kind == 0xca else ">d"
        for bit in range((end - at - 1) * 8):
            m = bytearray(raw)
            m[at + 1 + bit // 8] ^= 0x80 >> (bit % 8)
            (value,) = struct.unpack(fmt, bytes(m[at + 1:end]))
            if math.isfinite(value):
                f = v1.decode_pose(bytes(m))
                assert f.root[i] == value
                _same(f, good, but=("root",))
                assert np.array_equal(np.delete(f.root, i), np.delete(good.root, i))
            else:
                _refused(bytes(m), "'root' has a non-finite value")
            checked += 1
    assert checked >= 64                                       # at least one float in every vector


@pytest.mark.parametrize("name", VALID_POSE)
def test_every_bit_of_the_quaternions(name):
    raw = _raw(name)
    good = v1.decode_pose(raw)
    e = _by_key(raw)["quats"]
    header = e.end - e.value_at - 24 * 16
    assert raw[e.value_at] in (0xc4, 0xc5, 0xc6) and raw[e.end - 384:e.end] == good.quats.astype("<f4").tobytes()
    base = e.value_at + header
    for byte in range(384):
        for bit in range(8):
            m = bytearray(raw)
            m[base + byte] ^= 1 << bit
            q = np.frombuffer(bytes(m[base:base + 384]), "<f4").reshape(24, 4)
            if np.isfinite(q).all():
                f = v1.decode_pose(bytes(m))
                assert np.array_equal(f.quats, q)
                _same(f, good, but=("quats",))
            else:
                _refused(bytes(m), "'quats' has a non-finite value")


@pytest.mark.parametrize("name", VALID_POSE)
def test_any_src_or_conf_byte_decodes_to_itself(name):
    raw = _raw(name)
    good = v1.decode_pose(raw)
    for key in ("src", "conf"):
        e = _by_key(raw)[key]
        base = e.end - 24
        for j in range(24):
            m = bytearray(raw)
            m[base + j] = (m[base + j] + 97) % 256
            f = v1.decode_pose(bytes(m))
            assert getattr(f, key)[j] == m[base + j]
            _same(f, good, but=(key,))


VALUE_CASES = [  # key, new value's encoding, verdict (None: decodes with that value)
    ("v", b"\x02", "unsupported schema version 2"),
    ("v", b"\xa11", "missing or non-integer 'v'"),
    ("seq", b"\xff", "'seq' must be an unsigned integer"),                       # -1
    ("seq", b"\xcf" + struct.pack(">Q", 2**64 - 1), None),
    ("seq", b"\xcb" + struct.pack(">d", 42.0), "'seq' must be an unsigned integer"),  # a float is not a seq
    ("flags", b"\xce" + struct.pack(">I", 2**32 - 1), None),
    ("flags", b"\xcf" + struct.pack(">Q", 2**32), "'flags' must be an unsigned integer"),
    ("t_sample", b"\xd3" + struct.pack(">q", -(2**63)), None),
    ("t_sample", b"\xcf" + struct.pack(">Q", 2**63), "'t_sample' must be a signed 64-bit integer"),
    ("user", b"\xa0", "'user' must be a non-empty string"),
    ("user", msgpack.packb("x" * v1.MAX_USER_BYTES), None),
    ("user", msgpack.packb("x" * (v1.MAX_USER_BYTES + 1)), "'user' must be a non-empty string"),
    ("user", b"\xc4\x01x", "'user' must be a non-empty string"),                # bin, not str
    ("root", msgpack.packb([1, 2.5, -3]), None),                                # ints are numbers
    ("root", msgpack.packb([1.0, 2.0]), "'root' must be an array of 3 numbers"),
    ("root", msgpack.packb([1.0, 2.0, True]), "'root' must be an array of 3 numbers"),
    ("root", msgpack.packb([1.0, 2.0, float("nan")]), "'root' has a non-finite value"),
    ("src", msgpack.packb(b"\x00" * 23), "'src' must be a bin of 24 bytes"),
    ("conf", msgpack.packb("x" * 24), "'conf' must be a bin of 24 bytes"),
    ("quats", msgpack.packb(b"\x00" * 383), "'quats' must be a bin of 384 bytes"),
]


@pytest.mark.parametrize("key,new,verdict", VALUE_CASES, ids=[f"{k}-{i}" for i, (k, _, _) in enumerate(VALUE_CASES)])
@pytest.mark.parametrize("name", VALID_POSE)
def test_a_value_of_another_type_or_range(name, key, new, verdict):
    raw = _raw(name)
    good = v1.decode_pose(raw)
    e = _by_key(raw)[key]
    m = _splice(raw, e.value_at, e.end, new)
    if verdict is not None:
        _refused(m, verdict)
        return
    f = v1.decode_pose(m)
    field = {"v": "v", "seq": "seq", "flags": "flags", "t_sample": "t_sample", "user": "user", "root": "root"}[key]
    want = msgpack.unpackb(new)
    got = getattr(f, field)
    assert (np.array_equal(got, want) if field == "root" else got == want)
    _same(f, good, but=(field,))


@pytest.mark.parametrize("name", VALID_STATUS)
def test_status_values_of_another_type(name):
    raw = _raw(name)
    good = v1.decode_status(raw)
    e = _by_key(raw)["stages"]
    stages = msgpack.unpackb(raw[e.value_at:e.end])
    some = sorted(stages)[0]
    cases = [({**stages, some: {**stages[some], "restarts": -1}}, "'restarts' must be an unsigned integer"),
             ({**stages, some: {**stages[some], "state": 3}}, "each stage must map"),
             ({**stages, some: {**stages[some], "status": "x" * 65}}, "stage 'status' must be a string"),
             ({**stages, some: {**stages[some], "status": "x" * 64}}, None),
             ({**stages, some: {**stages[some], "extra": [1, 2]}}, None),       # unknown stage keys are ignored
             ([1, 2], "'stages' must be a map")]
    for new, verdict in cases:
        m = _splice(raw, e.value_at, e.end, msgpack.packb(new))
        if verdict is None:
            f = v1.decode_status(m)
            assert (f.user, f.seq, f.t_pub) == (good.user, good.seq, good.t_pub)
            assert f.stages[some]["state"] == stages[some]["state"]
        else:
            _refused(m, verdict, v1.decode_status)


# ------------------------------------------------------------------ random mutants, judged
def _judge_pose(data: bytes) -> str:
    try:
        f = v1.decode_pose(data)
    except v1.ProtocolError as e:
        assert str(e).startswith(ERROR_CLASSES), f"unclassified refusal: {e}"
        return "refused"
    # an accepted frame satisfies the protocol's invariants ...
    assert f.v == v1.SCHEMA_VERSION and f.user and len(f.user.encode()) <= v1.MAX_USER_BYTES
    assert np.isfinite(f.root).all() and np.isfinite(f.quats).all() and f.quats.shape == (24, 4)
    assert f.src.shape == f.conf.shape == (24,) and 0 <= f.seq < 2**64 and 0 <= f.flags < 2**32
    assert len(f.trackers) <= v1.MAX_TRACKERS and all(np.isfinite(t).all() for t in f.trackers.values())
    # ... and re-encodes to bytes that decode to the same frame
    _same(v1.decode_pose(v1.encode_pose(f)), f)
    return "decoded"


@FUZZ
@given(st.data())
def test_random_mutants_decode_validly_or_are_refused_with_a_known_error(data):
    raw = bytearray(_raw(data.draw(st.sampled_from(VALID_POSE))))
    _judge_pose(mutate(data, raw, max_ops=3))


def test_random_mutants_reach_both_verdicts():
    """The judged mutants are not all of one kind: a fixed-seed batch has both verdicts
    (the C# MutationTests require the same)."""
    import random
    rng = random.Random(20260701)
    seen = {"decoded": 0, "refused": 0}
    for name in VALID_POSE:
        raw = _raw(name)
        for _ in range(200):
            m = bytearray(raw)
            at = rng.randrange(len(m))
            m[at] ^= 1 << rng.randrange(8)
            seen[_judge_pose(bytes(m))] += 1
    assert seen["decoded"] > 0 and seen["refused"] > 0, seen
