"""BlazePose ONNX on real and degenerate inputs.

The photograph (bus.jpg, put in .cache/test-assets by `make test-assets`) shows, among others, a man in a beige
coat at the left (roughly x 50-250, y 390-910 at 810 x 1080) with both legs and feet
visible; the boxes below were read off the image by hand with generous margins."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from virtooair.camera_legs import solver
from virtooair.camera_legs.vision.blazepose import LANDMARK_MODELS, BlazePose, L, landmark_file
from virtooair.camera_legs.vision.roi import RotatedRect
from virtooair.camera_legs.vision.roi_tracker import RoiTracker, TrackState

PERSON = (30, 330, 270, 920)           # x0, y0, x1, y1 of the man on the left
LEGS = {"hip": (610, 700), "knee": (700, 800), "ankle": (820, 900)}   # y ranges of the joints
LEG_NAMES = [f"{s}_{j}" for s in ("left", "right") for j in ("hip", "knee", "ankle", "heel", "foot_index")]


def _inside(p, box):
    return box[0] <= p[0] <= box[2] and box[1] <= p[1] <= box[3]


def test_leg_landmarks_fall_on_the_legs(bus_photo, blazepose):
    dets = blazepose.detect(bus_photo)
    assert dets, "no person detected in the photograph"
    det = max(dets, key=lambda d: d.score)
    assert det.score > 0.8 and _inside(det.keypoints[0], PERSON)
    res = blazepose.landmarks(bus_photo, blazepose.roi_from_detection(det))
    assert res.present and res.pose_score > 0.9
    for name in LEG_NAMES:
        assert _inside(res.image_px[L[name]], PERSON), name
        assert res.visibility[L[name]] > 0.5, name
    for joint, (y0, y1) in LEGS.items():
        for side in ("left", "right"):
            y = res.image_px[L[f"{side}_{joint}"], 1]
            assert y0 <= y <= y1, (side, joint, y)
    # He faces the camera: his left leg is on the image's right.
    assert res.image_px[L["left_ankle"], 0] > res.image_px[L["right_ankle"], 0]
    # World landmarks: metric, hip-centred, legs below the hips with adult proportions.
    w = res.world
    assert np.linalg.norm(0.5 * (w[L["left_hip"]] + w[L["right_hip"]])) < 0.02
    for side in ("left", "right"):
        thigh = np.linalg.norm(w[L[f"{side}_knee"]] - w[L[f"{side}_hip"]])
        shin = np.linalg.norm(w[L[f"{side}_ankle"]] - w[L[f"{side}_knee"]])
        assert 0.3 < thigh < 0.55 and 0.3 < shin < 0.55
        assert w[L[f"{side}_ankle"], 1] > w[L[f"{side}_knee"], 1] > w[L[f"{side}_hip"], 1]
    # The solver turns it into a confident standing pose: knees nearly straight.
    sol = solver.solve(res.world, res.visibility)
    assert np.all(sol.confidence > 0.5)
    assert np.all(np.rad2deg(sol.knee_bend) < 35)


@pytest.mark.parametrize("model", [m for m in LANDMARK_MODELS if m != "full"])
def test_lite_and_heavy_put_the_legs_where_full_does(bus_photo, blazepose, model):
    """Same inputs, outputs and post-processing for every shipped model (legs.model): the
    man's leg landmarks land within a few pixels of full's."""
    other = BlazePose(intra_op_threads=2, model=model)
    assert other.model == model
    roi = blazepose.roi_from_detection(max(blazepose.detect(bus_photo), key=lambda d: d.score))
    ref, res = blazepose.landmarks(bus_photo, roi), other.landmarks(bus_photo, roi)
    assert res.present and res.pose_score > 0.9
    ids = [L[n] for n in LEG_NAMES]
    for i in ids:
        assert _inside(res.image_px[i], PERSON), LEG_NAMES[ids.index(i)]
    d = np.linalg.norm(res.image_px[ids, :2] - ref.image_px[ids, :2], axis=-1)
    assert np.median(d) < 20.0, d
    # His coat hides the knees: a model may doubt them, not the legs as a whole.
    assert np.median(res.visibility[ids]) > 0.7
    assert np.min(res.visibility[[L["left_hip"], L["right_hip"], L["left_ankle"], L["right_ankle"]]]) > 0.5
    assert np.all(np.rad2deg(solver.solve(res.world, res.visibility).knee_bend) < 35)


def test_unknown_model_is_refused():
    assert landmark_file("heavy") == "pose_landmark_heavy.onnx"
    with pytest.raises(ValueError, match="unknown pose model 'huge'"):
        BlazePose(model="huge")


def test_tracking_from_previous_landmarks(bus_photo, blazepose):
    t = RoiTracker(blazepose)
    first = t.step(bus_photo)
    assert first.state is TrackState.DETECTED and first.detector_ran
    second = t.step(bus_photo)
    assert second.state is TrackState.TRACKING and not second.detector_ran
    d = np.linalg.norm(second.pose.image_px[23:, :2] - first.pose.image_px[23:, :2], axis=-1)
    assert np.median(d) < 15.0


def test_mirrored_photo_swaps_left_and_right(bus_photo, blazepose):
    flipped = np.ascontiguousarray(bus_photo[:, ::-1])
    a = blazepose.landmarks(bus_photo, blazepose.roi_from_detection(blazepose.detect(bus_photo)[0]))
    dets = blazepose.detect(flipped)
    b = blazepose.landmarks(flipped, blazepose.roi_from_detection(dets[0]))
    for joint in ("knee", "ankle"):
        xa = a.image_px[L[f"left_{joint}"], 0]
        xb = bus_photo.shape[1] - b.image_px[L[f"right_{joint}"], 0]
        assert abs(xa - xb) < 25, joint


def test_black_and_overexposed_frames_find_nobody(blazepose):
    t = RoiTracker(blazepose)
    for value in (0, 255):
        frame = np.full((480, 640, 3), value, np.uint8)
        assert blazepose.detect(frame) == []
        res = blazepose.landmarks(frame, RotatedRect(320, 240, 400, 400))
        assert not res.present and np.all(np.isfinite(res.world))
        assert t.step(frame).state in (TrackState.NO_PERSON, TrackState.LOST)


def test_partial_body_has_low_leg_visibility(bus_photo, blazepose):
    upper = np.ascontiguousarray(bus_photo[330:640, 0:330])       # the man cut at the hips
    canvas = np.zeros((480, 640, 3), np.uint8)
    canvas[0:310, 150:480] = upper
    dets = blazepose.detect(canvas)
    roi = blazepose.roi_from_detection(dets[0]) if dets else RotatedRect(315, 240, 480, 480)
    res = blazepose.landmarks(canvas, roi)
    assert res.present                                            # the upper body is there
    assert np.min(res.visibility[[L["left_hip"], L["right_hip"]]]) > 0.8
    sol = solver.solve(res.world, res.visibility)
    ank = [solver.LEG_JOINTS.index(j) for j in (7, 8)]            # SMPL left/right ankle
    assert np.all(sol.confidence[ank] < 0.5)
    assert np.max(res.visibility[[L["left_ankle"], L["right_ankle"]]]) < 0.5


# Where models/convert_blazepose.py --test-assets (make test-assets) puts each source .tflite:
# the npm package @mediapipe/pose's, byte-identical for "full" to the mediapipe wheel's.
def _tflite(model: str) -> Path:
    from camera_legs.vision.conftest import fetched
    return fetched(f"package/pose_landmark_{model}.tflite")


@pytest.mark.parametrize("model", LANDMARK_MODELS)
def test_onnx_matches_tflite_on_real_photographs(bus_photo, basketball_photos, blazepose, model):
    """Our ONNX port against the reference TFLite interpreter (ai-edge-litert, XNNPACK off as
    in the conversion's verification) on person crops of three real photographs: the bus
    photo's detections and both people of basketball2 (one of them cut by the frame)."""
    from ai_edge_litert.interpreter import Interpreter, OpResolverType
    if model != "full":
        blazepose = BlazePose(intra_op_threads=2, model=model)
    it = Interpreter(model_path=str(_tflite(model)),
                     experimental_op_resolver_type=OpResolverType.BUILTIN_WITHOUT_DEFAULT_DELEGATES)
    it.allocate_tensors()
    crops = []
    for img in (bus_photo, basketball_photos[1]):
        dets = blazepose.detect(img)
        assert dets, "no person detected"
        crops += [blazepose.landmark_input(img, blazepose.roi_from_detection(d))[0] for d in dets[:2]]
    assert len(crops) >= 3
    names = [o.name for o in blazepose.landmarker.get_outputs()]
    for x in crops:
        it.set_tensor(it.get_input_details()[0]["index"], x)
        it.invoke()
        ref = {d["name"]: it.get_tensor(d["index"]) for d in it.get_output_details()}
        got = dict(zip(names, blazepose.landmarker.run(None, {"input_1": x}), strict=True))
        assert set(ref) - set(got) == {"Identity_2"}    # the shipped files drop the segmentation only
        assert np.max(np.abs(ref["Identity"] - got["Identity"])) < 0.01            # landmarks, crop px
        assert np.max(np.abs(ref["Identity_4"] - got["Identity_4"])) < 1e-4          # world landmarks, m
        assert np.max(np.abs(ref["Identity_1"] - got["Identity_1"])) < 1e-4          # pose flag
        assert np.max(np.abs(ref["Identity_3"] - got["Identity_3"])) < 5e-3          # heatmap logits


def test_basketball_player_stands_on_both_legs(basketball_photos, blazepose):
    """The committed photograph: the man at the left stands upright, feet at the bottom."""
    for img in basketball_photos:
        det = max(blazepose.detect(img), key=lambda d: d.score)
        assert det.score > 0.6 and det.keypoints[0][0] < 200
        res = blazepose.landmarks(img, blazepose.roi_from_detection(det))
        assert res.present and res.pose_score > 0.9
        px = res.image_px
        for side in ("left", "right"):
            assert px[L[f"{side}_hip"], 1] < px[L[f"{side}_knee"], 1] < px[L[f"{side}_ankle"], 1]
            assert 400 < px[L[f"{side}_ankle"], 1] < 480 and res.visibility[L[f"{side}_ankle"]] > 0.8
        sol = solver.solve(res.world, res.visibility)
        assert np.all(sol.confidence > 0.5) and np.all(np.rad2deg(sol.knee_bend) < 35)


def test_doctor_checks_the_chosen_landmark_model(tmp_path):
    from virtooair import config
    from virtooair import diagnostics as dg
    found = dg.check_models(config.from_dict({"camera": {"enabled": True}, "legs": {"model": "lite"}}))
    lite = [f for f in found if "pose_landmark_" in f.message]
    assert len(lite) == 1 and "pose_landmark_lite.onnx" in lite[0].message and lite[0].status == dg.OK
    found = dg.check_models(config.from_dict({"camera": {"enabled": True},
                                              "legs": {"model": "heavy", "model_dir": str(tmp_path)}}))
    heavy = [f for f in found if "pose_landmark_" in f.message]
    assert len(heavy) == 1 and "pose_landmark_heavy.onnx" in heavy[0].message
    assert heavy[0].status == dg.FAIL and heavy[0].required


def test_use_model_switches_the_landmarker_and_keeps_each_loaded(bus_photo):
    bp = BlazePose(model="full")
    det = max(bp.detect(bus_photo), key=lambda d: d.score)
    roi = bp.roi_from_detection(det)
    full = bp.landmarks(bus_photo, roi)
    bp.use_model("lite")
    lite_session = bp.landmarker
    lite = bp.landmarks(bus_photo, roi)
    assert bp.model == "lite" and lite.present
    assert not np.allclose(lite.world, full.world)                       # another network ran
    assert np.max(np.linalg.norm(lite.world - full.world, axis=1)[[L["left_ankle"], L["right_ankle"]]]) < 0.15
    bp.use_model("full")
    assert np.array_equal(bp.landmarks(bus_photo, roi).world, full.world)   # back to the same outputs
    bp.use_model("lite")
    assert bp.landmarker is lite_session                                  # loaded once


def test_use_model_missing_file_raises_and_keeps_the_current(tmp_path):
    import shutil

    from virtooair.camera_legs.vision.blazepose import DETECTOR_FILE, ModelMissingError
    from virtooair.model_files import models_dir
    for f in (DETECTOR_FILE, landmark_file("full")):
        shutil.copyfile(models_dir() / f, tmp_path / f)
    bp = BlazePose(tmp_path, model="full")
    with pytest.raises(ModelMissingError):
        bp.use_model("lite")
    assert bp.model == "full"


def _refine_reference(xy, heatmap, kernel=7, min_conf=0.5):
    """The calculator's loop, one landmark at a time (the implementation before it was vectorised)."""
    hh, hw, n = heatmap.shape
    out = xy.copy()
    off = (kernel - 1) // 2
    for i in range(min(n, xy.shape[0])):
        col, row = int(xy[i, 0] * hw), int(xy[i, 1] * hh)
        if not (0 <= col < hw and 0 <= row < hh):
            continue
        r0, r1 = max(0, row - off), min(hh, row + off + 1)
        c0, c1 = max(0, col - off), min(hw, col + off + 1)
        conf = 1 / (1 + np.exp(-np.clip(heatmap[r0:r1, c0:c1, i], -80, 80)))
        if conf.max() >= min_conf and conf.sum() > 0:
            rr, cc = np.mgrid[r0:r1, c0:c1]
            out[i, 0] = float((cc * conf).sum()) / hw / conf.sum()
            out[i, 1] = float((rr * conf).sum()) / hh / conf.sum()
    return out


def test_heatmap_refinement_matches_the_calculator_loop(bus_photo, blazepose):
    from virtooair.camera_legs.vision.blazepose import LANDMARK_OUTPUTS, refine_from_heatmap
    roi = blazepose.roi_from_detection(blazepose.detect(bus_photo)[0])
    x, _ = blazepose.landmark_input(bus_photo, roi)
    raw, _, heat, _ = blazepose.landmarker.run(LANDMARK_OUTPUTS, {"input_1": x})
    xy = raw.reshape(39, 5)[:, :2] / 256.0
    assert np.allclose(refine_from_heatmap(xy, heat[0]), _refine_reference(xy, heat[0]), atol=1e-6)
    rng = np.random.default_rng(4)
    for _ in range(20):   # landmarks at the borders and outside (negative: truncated toward 0), random maps
        pts = rng.uniform(-0.1, 1.1, (39, 2)).astype(np.float32)
        pts[:4] = [[0.0, 0.0], [0.999, 0.999], [-0.01, 0.5], [0.5, 1.0]]
        hm = rng.normal(0.0, 3.0, (64, 64, 39)).astype(np.float32)
        assert np.allclose(refine_from_heatmap(pts, hm), _refine_reference(pts, hm), atol=1e-6)
    assert np.array_equal(refine_from_heatmap(pts, np.full((64, 64, 39), -10.0, np.float32)), pts)  # no peak
