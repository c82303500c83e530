"""The Python codec against proto/v1: schema constants and every golden vector."""
import json
from pathlib import Path

import numpy as np
import pytest

from virtooair.core import smpl
from virtooair.protocol import v1

PROTO = Path(__file__).resolve().parents[2] / "proto" / "v1"
SCHEMA = json.loads((PROTO / "schema.json").read_text())
INDEX = json.loads((PROTO / "vectors" / "index.json").read_text())["vectors"]


def test_schema_constants_match_codec():
    assert SCHEMA["schema_version"] == v1.SCHEMA_VERSION
    assert SCHEMA["joints"] == list(smpl.JOINT_NAMES)
    assert SCHEMA["parents"] == list(smpl.PARENTS)
    assert SCHEMA["joint_source"] == {s.name: s.value for s in v1.JointSource}
    assert SCHEMA["flags"] == {f.name: f.value for f in v1.Flag}
    assert SCHEMA["messages"]["pose"]["topic"].encode() == v1.POSE_TOPIC
    assert SCHEMA["messages"]["status"]["topic"].encode() == v1.STATUS_TOPIC
    lim = SCHEMA["limits"]
    assert (lim["max_message_bytes"], lim["max_user_bytes"], lim["max_trackers"], lim["max_depth"]) == (
        v1.MAX_MESSAGE_BYTES, v1.MAX_USER_BYTES, v1.MAX_TRACKERS, v1.MAX_DEPTH)
    required = [k for k, d in SCHEMA["messages"]["pose"]["keys"].items() if d["required"]]
    assert sorted(required) == sorted(v1._POSE_REQUIRED)


def test_vector_index_lists_every_file_and_both_kinds():
    files = {p.stem for p in (PROTO / "vectors").glob("*.msgpack")}
    assert files == {v["name"] for v in INDEX}
    assert sum(v["valid"] for v in INDEX) >= 7 and sum(not v["valid"] for v in INDEX) >= 15


def _as_json(f: v1.PoseFrame) -> dict:
    return {"v": f.v, "user": f.user, "seq": f.seq, "t_sample": f.t_sample, "t_pub": f.t_pub,
            "t_wall": f.t_wall, "flags": f.flags, "root": [float(x) for x in f.root],
            "quats": [[float(x) for x in r] for r in f.quats], "src": [int(x) for x in f.src],
            "conf": [int(x) for x in f.conf], "trk": {k: [float(x) for x in t] for k, t in f.trackers.items()}}


@pytest.mark.parametrize("vec", INDEX, ids=[v["name"] for v in INDEX])
def test_golden_vector(vec):
    data = (PROTO / "vectors" / f"{vec['name']}.msgpack").read_bytes()
    decode = v1.decode_pose if vec["topic"] == "pose.v1" else v1.decode_status
    if not vec["valid"]:
        with pytest.raises(v1.ProtocolError):
            decode(data)
        return
    frame = decode(data)
    if vec["topic"] == "pose.v1":
        assert _as_json(frame) == vec["expected"]
        again = v1.encode_pose(frame)
    else:
        exp = vec["expected"]
        assert (frame.seq, frame.t_pub, frame.t_wall, frame.user, frame.stages) == (
            exp["seq"], exp["t_pub"], exp["t_wall"], exp["user"], exp["stages"])
        again = v1.encode_status(frame)
    if vec["canonical"]:
        assert again == data
    assert decode(again) is not None


def test_encode_rejects_bad_shapes():
    f = v1.PoseFrame(seq=0, t_sample=0, t_pub=0, t_wall=0, root=np.zeros(3), quats=np.zeros((23, 4)),
                     src=np.zeros(24), conf=np.zeros(24))
    with pytest.raises(v1.ProtocolError):
        v1.encode_pose(f)


def test_decode_never_raises_other_exceptions_on_mutations():
    rng = np.random.default_rng(0)
    seeds = [(PROTO / "vectors" / f"{v['name']}.msgpack").read_bytes() for v in INDEX]
    for i in range(3000):
        b = bytearray(seeds[i % len(seeds)])
        for _ in range(rng.integers(1, 6)):
            if b:
                b[rng.integers(len(b))] = rng.integers(256)
        if rng.random() < 0.3 and b:
            b = b[: rng.integers(len(b))]
        try:
            v1.decode_pose(bytes(b))
        except v1.ProtocolError:
            pass
