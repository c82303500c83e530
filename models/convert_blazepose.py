#!/usr/bin/env python3
"""Reproducible conversion of BlazePose GHUM lite / full / heavy and the pose detector to ONNX.

Conversion-only tooling: needs tensorflow-cpu, tf2onnx, onnx and onnxruntime in a
separate venv (never the run-time .venv)::

    python3 -m venv .cache/convert-venv
    .cache/convert-venv/bin/pip install tensorflow-cpu==2.22.0 tf2onnx==1.17.0 onnx onnxruntime \
        opencv-python-headless onnxconverter-common
    .cache/convert-venv/bin/python models/convert_blazepose.py --work .cache/blazepose

Steps (each checked, the script stops on the first failure):
1. ``pip download mediapipe==0.10.14 --no-deps`` (source of the detector and the graph
   configs) and ``npm pack @mediapipe/pose@0.5.1675469404`` (source of the three
   landmark models: the wheel ships only "full"); extract the .tflite files and check
   their SHA-256 against the values below (the npm "full" is byte-identical to the
   wheel's).  The npm package's detector (packed inside
   ``pose_solution_packed_assets.data``) is a different file from the wheel's; the
   wheel's is kept because the decoded graphs (anchors, ROI settings) are the wheel's.
2. Decode mediapipe's own graph configs (the ``PoseDetectionCpu``, ``PoseDetectionToRoi``,
   ``PoseLandmarksToRoi``, ``PoseLandmarkByRoiCpu`` and
   ``TensorsToPoseLandmarksAndSegmentation`` subgraphs are compiled into
   ``_framework_bindings.so`` as serialized CalculatorGraphConfig protos) to text, so
   anchors, decoding, input ranges and ROI settings are read, not guessed.
3. Densify the detector: its weights are sparse (DENSIFY ops), which tf2onnx cannot
   read.  The interpreter is run with the default XNNPACK delegate disabled and
   ``experimental_preserve_all_tensors`` (with XNNPACK the densified tensors read
   back as zeros); each DENSIFY output becomes a constant buffer and the op is dropped.
4. tf2onnx all four models (opset 17).
5. Store the weights as float16 where that is exact (the .tflite files hold float16
   weights behind DEQUANTIZE ops, which tf2onnx expands to float32): each such
   initializer becomes float16 plus a ``Cast`` to float32, which ONNX Runtime folds
   at load time, so the files halve while the outputs stay those of float32 weights.
6. Drop the landmark models' segmentation output (``Identity_2``) and the nodes only it
   needs (``drop_outputs``): no stage uses the person mask, and its decoder is ~45 % of
   each model's inference time.  The other outputs stay bit-identical; the files before
   and after this step are pinned (``CONVERTED_SHA256``, ``ONNX_SHA256``).
7. Compare ONNX Runtime against the TFLite interpreter on real photographs (ROI crops
   for the landmark models, letterboxed frames for the detector) and print max |diff|.
8. ``--fp16``: also write float16-compute encodings of the landmark models (float32
   inputs and outputs kept) to the work folder, with the same comparison, for measuring
   them (on ONNX Runtime's CPU provider they are slower and less exact: not shipped).

``--int8`` (run-time venv only: onnxruntime, onnx, opencv and virtooair itself; no
tensorflow) quantises the committed float landmark models instead (their sha256 checked
first): the biases corrected for the mean error of int8 weight rounding (bias correction,
measured on the calibration crops), then onnxruntime static quantisation, QDQ, per-channel
int8 weights, uint8 activations, MinMax calibration on ROI crops of real photographs of
people from the Debian package ``opencv-doc`` (``apt-get download``; OpenCV's sample data,
Apache-2.0 AND BSD-3-Clause per the package's copyright file), then compares int8 with
float on held-out photographs (``bus.jpg``, ``zidane.jpg`` of the ultralytics wheel):
landmark pixels, world landmarks, thigh/shin/foot directions, pose flag, run time
(interleaved), and an error budget (int8 weights alone; int8 weights with the activations
rounded to 8, 10, 12, 16 bits, emulated in float: where the disagreement comes from).
The int8 files go to the work folder; ``--ship lite,full,heavy`` also writes the named
ones to ``--out`` (only models whose agreement holds belong there: models/blazepose.md).

``--test-assets DIR`` fetches what the vision tests read and the repository does not
commit (``make test`` runs it): the two ultralytics photographs and the three landmark
.tflite files of the npm package (for the comparison with the TFLite interpreter), each
checked against its sha256.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import re
import subprocess
import sys
import types
import zipfile
from pathlib import Path

import numpy as np

MEDIAPIPE = "mediapipe==0.10.14"
NPM_POSE = "@mediapipe/pose@0.5.1675469404"
DETECTOR_TFLITE = "mediapipe/modules/pose_detection/pose_detection.tflite"   # in the wheel
WHEEL_FULL_TFLITE = "mediapipe/modules/pose_landmark/pose_landmark_full.tflite"
LANDMARK_MODELS = ("lite", "full", "heavy")
# SHA-256 of the source files: a different download stops the conversion.
SOURCE_SHA256 = {
    DETECTOR_TFLITE: "9ba9dd3d42efaaba86b4ff0122b06f29c4122e756b329d89dca1e297fd8f866c",
    WHEEL_FULL_TFLITE: "e9a5c5cb17f736fafd4c2ec1da3b3d331d6edbe8a0d32395855aeb2cdfd64b9f",
    "package/pose_landmark_lite.tflite": "f17bfbecadb61c3be1baa8b8d851cc6619c870a87167b32848ad20db306b9d61",
    "package/pose_landmark_full.tflite": "e9a5c5cb17f736fafd4c2ec1da3b3d331d6edbe8a0d32395855aeb2cdfd64b9f",
    "package/pose_landmark_heavy.tflite": "59e42d71bcd44cbdbabc419f0ff76686595fd265419566bd4009ef703ea8e1fe",
}
GRAPHS = ("PoseDetectionCpu", "PoseDetectionToRoi", "PoseLandmarksToRoi", "PoseLandmarkByRoiCpu",
          "TensorsToPoseLandmarksAndSegmentation", "PoseLandmarksAndSegmentationInverseProjection",
          "PoseLandmarkFiltering")
# Sample photographs for the numeric check: shipped inside a PyPI wheel, used only here.
SAMPLE_WHEEL = "ultralytics==8.3.0"
SAMPLE_IMAGES = ("ultralytics/assets/bus.jpg", "ultralytics/assets/zidane.jpg")
MODELS_DIR = Path(__file__).resolve().parent
SAMPLE_SHA256 = {
    "ultralytics/assets/bus.jpg": "c02019c4979c191eb739ddd944445ef408dad5679acab6fd520ef9d434bfbc63",
    "ultralytics/assets/zidane.jpg": "16d73869e3267a7d4ed00de8e860833bd1657c1b252e94c0c348277adc7b6edb",
}
# The landmark models as tf2onnx + float16 storage (steps 4-5) write them, with the
# segmentation output: the conversion stops when they differ.
CONVERTED_SHA256 = {
    "lite": "86b167b9b6621daa348652f8cecbcf8e4665104453ad1529ffcf9b636b5fd5f2",
    "full": "8f8e04b0ee8fc1c3359e151fb00d26030030d61b02ed41ec00ae44d9c972f1be",
    "heavy": "0452b15fce4ac66e28c67cc1f002c44e558f31c914013533c25d1758785ee220",
}
# The committed float landmark models (step 6 drops the segmentation output), which the
# int8 ones are made from (models/blazepose.md).
ONNX_SHA256 = {
    "lite": "bbe47b5da365bd354053e4363cd219964be077b436df5b618f96d750942bf1b9",
    "full": "f9537ae586857b9841a4a93ad15a97beac3ab9039050dfc813476431dd43107b",
    "heavy": "f5b147e6484284cecbe810a6d47d8adaaded9a9ff75ffb2c12708238d9edde5b",
}
# The int8 files this script made with onnxruntime 1.32.0 from the inputs above (the
# quantiser is deterministic for fixed inputs; another onnxruntime may write other bytes).
INT8_SHA256 = {
    "lite": "415097ad5609ed3959a97b5297e022f5ba34be15eea866592f4abfe40f9c2b78",
    "full": "c99408cd5184d60e347e2e1ff48eb152f792e83888c6bf2690abfee88476435f",
    "heavy": "5baa826c102ac96f41e1a673e0485c49720c7cea284e0d39df5ceb066e2607f4",
}
# Calibration photographs: OpenCV's sample data as Debian ships it (opencv-doc), people in
# an office, a footballer mid-kick and a pedestrian scene; none of them is committed.
CALIB_DEB = ("opencv-doc", "4.6.0+dfsg-12", "4b12681df35878207ac7097dc66184b2ae552e4bf4ddd2af04a0f03ed0b8682a")
CALIB_DIR = "usr/share/doc/opencv-doc/examples/data"
CALIB_SHA256 = {
    "basketball1.png": "ba06f6701f7260998b430c39b6557f775497e6ce7b1a74f0b7ea6af371bf54a6",
    "basketball2.png": "b3047772e0dc6c9d83c26f64894ca1a897f799f855c5574ac24b2ef934c2978e",
    "messi5.jpg": "1d570e49654e84c7a943918537bd9e5e1ef82920152e147c834006e235be97c9",
    "vtest.avi": "45cddc9490be69345cbdab64ca583be65987e864ca408038e648db99e10516cf",
}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def pip_download(spec: str, dest: Path) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    name = spec.split("==")[0].replace("-", "_")
    have = sorted(dest.glob(f"{name}-{spec.split('==')[1]}-*.whl"))
    if not have:
        subprocess.run([sys.executable, "-m", "pip", "download", "-q", "--no-deps", spec, "-d", str(dest)],
                       check=True)
        have = sorted(dest.glob(f"{name}-{spec.split('==')[1]}-*.whl"))
    return have[0]


def npm_pack(spec: str, dest: Path) -> Path:
    """The npm tarball of ``spec`` (``npm pack``: the registry's own client)."""
    dest.mkdir(parents=True, exist_ok=True)
    name, version = spec.rsplit("@", 1)
    tgz = dest / f"{name.lstrip('@').replace('/', '-')}-{version}.tgz"
    if not tgz.is_file():
        subprocess.run(["npm", "pack", "--silent", spec], cwd=dest, check=True, stdout=subprocess.DEVNULL)
    return tgz


def extract_tgz(tgz: Path, members: list[str], dest: Path) -> None:
    import tarfile
    with tarfile.open(tgz) as t:
        for m in members:
            if not (dest / m).exists():
                t.extract(m, dest, filter="data")


def check_sha(path: Path, key: str) -> str:
    got = sha256(path)
    if got != SOURCE_SHA256[key]:
        raise RuntimeError(f"{path}: sha256 {got}, expected {SOURCE_SHA256[key]}")
    return got


def extract(wheel: Path, members: list[str], dest: Path) -> None:
    with zipfile.ZipFile(wheel) as z:
        for m in members:
            out = dest / m
            if not out.exists():
                z.extract(m, dest)


# ---------------------------------------------------------------- graph configs
_CONFIG_FIELDS = {1, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 1001, 1002}


def _varint(b: bytes, i: int) -> tuple[int, int]:
    r = s = 0
    while True:
        if i >= len(b) or s > 63:
            raise ValueError("bad varint")
        c = b[i]
        i += 1
        r |= (c & 0x7F) << s
        s += 7
        if not c & 0x80:
            return r, i


def _walk(b: bytes, i: int, end: int) -> tuple[list[tuple[int, int]], int]:
    """Generic protobuf wire walk restricted to CalculatorGraphConfig field numbers."""
    fields = []
    while i < end:
        t, j = _varint(b, i)
        f, w = t >> 3, t & 7
        if f not in _CONFIG_FIELDS:
            break
        if w == 0:
            _, j = _varint(b, j)
        elif w == 2:
            n, j = _varint(b, j)
            if j + n > end:
                break
            fields.append((f, j))
            j += n
        else:
            break
        i = j
    return fields, i


def find_graph_blobs(so: bytes, name: str) -> bytes:
    """The serialized CalculatorGraphConfig whose ``type`` (field 20) is ``name``."""
    pat = b"\xa2\x01" + bytes([len(name)]) + name.encode()
    for m in re.finditer(re.escape(pat), so):
        p, best = m.start(), None
        for s in range(p, max(0, p - 30000), -1):
            try:
                fields, e = _walk(so, s, min(len(so), p + 5000))
            except ValueError:
                continue
            if e > p and fields and fields[0][0] in (1, 10, 15, 16, 17) and any(a == p + 3 for _, a in fields):
                best = (s, e)
        if best:
            return so[best[0]:best[1]]
    raise RuntimeError(f"graph {name} not found in the mediapipe wheel")


def dump_graphs(wheel: Path, root: Path, out_dir: Path) -> None:
    import glob
    import importlib

    with zipfile.ZipFile(wheel) as z:
        names = [n for n in z.namelist() if n.endswith("_pb2.py") or "_framework_bindings" in n]
        for n in names:
            if not (root / n).exists():
                z.extract(n, root)
    sys.path.insert(0, str(root))
    pkg = types.ModuleType("mediapipe")
    pkg.__path__ = [str(root / "mediapipe")]  # skip mediapipe/__init__ (it loads the .so)
    sys.modules["mediapipe"] = pkg
    from google.protobuf import text_format
    from mediapipe.framework import calculator_pb2  # type: ignore[import-not-found]
    for f in sorted(glob.glob(str(root / "mediapipe" / "**" / "*_pb2.py"), recursive=True)):
        mod = f[len(str(root)) + 1:-3].replace("/", ".")
        try:
            importlib.import_module(mod)  # registers the calculator option extensions
        except Exception:  # noqa: BLE001 - unrelated protos with missing deps
            pass
    so = next(root.glob("mediapipe/python/_framework_bindings*.so")).read_bytes()
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in GRAPHS:
        g = calculator_pb2.CalculatorGraphConfig()
        g.ParseFromString(find_graph_blobs(so, name))
        assert g.type == name, g.type
        (out_dir / f"{name}.pbtxt").write_text(
            f"# Decoded from {MEDIAPIPE} (_framework_bindings.so) by models/convert_blazepose.py\n"
            f"# Copyright The MediaPipe Authors, Apache-2.0.\n" + text_format.MessageToString(g))
        print(f"graph {name}: {len(g.node)} nodes -> {out_dir / (name + '.pbtxt')}")


# ---------------------------------------------------------------- densify
def _interpreter(path: Path, preserve: bool = False):
    import tensorflow as tf
    return tf.lite.Interpreter(
        model_path=str(path), experimental_preserve_all_tensors=preserve,
        experimental_op_resolver_type=tf.lite.experimental.OpResolverType.BUILTIN_WITHOUT_DEFAULT_DELEGATES)


def densify(src: Path, dst: Path) -> int:
    from tensorflow.lite.python import schema_py_generated as schema
    from tensorflow.lite.tools import flatbuffer_utils as fbu

    it = _interpreter(src, preserve=True)
    it.allocate_tensors()
    it.set_tensor(it.get_input_details()[0]["index"],
                  np.zeros(it.get_input_details()[0]["shape"], np.float32))
    it.invoke()
    model = fbu.read_model(str(src))
    sg = model.subgraphs[0]
    densify_codes = {i for i, c in enumerate(model.operatorCodes)
                     if max(c.builtinCode, c.deprecatedBuiltinCode) == schema.BuiltinOperator.DENSIFY}
    keep, n = [], 0
    for op in sg.operators:
        if op.opcodeIndex not in densify_codes:
            keep.append(op)
            continue
        out = int(op.outputs[0])
        dense = np.asarray(it.get_tensor(out))
        if not np.any(dense):
            raise RuntimeError(f"densified tensor {out} reads back as zeros (XNNPACK active?)")
        buf = schema.BufferT()
        buf.data = np.frombuffer(dense.tobytes(), np.uint8).copy()
        model.buffers.append(buf)
        sg.tensors[out].buffer = len(model.buffers) - 1
        n += 1
    sg.operators = keep
    # The sparse source tensors are now unused; drop their data so nothing reads them.
    for t in sg.tensors:
        if t.sparsity is not None:
            model.buffers[t.buffer].data = None
            t.sparsity = None
    fbu.write_model(model, str(dst))
    return n


# ---------------------------------------------------------------- convert + verify
def tf2onnx(src: Path, dst: Path) -> None:
    subprocess.run([sys.executable, "-m", "tf2onnx.convert", "--tflite", str(src), "--output", str(dst),
                    "--opset", "17"], check=True)


def _letterbox(img: np.ndarray, size: int, lo: float, hi: float) -> np.ndarray:
    import cv2
    h, w = img.shape[:2]
    s = size / max(h, w)
    nw, nh = round(w * s), round(h * s)
    out = np.zeros((size, size, 3), np.float32)
    x0, y0 = (size - nw) // 2, (size - nh) // 2
    rgb = cv2.cvtColor(cv2.resize(img, (nw, nh), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB)
    out[y0:y0 + nh, x0:x0 + nw] = rgb.astype(np.float32) / 255.0 * (hi - lo) + lo
    if lo != 0.0:  # BORDER_ZERO pads with 0 of the *output* range's image, i.e. value lo
        mask = np.ones((size, size), bool)
        mask[y0:y0 + nh, x0:x0 + nw] = False
        out[mask] = lo
    return out


def sample_inputs(work: Path) -> dict[str, list[np.ndarray]]:
    import cv2
    wheel = pip_download(SAMPLE_WHEEL, work / "wheels")
    extract(wheel, list(SAMPLE_IMAGES), work / "samples")
    imgs = [cv2.imread(str(work / "samples" / p)) for p in SAMPLE_IMAGES]
    det = [_letterbox(im, 224, -1.0, 1.0) for im in imgs]
    # Landmark model: person-sized crops of the bus photo (four people) and zidane.
    bus, zid = imgs
    crops = [bus[350:950, 0:330], bus[380:900, 180:420], zid[0:720, 600:1100], bus]
    lmk = [_letterbox(c, 256, 0.0, 1.0) for c in crops]
    return {"detector": det, "landmark": lmk}


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(x, -80.0, 80.0)))


def verify(tfl: Path, onnx_path: Path, inputs: list[np.ndarray]) -> dict[str, float]:
    import onnxruntime as ort
    it = _interpreter(tfl)
    it.allocate_tensors()
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    out_names = [o.name for o in sess.get_outputs()]
    tfl_outs = sorted(it.get_output_details(), key=lambda d: d["name"])
    worst: dict[str, float] = {}
    for x in inputs:
        x = x[None].astype(np.float32)
        it.set_tensor(it.get_input_details()[0]["index"], x)
        it.invoke()
        got = dict(zip(out_names, sess.run(None, {sess.get_inputs()[0].name: x}), strict=True))
        for d in tfl_outs:
            ref = it.get_tensor(d["index"])
            key = next((k for k in got if k.split(":")[0] == d["name"]), None)
            if key is None:                 # an output the file dropped (step 6): nothing to compare
                continue
            diff = float(np.max(np.abs(ref - got[key])))
            worst[d["name"]] = max(worst.get(d["name"], 0.0), diff)
            # Logit outputs (scores, flag, segmentation, visibility) matter after the sigmoid.
            sig = float(np.max(np.abs(_sigmoid(ref) - _sigmoid(got[key]))))
            worst[d["name"] + "_sigmoid"] = max(worst.get(d["name"] + "_sigmoid", 0.0), sig)
            worst[d["name"] + "_absmax"] = max(worst.get(d["name"] + "_absmax", 0.0), float(np.max(np.abs(ref))))
    return worst


def fp16_storage(path: Path) -> int:
    """Rewrite ``path`` with every float32 initializer that float16 represents exactly
    stored as float16 behind a Cast; returns how many were rewritten."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper
    model = onnx.load(str(path))
    g = model.graph
    keep, casts = [], []
    for init in g.initializer:
        a = numpy_helper.to_array(init)
        if a.dtype == np.float32 and a.size >= 16:
            half = a.astype(np.float16)
            if np.array_equal(half.astype(np.float32), a):
                keep.append(numpy_helper.from_array(half, init.name + "__fp16"))
                casts.append(helper.make_node("Cast", [init.name + "__fp16"], [init.name], to=TensorProto.FLOAT,
                                              name=init.name + "__cast"))
                continue
        keep.append(init)
    nodes = list(g.node)
    del g.initializer[:]
    g.initializer.extend(keep)
    del g.node[:]
    g.node.extend(casts + nodes)
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return len(casts)


SEGMENTATION_OUTPUT = "Identity_2"
"""The landmark models' segmentation logits ([1, 256, 256, 1]).  No stage uses them, and
their decoder (upsampling back to the crop's full 256 x 256) is ~45 % of each model's
inference time (models/blazepose.md "Run time"), so the shipped files drop it."""


def drop_outputs(path: Path, drop: set[str]) -> int:
    """Rewrite ``path`` without the graph outputs ``drop`` and without every node, initializer
    and value_info only they needed; the other outputs are computed by the same nodes with
    the same weights (bit-identical), and the model's opsets, producer and metadata are
    kept.  Returns how many nodes were removed."""
    import onnx
    model = onnx.load(str(path))
    g = model.graph
    names = {o.name for o in g.output}
    if not drop <= names:
        raise RuntimeError(f"{path}: no output(s) {sorted(drop - names)} to drop (outputs {sorted(names)})")
    keep_out = [o for o in g.output if o.name not in drop]
    needed = {o.name for o in keep_out}
    keep_nodes = []
    for node in reversed(g.node):            # nodes are stored in topological order
        if any(t in needed for t in node.output):
            keep_nodes.append(node)
            needed.update(t for t in node.input if t)
    keep_nodes.reverse()
    removed = len(g.node) - len(keep_nodes)
    inits = [i for i in g.initializer if i.name in needed]
    infos = [v for v in g.value_info if v.name in needed]
    for field, items in (("node", keep_nodes), ("initializer", inits), ("value_info", infos), ("output", keep_out)):
        kept = list(items)
        g.ClearField(field)
        getattr(g, field).extend(kept)
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return removed


def to_fp16(src: Path, dst: Path) -> None:
    import onnx
    from onnxconverter_common import float16
    onnx.save(float16.convert_float_to_float16(onnx.load(str(src)), keep_io_types=True), str(dst))


def ort_diff(a: Path, b: Path, inputs: list[np.ndarray]) -> float:
    """Largest |difference| of any output of two ONNX files on the same inputs."""
    import onnxruntime as ort
    sa, sb = (ort.InferenceSession(str(p), providers=["CPUExecutionProvider"]) for p in (a, b))
    worst = 0.0
    for x in inputs:
        feed = {sa.get_inputs()[0].name: x[None].astype(np.float32)}
        for ya, yb in zip(sa.run(None, feed), sb.run(None, feed), strict=True):
            worst = max(worst, float(np.max(np.abs(ya - yb))))
    return worst


# ---------------------------------------------------------------- int8
def apt_download(pkg: str, version: str, want_sha: str, dest: Path) -> Path:
    """``apt-get download pkg=version`` (Debian's own client; no root needed) into dest."""
    dest.mkdir(parents=True, exist_ok=True)
    deb = dest / f"{pkg}_{version.replace(':', '%3a')}_all.deb"
    if not deb.is_file():
        subprocess.run(["apt-get", "download", f"{pkg}={version}"], cwd=dest, check=True)
    got = sha256(deb)
    if got != want_sha:
        raise RuntimeError(f"{deb}: sha256 {got}, expected {want_sha}")
    return deb


def calibration_files(work: Path) -> dict[str, Path]:
    """The opencv-doc sample files (checked), extracted from the .deb with dpkg-deb."""
    deb = apt_download(*CALIB_DEB, work / "deb")
    root = work / "opencv-doc"
    if not (root / CALIB_DIR).is_dir():
        subprocess.run(["dpkg-deb", "-x", str(deb), str(root)], check=True)
    out = {}
    for name, want in CALIB_SHA256.items():
        path = root / CALIB_DIR / name
        if sha256(path) != want:
            raise RuntimeError(f"{path}: sha256 {sha256(path)}, expected {want}")
        out[name] = path
    return out


def sample_photos(work: Path) -> dict[str, Path]:
    """bus.jpg and zidane.jpg from the ultralytics wheel (checked)."""
    wheel = pip_download(SAMPLE_WHEEL, work / "wheels")
    extract(wheel, list(SAMPLE_IMAGES), work / "samples")
    out = {}
    for m in SAMPLE_IMAGES:
        path = work / "samples" / m
        if sha256(path) != SAMPLE_SHA256[m]:
            raise RuntimeError(f"{path}: sha256 {sha256(path)}, expected {SAMPLE_SHA256[m]}")
        out[Path(m).name] = path
    return out


def fetch_test_assets(dest: Path) -> None:
    """What the vision tests read and git does not hold (``make test``): the photographs
    and the source .tflite landmark models, each checked; cheap when already there."""
    dest.mkdir(parents=True, exist_ok=True)
    for name, path in sample_photos(dest / "work").items():
        if not (dest / name).is_file() or sha256(dest / name) != sha256(path):
            (dest / name).write_bytes(path.read_bytes())
    members = [f"package/pose_landmark_{m}.tflite" for m in LANDMARK_MODELS]
    if not all((dest / m).is_file() and sha256(dest / m) == SOURCE_SHA256[m] for m in members):
        tgz = npm_pack(NPM_POSE, dest / "work" / "npm")
        extract_tgz(tgz, members, dest)
        for m in members:
            check_sha(dest / m, m)
    print(f"test assets in {dest}: {', '.join(SAMPLE_IMAGES)} and {', '.join(members)}")


def _blazepose(model: str = "full"):
    sys.path.insert(0, str(MODELS_DIR.parent / "daemon"))
    from virtooair.camera_legs.vision.blazepose import BlazePose
    return BlazePose(MODELS_DIR, intra_op_threads=1, model=model)


def _frames(files: dict[str, Path]) -> list[tuple[str, np.ndarray]]:
    """The still photographs, plus every 40th frame of vtest.avi at twice its size (its
    walkers are ~90 px tall: the detector needs them larger)."""
    import cv2
    out = []
    for name, path in files.items():
        if path.suffix == ".avi":
            cap = cv2.VideoCapture(str(path))
            i = 0
            while True:
                ok, f = cap.read()
                if not ok:
                    break
                if i % 40 == 0:
                    out.append((f"{name}#{i}", cv2.resize(f, None, fx=2.0, fy=2.0, interpolation=cv2.INTER_CUBIC)))
                i += 1
        else:
            out.append((name, cv2.imread(str(path))))
    return out


def landmark_crops(frames: list[tuple[str, np.ndarray]], augment: bool) -> list[tuple[str, np.ndarray]]:
    """Landmark-model inputs as the legs stage makes them: for each person the detector
    finds (mirror images too), the ROI from the detection and the ROI from the landmarks
    (what tracking feeds the model); ``augment`` adds scaled, rotated, darker and brighter
    versions of the tracking crop (calibration must see the ranges the camera produces)."""
    import itertools

    from virtooair.camera_legs.vision.roi import RotatedRect
    bp = _blazepose()
    out = []
    for name, im in frames:
        for flip in (False, True):
            img = np.ascontiguousarray(im[:, ::-1]) if flip else im
            for k, det in enumerate(bp.detect(img)[:4]):
                tag = f"{name}{'/flip' if flip else ''}/p{k}"
                roi = bp.roi_from_detection(det)
                out.append((tag + "/det", bp.landmark_input(img, roi)[0]))
                res = bp.landmarks(img, roi)
                if not res.present:
                    continue
                track = bp.roi_from_landmarks(res)
                out.append((tag + "/track", bp.landmark_input(img, track)[0]))
                if not augment:
                    continue
                for sc, ang, gain in itertools.product((0.85, 1.15), (-0.2, 0.2), (0.7, 1.3)):
                    r = RotatedRect(track.cx, track.cy, track.w * sc, track.h * sc, track.rotation + ang)
                    x = np.clip(bp.landmark_input(img, r)[0] * gain, 0.0, 1.0).astype(np.float32)
                    out.append((f"{tag}/aug{sc},{ang},{gain}", x))
    return out


def float32_weights(src: Path, dst: Path) -> None:
    """The committed file with its float16-stored weights back as float32 initializers
    (the quantiser needs the weights as initializers of the Conv nodes, not Cast outputs)."""
    import onnx
    from onnx import numpy_helper
    model = onnx.load(str(src))
    g = model.graph
    inits = {i.name: i for i in g.initializer}
    nodes, unfolded = [], []
    for n in g.node:
        if n.op_type == "Cast" and n.input[0].endswith("__fp16") and n.input[0] in inits:
            unfolded.append(numpy_helper.from_array(numpy_helper.to_array(inits[n.input[0]]).astype(np.float32),
                                                    n.output[0]))
            continue
        nodes.append(n)
    keep = [i for i in g.initializer if not i.name.endswith("__fp16")] + unfolded
    del g.initializer[:]
    g.initializer.extend(keep)
    del g.node[:]
    g.node.extend(nodes)
    onnx.checker.check_model(model)
    onnx.save(model, str(dst))


def int8_weights(w: np.ndarray) -> np.ndarray:
    """What ``quantize_static(per_channel=True, weight_type=QInt8)`` makes of a Conv weight,
    dequantised: symmetric, one scale per output channel, max |w| -> 127 (checked against
    the quantised file by tests/camera_legs/vision/test_int8.py)."""
    r = np.abs(w.reshape(w.shape[0], -1)).max(axis=1)
    scale = np.where(r > 0, r / 127.0, 1.0).astype(np.float32).reshape((-1,) + (1,) * (w.ndim - 1))
    return (np.clip(np.round(w / scale), -127, 127) * scale).astype(np.float32)


def _plain_session(model):
    """A session on an in-memory model, no graph rewrites (what the graph says is what runs)."""
    import onnxruntime as ort
    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    opts.intra_op_num_threads = 1
    return ort.InferenceSession(model.SerializeToString(), opts, providers=["CPUExecutionProvider"])


def bias_correct(src: Path, dst: Path, calib: list[np.ndarray]) -> int:
    """Bias correction for weight rounding (Nagel et al. 2019, "Data-free quantization"):
    rounding a Conv's weights to int8 adds ``conv(a, W8 - W)`` to its output, and over the
    calibration crops that term has a mean per output channel that is far from zero (the
    2x2 landmark head alone: 2.6 px on every crop alike).  Each Conv's bias gets that mean
    subtracted, measured exactly (the conv of its real float input with ``W8 - W``, borders
    included).  Returns the number of Convs corrected."""
    import onnx
    from onnx import helper, numpy_helper
    model = onnx.load(str(src))
    inits = {i.name: i for i in model.graph.initializer}
    convs = [n for n in model.graph.node if n.op_type == "Conv" and len(n.input) > 2
             and n.input[1] in inits and n.input[2] in inits]
    probe = onnx.ModelProto.FromString(model.SerializeToString())
    outs = []
    for k, c in enumerate(convs):
        w = numpy_helper.to_array(inits[c.input[1]]).astype(np.float32)
        probe.graph.initializer.append(numpy_helper.from_array(int8_weights(w) - w, f"bias_correct_dw_{k}"))
        node = helper.make_node("Conv", [c.input[0], f"bias_correct_dw_{k}"], [f"bias_correct_out_{k}"])
        node.attribute.extend(c.attribute)
        probe.graph.node.append(node)
        probe.graph.output.append(helper.make_empty_tensor_value_info(f"bias_correct_out_{k}"))
        outs.append(f"bias_correct_out_{k}")
    sess = _plain_session(probe)
    total = [np.zeros(0)] * len(convs)
    for x in calib:
        for k, y in enumerate(sess.run(outs, {"input_1": x})):
            m = y.mean(axis=(0, 2, 3), dtype=np.float64)
            total[k] = m if total[k].size == 0 else total[k] + m
    for c, t in zip(convs, total, strict=True):
        b = numpy_helper.to_array(inits[c.input[2]]).astype(np.float64) - t / len(calib)
        inits[c.input[2]].CopyFrom(numpy_helper.from_array(b.astype(np.float32), c.input[2]))
    onnx.save(model, str(dst))
    return len(convs)


def fake_quant(pre: Path, int8: Path, dst: Path, act_bits: int | None, int32_biases: bool = True) -> None:
    """The quantiser's input graph in float with the int8 file's rounding emulated: its
    int8 Conv weights and int32 biases, dequantised (``int32_biases=False`` keeps the
    graph's own float biases: another graph than the one quantised), and, with
    ``act_bits``, every activation it quantises rounded on the same range [lo, hi] to
    2**act_bits levels (8: the file's own QuantizeLinear/DequantizeLinear, bit-exact; more:
    how many bits the network would need).  For the error budget in models/blazepose.md;
    not a model to run."""
    import onnx
    from onnx import helper, numpy_helper
    q = onnx.load(str(int8))
    qi = {i.name: numpy_helper.to_array(i) for i in q.graph.initializer}
    act: dict[str, tuple[float, float]] = {}
    weights: dict[str, np.ndarray] = {}
    for n in q.graph.node:
        if n.op_type == "QuantizeLinear" and n.input[0] not in qi:
            act[n.input[0]] = (float(qi[n.input[1]]), float(qi[n.input[2]]))
        elif n.op_type == "DequantizeLinear" and n.input[0] in qi and n.input[0].endswith("_quantized") \
                and (int32_biases or qi[n.input[0]].dtype == np.int8):
            a, sc, zp = qi[n.input[0]].astype(np.float64), qi[n.input[1]], qi[n.input[2]].astype(np.float64)
            if sc.ndim:
                sc, zp = sc.reshape((-1,) + (1,) * (a.ndim - 1)), zp.reshape((-1,) + (1,) * (a.ndim - 1))
            weights[n.input[0][:-len("_quantized")]] = ((a - zp) * sc).astype(np.float32)
    model = onnx.load(str(pre))
    g = model.graph
    for init in g.initializer:
        if init.name in weights:
            init.CopyFrom(numpy_helper.from_array(weights[init.name], init.name))
    after: dict[str, list] = {}
    if act_bits is not None:
        for k, (t, (scale, zp)) in enumerate(act.items()):
            lo = -zp * scale
            step = scale * 255.0 / (2 ** act_bits - 1)
            names = [f"fq{k}_{s}" for s in ("step", "lo", "hi", "a", "b", "c", "out")]
            if act_bits == 8:               # the file's own operators (bit-exact emulation)
                g.initializer.extend([numpy_helper.from_array(np.float32(scale), names[0]),
                                      numpy_helper.from_array(np.uint8(zp), names[1])])
                after[t] = [helper.make_node("QuantizeLinear", [t, names[0], names[1]], [names[3]]),
                            helper.make_node("DequantizeLinear", [names[3], names[0], names[1]], [names[6]])]
                continue
            g.initializer.extend(numpy_helper.from_array(np.float32(v), nm)
                                 for v, nm in zip((step, lo, lo + 255.0 * scale), names[:3], strict=True))
            after[t] = [helper.make_node("Div", [t, names[0]], [names[3]]),
                        helper.make_node("Round", [names[3]], [names[4]]),
                        helper.make_node("Mul", [names[4], names[0]], [names[5]]),
                        helper.make_node("Clip", [names[5], names[1], names[2]], [names[6]])]
    rename = {t: nodes[-1].output[0] for t, nodes in after.items()}
    old = list(g.node)
    for n in old:
        for i, x in enumerate(n.input):
            if x in rename:
                n.input[i] = rename[x]
    order = list(after.get(g.input[0].name, []))
    for n in old:
        order.append(n)
        for o in n.output:
            order.extend(after.get(o, []))
    for o in g.output:                      # a quantised graph output: the rounded value
        if o.name in rename:
            order.append(helper.make_node("Identity", [rename[o.name]], [o.name + "_fq"]))
            o.name = o.name + "_fq"
    del g.node[:]
    g.node.extend(order)
    onnx.save(model, str(dst))


def error_budget(model: str, work: Path, crops: list[tuple[str, np.ndarray]]) -> dict[str, dict[str, float]]:
    """Where int8 loses its agreement with float (models/blazepose.md): int8 weights alone,
    then int8 weights with activations rounded to 8 (the int8 file), 10, 12 and 16 bits."""
    pre, dst = (work / f"pose_landmark_{model}_{k}.onnx" for k in ("pre", "int8"))
    flt = MODELS_DIR / f"pose_landmark_{model}.onnx"
    keep = ("px_mean", "legs_px_mean", "world_mm_mean", "thigh_deg_mean", "shin_deg_mean", "foot_deg_mean")
    out = {}
    for label, bits in (("int8 weights, float activations", None), ("int8 weights, 8-bit activations", 8),
                        ("int8 weights, 10-bit activations", 10), ("int8 weights, 12-bit activations", 12),
                        ("int8 weights, 16-bit activations", 16)):
        fq = work / f"pose_landmark_{model}_fakequant.onnx"
        fake_quant(pre, dst, fq, bits)
        r = agreement(flt, fq, crops, plain=True)
        out[label] = {k: r[k] for k in keep}
        fq.unlink()
    return out


def quantize_int8(model: str, calib: list[np.ndarray], work: Path) -> Path:
    from onnxruntime.quantization import (
        CalibrationDataReader,
        CalibrationMethod,
        QuantFormat,
        QuantType,
        quantize_static,
    )
    from onnxruntime.quantization.shape_inference import quant_pre_process

    src = MODELS_DIR / f"pose_landmark_{model}.onnx"
    if sha256(src) != ONNX_SHA256[model]:
        raise RuntimeError(f"{src}: sha256 {sha256(src)}, expected {ONNX_SHA256[model]} (models/blazepose.md)")
    f32, bc, pre, dst = (work / f"pose_landmark_{model}_{k}.onnx" for k in ("f32", "bc", "pre", "int8"))
    float32_weights(src, f32)
    bias_correct(f32, bc, calib)
    quant_pre_process(str(bc), str(pre), skip_symbolic_shape=True)

    class Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self._it = iter(calib)

        def get_next(self) -> dict[str, np.ndarray] | None:
            x = next(self._it, None)
            return None if x is None else {"input_1": x}

    quantize_static(str(pre), str(dst), Reader(), quant_format=QuantFormat.QDQ, per_channel=True,
                    activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                    calibrate_method=CalibrationMethod.MinMax)
    return dst


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(np.dot(a, b) / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-12))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


SEGMENT_ENDS = {"thigh": ("hip", "knee"), "shin": ("knee", "ankle"), "foot": ("heel", "foot_index")}
LEG_POINTS = ("hip", "knee", "ankle", "heel", "foot_index")


def agreement(ref_path: Path, test_path: Path, crops: list[tuple[str, np.ndarray]],
              plain: bool = False) -> dict[str, float]:
    """How far ``test`` is from ``ref`` on the same crops (where ref sees a person): all
    33 landmarks and the 10 leg landmarks in crop pixels, world landmarks in mm, leg segment
    directions of the world landmarks in degrees, pose flag and leg visibility.  ``plain``:
    run ``test`` without graph rewrites (an emulation graph, :func:`fake_quant`)."""
    sys.path.insert(0, str(MODELS_DIR.parent / "daemon"))
    import onnx

    from virtooair.camera_legs.vision.blazepose import L, _session
    ref = _session(ref_path, 1)
    test = _plain_session(onnx.load(str(test_path))) if plain else _session(test_path, 1)
    legs = [L[f"{s}_{p}"] for s in ("left", "right") for p in LEG_POINTS]
    rows: dict[str, list[float]] = {k: [] for k in ("px", "legs_px", "world_mm", "flag", "leg_visibility",
                                                    "thigh_deg", "shin_deg", "foot_deg")}
    for _, x in crops:
        a, b = (s.run(["Identity", "Identity_1", "Identity_4"], {"input_1": x}) for s in (ref, test))
        if float(a[1].ravel()[0]) < 0.5:
            continue
        la, lb = a[0].reshape(39, 5)[:33], b[0].reshape(39, 5)[:33]
        wa, wb = a[2].reshape(39, 3)[:33], b[2].reshape(39, 3)[:33]
        d = np.linalg.norm(la[:, :2] - lb[:, :2], axis=1)
        rows["px"].append(float(d.mean()))
        rows["legs_px"].append(float(d[legs].mean()))
        rows["world_mm"].append(1e3 * float(np.linalg.norm(wa - wb, axis=1).mean()))
        rows["flag"].append(abs(float(a[1].ravel()[0]) - float(b[1].ravel()[0])))
        rows["leg_visibility"].append(float(np.abs(_sigmoid(la[legs, 3]) - _sigmoid(lb[legs, 3])).mean()))
        for seg, (p0, p1) in SEGMENT_ENDS.items():
            for side in ("left", "right"):
                i0, i1 = L[f"{side}_{p0}"], L[f"{side}_{p1}"]
                rows[f"{seg}_deg"].append(_angle_deg(wa[i1] - wa[i0], wb[i1] - wb[i0]))
    out: dict[str, float] = {"crops": float(len(rows["px"]))}
    for k, v in rows.items():
        out[k + "_mean"] = round(float(np.mean(v)), 3) if v else float("nan")
        out[k + "_max"] = round(float(np.max(v)), 3) if v else float("nan")
    return out


def time_ms(paths: dict[str, Path], x: np.ndarray, rounds: int = 5, runs: int = 20) -> dict[str, float]:
    """Inference p50 per file, one thread, interleaved in rounds (a loaded machine's
    slow spells hit every file alike)."""
    import time
    sys.path.insert(0, str(MODELS_DIR.parent / "daemon"))
    from virtooair.camera_legs.vision.blazepose import _session
    sessions = {k: _session(p, 1) for k, p in paths.items()}
    ts: dict[str, list[float]] = {k: [] for k in paths}
    for s in sessions.values():
        s.run(None, {"input_1": x})
    for _ in range(rounds):
        for k, s in sessions.items():
            for _ in range(runs):
                t = time.perf_counter()
                s.run(None, {"input_1": x})
                ts[k].append(time.perf_counter() - t)
    return {k: round(1e3 * float(np.median(v)), 2) for k, v in ts.items()}


def int8_main(args: argparse.Namespace) -> int:
    work: Path = args.work
    work.mkdir(parents=True, exist_ok=True)
    calib_frames = _frames(calibration_files(work))
    held_out = _frames(sample_photos(work))
    calib = landmark_crops(calib_frames, augment=True)
    # held out: the same crop recipe as the calibration (augmented too: more views of few people)
    evaluation = landmark_crops(held_out, augment=True)
    in_sample = [c for c in calib if "/aug" not in c[0]]
    print(f"calibration: {len(calib)} crops of {len(calib_frames)} frames; held out: {len(evaluation)} crops")
    report: dict[str, dict] = {"calibration_crops": {"n": len(calib)}, "models": {}}
    ship = set(args.ship.split(",")) if args.ship else set()
    for m in LANDMARK_MODELS:
        dst = quantize_int8(m, [x for _, x in calib], work)
        flt = MODELS_DIR / f"pose_landmark_{m}.onnx"
        heavy = MODELS_DIR / "pose_landmark_heavy.onnx"
        r = {"int8_sha256": sha256(dst), "bytes": dst.stat().st_size, "float_bytes": flt.stat().st_size,
             "held_out_vs_float": agreement(flt, dst, evaluation),
             "calibration_photos_vs_float": agreement(flt, dst, in_sample),
             "held_out_float_vs_heavy": agreement(heavy, flt, evaluation),
             "held_out_int8_vs_heavy": agreement(heavy, dst, evaluation),
             "inference_ms_p50": time_ms({"float": flt, "int8": dst}, evaluation[0][1]),
             "held_out_error_budget": error_budget(m, work, evaluation)}
        import onnxruntime
        r["matches_pinned_sha256"] = r["int8_sha256"] == INT8_SHA256[m]
        if not r["matches_pinned_sha256"]:
            print(f"note: {m} int8 sha256 {r['int8_sha256']} differs from the pinned {INT8_SHA256[m]} "
                  f"(pinned with onnxruntime 1.32.0; this is {onnxruntime.__version__})")
        report["models"][m] = r
        print(m, json.dumps(r, indent=1))
        if m in ship:
            out = args.out / f"pose_landmark_{m}_int8.onnx"
            out.write_bytes(dst.read_bytes())
            print("wrote", out)
    (work / "int8_report.json").write_text(json.dumps(report, indent=2))
    print("report:", work / "int8_report.json")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=MODELS_DIR.parent / ".cache" / "blazepose")
    ap.add_argument("--out", type=Path, default=MODELS_DIR)
    ap.add_argument("--fp16", action="store_true", help="also write and check float16 landmark models (work folder)")
    ap.add_argument("--int8", action="store_true",
                    help="quantise the committed float landmark models to int8 and compare (no tensorflow needed)")
    ap.add_argument("--ship", default="", help="with --int8: models (lite,full,heavy) whose int8 file goes to --out")
    ap.add_argument("--test-assets", type=Path, default=None, metavar="DIR",
                    help="only fetch the vision tests' photographs and .tflite models into DIR")
    args = ap.parse_args()
    if args.test_assets is not None:
        fetch_test_assets(args.test_assets)
        return 0
    if args.int8:
        return int8_main(args)
    work: Path = args.work
    wheel = pip_download(MEDIAPIPE, work / "wheels")
    print("wheel", wheel.name, sha256(wheel))
    tgz = npm_pack(NPM_POSE, work / "npm")
    print("npm", tgz.name, sha256(tgz))
    src = work / "src"
    extract(wheel, [DETECTOR_TFLITE, WHEEL_FULL_TFLITE], src)
    lmk_members = [f"package/pose_landmark_{m}.tflite" for m in LANDMARK_MODELS]
    extract_tgz(tgz, lmk_members, src)
    for key in (DETECTOR_TFLITE, WHEEL_FULL_TFLITE, *lmk_members):
        check_sha(src / key, key)
    dump_graphs(wheel, src, args.out / "blazepose_graphs")

    det_tfl = src / DETECTOR_TFLITE
    det_dense = work / "pose_detection_dense.tflite"
    print("densified", densify(det_tfl, det_dense), "DENSIFY ops")

    results = {}
    inputs = sample_inputs(work)
    # Each job: output name, file to convert, file to compare against (the ORIGINAL tflite,
    # sparse for the detector, so densification is checked too), sample inputs.
    jobs = [("pose_detection", det_dense, det_tfl, "detector")]
    jobs += [(f"pose_landmark_{m}", src / f"package/pose_landmark_{m}.tflite",
              src / f"package/pose_landmark_{m}.tflite", "landmark") for m in LANDMARK_MODELS]
    for name, tfl, ref, kind in jobs:
        dst = args.out / f"{name}.onnx"
        tf2onnx(tfl, dst)
        if args.fp16 and kind == "landmark":
            half = work / f"{name}_fp16.onnx"
            to_fp16(dst, half)
            results[name + "_fp16"] = {"onnx_sha256": sha256(half), "bytes": half.stat().st_size,
                                       "max_abs_diff": verify(ref, half, inputs[kind]),
                                       "n_inputs": len(inputs[kind])}
        full32 = work / f"{name}_float32.onnx"
        full32.write_bytes(dst.read_bytes())
        print(name, "float16-stored initializers:", fp16_storage(dst))
        if kind == "landmark":
            m = name.removeprefix("pose_landmark_")
            if sha256(dst) != CONVERTED_SHA256[m]:
                raise RuntimeError(f"{dst}: sha256 {sha256(dst)}, expected {CONVERTED_SHA256[m]} "
                                   "(another tensorflow / tf2onnx / onnx?)")
            print(name, "nodes only the segmentation needed, dropped:", drop_outputs(dst, {SEGMENTATION_OUTPUT}))
            drop_outputs(full32, {SEGMENTATION_OUTPUT})      # compared below: the same outputs
            if sha256(dst) != ONNX_SHA256[m]:
                raise RuntimeError(f"{dst}: sha256 {sha256(dst)}, expected {ONNX_SHA256[m]}")
        results[name] = {"tflite_sha256": sha256(ref), "onnx_sha256": sha256(dst), "bytes": dst.stat().st_size,
                         "max_abs_diff": verify(ref, dst, inputs[kind]), "n_inputs": len(inputs[kind]),
                         "dropped_outputs": [SEGMENTATION_OUTPUT] if kind == "landmark" else [],
                         "max_abs_diff_vs_float32_weights": ort_diff(full32, dst, inputs[kind])}
    print(json.dumps(results, indent=2))
    (work / "verification.json").write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
