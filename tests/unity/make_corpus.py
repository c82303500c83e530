#!/usr/bin/env python3
"""Differential corpus for the C# decoder: deterministic mutants of the valid proto v1 golden
vectors, each with the Python codec's verdict (and decoded values when it accepts).

Writes JSON lines: {"hex": payload, "valid": bool, "error": str?, "frame": {...}?}. The C# test
(tests/unity/tests/DifferentialTests.cs) requires the same accept/reject and the same values.
"""
from __future__ import annotations

import argparse
import json
import random
import struct
from pathlib import Path

from virtooair.protocol import v1

SPECIAL = [0x00, 0x7f, 0x80, 0x90, 0xa0, 0xc0, 0xc1, 0xc2, 0xc3, 0xc4, 0xca, 0xcb, 0xcc, 0xcf, 0xd0, 0xd3,
           0xd4, 0xd9, 0xdc, 0xdd, 0xde, 0xdf, 0xe0, 0xff]


def mutate(b: bytes, rng: random.Random) -> bytes:
    m = bytearray(b)
    for _ in range(rng.randint(1, 3)):
        if not m:
            break
        at = rng.randrange(len(m))
        op = rng.randrange(6)
        if op == 0:
            m[at] ^= 1 << rng.randrange(8)
        elif op == 1:
            m[at] = rng.randrange(256)
        elif op == 2:
            m[at] = rng.choice(SPECIAL)
        elif op == 3:
            del m[at:]
        elif op == 4:
            m[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
        else:
            chunk = m[at:at + rng.randint(1, 32)]
            pos = rng.randrange(len(m) + 1)
            m[pos:pos] = chunk
    return bytes(m)


def bits(values, fmt: str) -> list[str]:
    # exact IEEE bits as hex: decimal text would depend on each side's float parser (denormals!)
    return [struct.pack(fmt, float(x)).hex() for x in values]


def as_json(f: v1.PoseFrame) -> dict:
    return {"user": f.user, "seq": f.seq, "t_sample": f.t_sample, "t_pub": f.t_pub, "t_wall": f.t_wall,
            "flags": f.flags, "root": bits(f.root, ">d"), "quats": bits(f.quats.reshape(-1), ">f"),
            "src": [int(x) for x in f.src], "conf": [int(x) for x in f.conf],
            "trk": {k: bits(t, ">d") for k, t in f.trackers.items()}}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--vectors", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--per-vector", type=int, default=700)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    seeds = [p.read_bytes() for p in sorted(Path(a.vectors).glob("pose_*.msgpack"))]
    n_valid = 0
    with open(a.out, "w") as out:
        for s in seeds:
            for _ in range(a.per_vector):
                m = mutate(s, rng)
                rec: dict = {"hex": m.hex()}
                try:
                    rec["frame"] = as_json(v1.decode_pose(m))
                    rec["valid"] = True
                    n_valid += 1
                except v1.ProtocolError as e:
                    rec["valid"] = False
                    rec["error"] = str(e)[:200]
                out.write(json.dumps(rec) + "\n")
    print(f"corpus: {len(seeds) * a.per_vector} mutants, {n_valid} valid -> {a.out}")


if __name__ == "__main__":
    main()
