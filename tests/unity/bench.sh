#!/usr/bin/env bash
# C# client latency benchmark: publish → decoded, p50/p90/p99, against a pyzmq + Python-decoder
# baseline measured in the same run with the same publisher settings.
#   usage: tests/unity/bench.sh OUT_JSON            (env: BENCH_FRAMES=2000 BENCH_RATE=500 VIRTOOAIR_PYTHON)
# Prints a table; writes OUT_JSON; exit 0 when both runs completed (the 1 ms target is reported, not enforced).
set -euo pipefail
OUT=${1:?usage: tests/unity/bench.sh OUT_JSON}
cd "$(dirname "$0")/../.."
ROOT=$PWD
case "$OUT" in /*) ;; *) OUT="$ROOT/$OUT" ;; esac
mkdir -p "$(dirname "$OUT")"
PY=${VIRTOOAIR_PYTHON:-$ROOT/.venv/bin/python}
FRAMES=${BENCH_FRAMES:-2000}
RATE=${BENCH_RATE:-500}
WARMUP=200
B=tests/unity/build/bench
mkdir -p $B
VEC=proto/v1/vectors/pose_basic.msgpack

mcs -langversion:7.2 -nologo -optimize+ -target:exe -out:$B/bench.exe \
  $(find unity-client/Runtime/Core -name '*.cs' | LC_ALL=C sort) tests/unity/bench/Bench.cs

PORT=$("$PY" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
EP=tcp://127.0.0.1:$PORT
SECS=$(( (FRAMES + WARMUP) / RATE + 30 ))
PUB_PID=
cleanup() { [ -n "$PUB_PID" ] && kill "$PUB_PID" 2>/dev/null; wait 2>/dev/null || true; }
trap cleanup EXIT

run() { # run NAME COMMAND...
  local name=$1; shift
  rm -f $B/ready
  "$PY" tests/unity/publisher.py --endpoint $EP --rate $RATE --seconds $SECS --ready-file $B/ready &
  PUB_PID=$!
  for _ in $(seq 100); do [ -f $B/ready ] && break; sleep 0.1; done
  [ -f $B/ready ] || { echo "publisher did not start"; exit 1; }
  timeout 120 "$@" --endpoint $EP --vector $VEC --frames $FRAMES --warmup $WARMUP --out $B/$name.json
  kill $PUB_PID 2>/dev/null; wait $PUB_PID 2>/dev/null || true; PUB_PID=
}

run csharp mono $B/bench.exe
run pyzmq "$PY" tests/unity/bench/py_subscriber.py

"$PY" - "$B/csharp.json" "$B/pyzmq.json" "$OUT" "$RATE" "$FRAMES" "$WARMUP" <<'PY'
import json, platform, sys
cs, pz = (json.load(open(p)) for p in sys.argv[1:3])
out, rate, frames, warmup = sys.argv[3], float(sys.argv[4]), int(sys.argv[5]), int(sys.argv[6])
target = 1.0
res = {
    "benchmark": "unity_client_publish_to_decoded_latency",
    "description": "proto v1 PoseFrames from a pyzmq PUB on the same host; latency = subscriber wall clock after decode - t_wall stamped before encode+send",
    "host": platform.node(), "rate_hz": rate, "frames": frames, "warmup_frames": warmup,
    "csharp_client": cs, "baseline_pyzmq_python": pz,
    "ratio_csharp_vs_baseline": {k: cs[k] / pz[k] for k in ("p50_ms", "p99_ms", "decode_us_median") if pz[k] > 0},
    "target_p99_ms": target, "meets_target": cs["p99_ms"] <= target,
}
json.dump(res, open(out, "w"), indent=1)
print(f"\nUnity client latency: publish -> decoded, same host, {rate:.0f} Hz, {frames} frames after {warmup} warm-up")
print(f"{'client':<28}{'p50 ms':>9}{'p90 ms':>9}{'p99 ms':>9}{'max ms':>9}{'lost':>6}{'decode us':>11}")
for name, r in (("C# managed ZMTP (mono)", cs), ("pyzmq + Python decoder", pz)):
    print(f"{name:<28}{r['p50_ms']:>9.3f}{r['p90_ms']:>9.3f}{r['p99_ms']:>9.3f}{r['max_ms']:>9.3f}{r['lost_frames']:>6}{r['decode_us_median']:>11.2f}")
ra = res["ratio_csharp_vs_baseline"]
print(f"{'ratio C# / baseline':<28}{ra.get('p50_ms', 0):>9.2f}{'':>9}{ra.get('p99_ms', 0):>9.2f}{'':>9}{'':>6}{ra.get('decode_us_median', 0):>11.2f}")
print(f"C# client's own share (socket read -> decoded): p50 {cs['read_to_decoded_p50_ms']:.3f} ms, p99 {cs['read_to_decoded_p99_ms']:.3f} ms")
print(f"target p99 <= {target} ms: {'met' if res['meets_target'] else 'NOT met'}   -> {out}")
PY
