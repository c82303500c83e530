"""The int8 landmark models' recipe (models/convert_blazepose.py --int8) on real photographs:
the float32-weight unfolding is exact, the quantised file is QDQ with per-channel int8
weights, and it still finds the person.  How far int8 is from float (too far to ship:
models/blazepose.md) is measured by the script; here only what a broken recipe would miss."""
from __future__ import annotations

import numpy as np
import pytest

from virtooair.camera_legs.vision.blazepose import BlazePose, L, _session, landmark_file
from virtooair.model_files import models_dir


@pytest.fixture(scope="module")
def lite_int8(convert, basketball_photos, bus_photo, tmp_path_factory):
    frames = [("basketball1", basketball_photos[0]), ("bus", bus_photo)]
    calib = convert.landmark_crops(frames, augment=True)
    assert len(calib) >= 12
    return convert.quantize_int8("lite", [x for _, x in calib], tmp_path_factory.mktemp("int8"))


def test_float32_weights_are_the_committed_model_exactly(convert, basketball_photos, blazepose, tmp_path):
    out = tmp_path / "lite_f32.onnx"
    convert.float32_weights(models_dir() / landmark_file("lite"), out)
    a, b = _session(models_dir() / landmark_file("lite"), 1), _session(out, 1)
    x, _ = blazepose.landmark_input(basketball_photos[0],
                                    blazepose.roi_from_detection(blazepose.detect(basketball_photos[0])[0]))
    for ya, yb in zip(a.run(None, {"input_1": x}), b.run(None, {"input_1": x}), strict=True):
        assert np.array_equal(ya, yb)


def test_int8_file_is_qdq_with_per_channel_int8_weights(lite_int8):
    import onnx
    from onnx import numpy_helper
    m = onnx.load(str(lite_int8))
    ops = [n.op_type for n in m.graph.node]
    assert ops.count("QuantizeLinear") > 50 and ops.count("DequantizeLinear") > 100
    inits = {i.name: numpy_helper.to_array(i) for i in m.graph.initializer}
    convs = [n for n in m.graph.node if n.op_type == "Conv"]
    producer = {o: n for n in m.graph.node for o in n.output}
    per_channel = 0
    for c in convs:
        dq = producer[c.input[1]]                               # the weight comes through a DequantizeLinear
        assert dq.op_type == "DequantizeLinear" and inits[dq.input[0]].dtype == np.int8
        per_channel += inits[dq.input[1]].size == inits[dq.input[0]].shape[0]   # one scale per output channel
    assert per_channel == len(convs) > 30
    assert lite_int8.stat().st_size < 0.75 * (models_dir() / landmark_file("lite")).stat().st_size


def test_int8_still_finds_the_person_on_a_held_out_photograph(lite_int8, basketball_photos, convert):
    """basketball2 was not among the calibration frames: the pose flag and the legs hold,
    and the script's agreement numbers are finite and in range."""
    import shutil
    d = lite_int8.parent                                        # holds pose_landmark_lite_int8.onnx
    shutil.copyfile(models_dir() / "pose_detection.onnx", d / "pose_detection.onnx")
    q = BlazePose(d, intra_op_threads=1, model="lite_int8")
    f = BlazePose(intra_op_threads=1, model="lite")
    img = basketball_photos[1]
    roi = f.roi_from_detection(max(f.detect(img), key=lambda x: x.score))
    a, b = f.landmarks(img, roi), q.landmarks(img, roi)
    assert b.present and b.pose_score > 0.9
    legs = [L[f"{s}_{j}"] for s in ("left", "right") for j in ("hip", "knee", "ankle")]
    assert np.median(np.linalg.norm(a.image_px[legs, :2] - b.image_px[legs, :2], axis=1)) < 25.0
    for side in ("left", "right"):
        assert b.image_px[L[f"{side}_hip"], 1] < b.image_px[L[f"{side}_knee"], 1] < b.image_px[L[f"{side}_ankle"], 1]
    agree = convert.agreement(models_dir() / landmark_file("lite"), d / "pose_landmark_lite_int8.onnx",
                              [("b2", q.landmark_input(img, roi)[0])])
    assert agree["crops"] == 1 and 0 < agree["px_mean"] < 25 and 0 < agree["thigh_deg_mean"] < 45
    assert agree["flag_max"] < 0.1


def test_int8_weights_are_what_the_quantiser_wrote(convert, lite_int8):
    """bias_correct() predicts the quantiser's weight rounding: if another onnxruntime
    rounds differently, the correction would be computed for the wrong weights."""
    import onnx
    from onnx import numpy_helper
    q = onnx.load(str(lite_int8))
    pre = onnx.load(str(lite_int8.parent / "pose_landmark_lite_pre.onnx"))
    floats = {i.name: numpy_helper.to_array(i) for i in pre.graph.initializer}
    qi = {i.name: numpy_helper.to_array(i) for i in q.graph.initializer}
    checked = 0
    for n in q.graph.node:
        if n.op_type != "DequantizeLinear" or not n.input[0].endswith("_quantized") or qi[n.input[0]].dtype != np.int8:
            continue
        w = floats[n.input[0][:-len("_quantized")]]
        mine = convert.int8_weights(w)
        theirs = qi[n.input[0]].astype(np.float32) * qi[n.input[1]].reshape((-1,) + (1,) * (w.ndim - 1))
        assert np.array_equal(mine, theirs.astype(np.float32)), n.input[0]
        checked += 1
    assert checked > 30


def test_bias_correction_removes_most_of_the_weight_rounding_error(convert, lite_int8, basketball_photos, tmp_path):
    """int8 weights with float activations, on a photograph the calibration did not see:
    with the corrected biases the landmarks stay far closer to float than without (on the
    committed recipe's photographs 1.0 vs 4.4 px: models/blazepose.md)."""
    d = lite_int8.parent
    f = BlazePose(intra_op_threads=1, model="lite")
    img = basketball_photos[1]
    roi = f.roi_from_detection(max(f.detect(img), key=lambda x: x.score))
    track = f.roi_from_landmarks(f.landmarks(img, roi))
    crops = [("b2", f.landmark_input(img, roi)[0]), ("b2/track", f.landmark_input(img, track)[0])]
    ref = models_dir() / landmark_file("lite")
    err = {}
    for label, graph in (("corrected", d / "pose_landmark_lite_pre.onnx"),
                         ("uncorrected", d / "pose_landmark_lite_f32.onnx")):
        convert.fake_quant(graph, lite_int8, tmp_path / f"{label}.onnx", None, int32_biases=False)
        err[label] = convert.agreement(ref, tmp_path / f"{label}.onnx", crops, plain=True)["px_mean"]
    assert err["corrected"] < 0.6 * err["uncorrected"], err


def test_fake_quant_at_8_bits_is_the_int8_file(convert, lite_int8, basketball_photos, tmp_path):
    """The error budget's emulation is faithful: rounding every activation to 8 bits on the
    file's own ranges gives exactly what the int8 file computes (both without graph rewrites)."""
    import onnx
    f = BlazePose(intra_op_threads=1, model="lite")
    img = basketball_photos[1]
    x = f.landmark_input(img, f.roi_from_detection(max(f.detect(img), key=lambda x: x.score)))[0]
    convert.fake_quant(lite_int8.parent / "pose_landmark_lite_pre.onnx", lite_int8, tmp_path / "fq8.onnx", 8)
    a = convert._plain_session(onnx.load(str(lite_int8))).run(None, {"input_1": x})
    b = convert._plain_session(onnx.load(str(tmp_path / "fq8.onnx"))).run(None, {"input_1": x})
    for ya, yb in zip(a, b, strict=True):                       # bit-exact: the same roundings
        assert np.array_equal(ya, yb)
    # the finer roundings (10-16 bits) are the same graph with Div/Round/Mul/Clip: at 16 bits
    # they leave the int8-weights-only model as it is
    convert.fake_quant(lite_int8.parent / "pose_landmark_lite_pre.onnx", lite_int8, tmp_path / "fq16.onnx", 16)
    convert.fake_quant(lite_int8.parent / "pose_landmark_lite_pre.onnx", lite_int8, tmp_path / "w8.onnx", None)
    c = convert._plain_session(onnx.load(str(tmp_path / "fq16.onnx"))).run(None, {"input_1": x})
    w = convert._plain_session(onnx.load(str(tmp_path / "w8.onnx"))).run(None, {"input_1": x})
    lc, lw = c[0].reshape(39, 5)[:33, :2], w[0].reshape(39, 5)[:33, :2]
    assert np.linalg.norm(lc - lw, axis=1).mean() < 0.1
