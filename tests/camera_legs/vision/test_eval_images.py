"""`eval legs --images` end to end on the bus photograph (from `make test-assets`, written
to a temporary folder, never committed).  Its ground truth is generated here: the full
model's own landmarks of the man on the left, moved into another camera frame, so the
full model must score (nearly) zero, and a ground truth with a bent knee must not."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from virtooair import cli
from virtooair.core import quat
from virtooair.evaluation import joint_orders as jo
from virtooair.evaluation import legs_images as li
from virtooair.evaluation import pose_npz

ORDER = ("pelvis", *jo.REQUIRED, "l_heel", "r_heel", "l_toe", "r_toe")


@pytest.fixture(scope="module")
def folder(tmp_path_factory, bus_photo, blazepose):
    """DIR with bus.png, gt.npz (the full model's landmarks in a camera turned 25°, plus
    a copy whose left knee is pushed 15 cm forward), order.json and a broken second file."""
    d = tmp_path_factory.mktemp("images")
    cv2.imwrite(str(d / "bus.png"), bus_photo)                   # lossless: the model sees the same pixels
    det = max(blazepose.detect(bus_photo), key=lambda x: x.score)
    res = blazepose.landmarks(bus_photo, blazepose.roi_from_detection(det))
    pts = li.landmark_points(res.world)
    pts["pelvis"] = 0.5 * (pts["l_hip"] + pts["r_hip"])
    r = quat.to_matrix(quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.deg2rad(25.0)))
    s = np.ones((2, len(ORDER), 4))
    for j, name in enumerate(ORDER):
        s[:, j, :3] = r @ pts[name] + np.array([0.3, -0.2, 4.5])
    s[1, ORDER.index("l_knee"), 2] -= 0.15                       # towards the camera
    np.savez(d / "gt.npz", imgname=np.array(["bus.png", "bus.png"]), S=s,
             center=np.repeat(det.keypoints[0][None], 2, axis=0))
    np.savez(d / "more.npz", imgname=np.array(["gone.png"]), S=s[:1])
    np.savez(d / "wrong.npz", imgname=np.array(["bus.png"]), S=s[:, :5])
    (d / "order.json").write_text(json.dumps({"joints": list(ORDER)}))
    return d


def test_the_camera_path_scores_its_own_landmarks_near_zero(folder, blazepose):
    gt = pose_npz.read_dir(folder, ORDER)
    res = li.evaluate(gt, {"full": li.ImageLegs(blazepose)})
    m = res["models"]["full"]
    assert m["images"] == 2 and m["detected"] == 2               # gt.npz twice; more.npz's image is gone
    exact = li.ModelScores()
    bent = li.ModelScores()
    est = li.ImageLegs(blazepose)(cv2.imread(str(folder / "bus.png")), gt.samples[0].center)
    assert est is not None
    li.score(est, gt.samples[0].joints, exact)
    li.score(est, gt.samples[1].joints, bent)
    for seg in li.SEGMENTS:
        assert len(exact.angles[seg]) == 2 and max(exact.angles[seg]) < 0.5, seg
    assert exact.pa_landmarks_mm[0] < 1.0 and exact.pa_solver_mm[0] < 80.0
    assert max(bent.angles["thigh"]) > 10.0 and max(bent.angles["shin"]) > 10.0
    assert bent.pa_landmarks_mm[0] > 10.0
    assert any("more.npz[0]: key 'imgname' -> gone.png: no such file" in p for p in res["problems"])
    assert any(p.startswith("wrong.npz: key 'S' has 5 joints") for p in res["problems"])


def test_cli_writes_the_report_and_names_bad_input(folder, tmp_path, capsys):
    rc = cli.main(["eval", "legs", "--images", str(folder), "--joints", str(folder / "order.json"),
                   "--models", "full", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0, out
    rep = json.loads((tmp_path / li.OUT_FILE).read_text())
    assert rep["models"]["full"]["detection_rate"] == 1.0 and rep["samples"] == 3
    assert rep["models"]["full"]["angle_deg"]["foot"]["n"] == 4
    assert "problem: wrong.npz: key 'S'" in out and "gone.png: no such file" in out
    assert cli.main(["eval", "legs", "--images", str(folder), "--joints", "coco", "--out", str(tmp_path)]) == 2
    assert "unknown joint order 'coco'" in capsys.readouterr().out


def test_models_option_takes_int8_names_and_refuses_others():
    import argparse

    from virtooair.evaluation.legs_images import _models_list
    assert _models_list("full,heavy_int8") == ("full", "heavy_int8")
    with pytest.raises(argparse.ArgumentTypeError, match="huge"):
        _models_list("full,huge")
