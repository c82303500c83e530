"""`eval legs --images`: the ground-truth reader, joint orders, metrics and scoring, on
fixtures generated here (no pose model runs in this file; tests/camera_legs/vision/
test_eval_images.py runs the real camera path on a photograph)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from virtooair.core import quat
from virtooair.evaluation import joint_orders as jo
from virtooair.evaluation import legs_images as li
from virtooair.evaluation import pose_metrics as pm
from virtooair.evaluation import pose_npz
from virtooair.camera_legs import solver
from virtooair.camera_legs import synthetic as syn


def _rot(axis, deg):
    return quat.to_matrix(quat.from_axis_angle(np.asarray(axis, float), np.deg2rad(deg)))


# ---------------------------------------------------------------- metrics
def test_rotation_fit_recovers_a_rotation_and_never_reflects():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(4, 3))
    src -= src.mean(0)
    r = _rot([0.3, 1.0, -0.2], 70.0)
    assert np.allclose(pm.fit_rotation(src, src @ r.T), r, atol=1e-9)
    mirrored = src * np.array([-1.0, 1.0, 1.0])
    assert np.isclose(np.linalg.det(pm.fit_rotation(src, mirrored)), 1.0)


def test_angle_and_pa_mpjpe():
    assert pm.angle_deg(np.array([0, 1.0, 0]), np.array([1.0, 1.0, 0])) == pytest.approx(45.0)
    assert np.isnan(pm.angle_deg(np.zeros(3), np.ones(3)))
    rng = np.random.default_rng(1)
    gt = rng.normal(size=(6, 3))
    moved = 1.7 * gt @ _rot([1.0, 0, 0], 40.0).T + np.array([3.0, -1.0, 2.0])
    assert pm.pa_mpjpe(moved, gt) < 1e-9                          # a similarity transform costs nothing
    bent = gt.copy()
    bent[0] += np.array([0.3, 0.0, 0.0])
    assert 0.0 < pm.pa_mpjpe(bent, gt) < 0.3                      # one displaced joint does


# ---------------------------------------------------------------- joint orders
def test_joint_orders(tmp_path):
    assert jo.resolve("h36m")[1] == "r_hip" and jo.resolve("mpi_inf_3dhp")[14] == "root"
    names = [*jo.REQUIRED, "l_toe", "r_toe"]
    (tmp_path / "a.json").write_text(json.dumps(names))
    (tmp_path / "b.json").write_text(json.dumps({"joints": names}))
    assert jo.resolve(str(tmp_path / "a.json")) == jo.resolve(str(tmp_path / "b.json")) == tuple(names)
    (tmp_path / "c.json").write_text(json.dumps(["l_hip", "l_hip"]))
    with pytest.raises(jo.JointOrderError, match="c.json: joint names repeated: l_hip"):
        jo.resolve(str(tmp_path / "c.json"))
    (tmp_path / "d.json").write_text(json.dumps(["l_hip", "r_hip"]))
    with pytest.raises(jo.JointOrderError, match="d.json: the joint order lacks l_knee"):
        jo.resolve(str(tmp_path / "d.json"))
    with pytest.raises(jo.JointOrderError, match="unknown joint order 'coco'"):
        jo.resolve("coco")
    with pytest.raises(jo.JointOrderError, match="missing.json: cannot read"):
        jo.resolve(str(tmp_path / "missing.json"))


# ---------------------------------------------------------------- reader
def _S(n, j=17, z=4.0):
    rng = np.random.default_rng(n)
    s = np.ones((n, j, 4))
    s[..., :3] = rng.normal(0.0, 0.3, (n, j, 3)) + np.array([0.0, 0.0, z])
    return s


def test_reader_reads_good_files_and_names_file_and_key_of_bad_ones(tmp_path):
    s = _S(2)
    s[1, 3, 3] = 0.0                                              # r_ankle of image 1 not annotated
    np.savez(tmp_path / "a_good.npz", imgname=np.array(["x/0.jpg", "x/1.jpg"]), S=s)
    np.savez(tmp_path / "b_noS.npz", imgname=np.array(["0.jpg"]))
    np.savez(tmp_path / "c_shape.npz", imgname=np.array(["0.jpg"]), S=np.zeros((1, 17)))
    np.savez(tmp_path / "d_joints.npz", imgname=np.array(["0.jpg"]), S=_S(1, j=24))
    np.savez(tmp_path / "e_count.npz", imgname=np.array(["0.jpg", "1.jpg"]), S=_S(1))
    np.savez(tmp_path / "f_mm.npz", imgname=np.array(["0.jpg"]), S=_S(1) * np.array([1000, 1000, 1000, 1]))
    np.savez(tmp_path / "g_order.npz", imgname=np.array(["0.jpg"]), S=_S(1), joints=np.array("coco"))
    np.savez(tmp_path / "h_pickle.npz", imgname=np.array(["0.jpg", None], dtype=object), S=_S(2))
    (tmp_path / "i_corrupt.npz").write_bytes(b"not a zip file")
    np.savez(tmp_path / "k_center.npz", imgname=np.array(["0.jpg"]), S=_S(1), center=np.array([["a", "b"]]))
    np.savez(tmp_path / "l_bytes_order.npz", imgname=np.array([b"0.jpg"]), S=_S(1, j=len(jo.REQUIRED)),
             joints=np.array([n.encode() for n in jo.REQUIRED]))
    np.savez(tmp_path / "j_own_order.npz", imgname=np.array(["0.jpg"]), S=_S(1), joints=np.array("mpi_inf_3dhp"))
    gt = pose_npz.read_dir(tmp_path, jo.H36M)
    assert gt.files == 12
    assert [x.source for x in gt.samples] == ["a_good.npz[0]", "a_good.npz[1]", "j_own_order.npz[0]",
                                              "l_bytes_order.npz[0]"]
    assert sorted(gt.samples[3].joints) == sorted(jo.REQUIRED) and gt.samples[3].image == tmp_path / "0.jpg"
    first, second = gt.samples[0], gt.samples[1]
    assert first.image == tmp_path / "x/0.jpg" and len(first.joints) == 17 and first.center is None
    assert "r_ankle" not in second.joints and np.allclose(second.joints["l_hip"], s[1, 4, :3])
    assert np.allclose(gt.samples[2].joints["r_hip"], _S(1)[0, 8, :3])    # MPI-INF-3DHP: r_hip is row 8
    expected = {"b_noS.npz: key 'S' missing", "c_shape.npz: key 'S' has shape (1, 17)",
                "d_joints.npz: key 'S' has 24 joints, the joint order has 17",
                "e_count.npz: key 'imgname' has 2 entries, key 'S' 1", "f_mm.npz: key 'S' looks like millimetres",
                "g_order.npz: key 'joints': unknown joint order 'coco'", "h_pickle.npz: a key holds Python objects",
                "i_corrupt.npz: not a readable .npz", "k_center.npz: key 'center' has shape (1, 2) (<U1)"}
    assert len(gt.problems) == len(expected)
    for want in expected:
        assert any(p.startswith(want) for p in gt.problems), (want, gt.problems)


def test_empty_folder_is_a_problem(tmp_path):
    gt = pose_npz.read_dir(tmp_path, jo.H36M)
    assert gt.samples == [] and gt.problems == [f"{tmp_path}: no .npz files"]


# ---------------------------------------------------------------- posing and scoring
def _pose_landmarks(seed=0):
    """Exact BlazePose-like world landmarks of a random SMPL leg pose seen by a camera."""
    rng = np.random.default_rng(seed)
    local = syn.random_leg_pose(rng, 1)
    pts, _, _ = syn.body_points(np.array([0.0, 0.95, 0.0]), local)
    cam = syn.look_at(np.array([0.5, 1.4, 3.0]), np.array([0.0, 0.9, 0.0]))
    return syn.observe(pts, cam, rng, noise=None)


def _gt_from(world, r=None):
    """Ground-truth joints (names of joint_orders) of landmarks, in another camera frame."""
    r = np.eye(3) if r is None else r
    pts = li.landmark_points(world)
    return {k: r @ v + np.array([0.2, -0.1, 4.0]) for k, v in pts.items()}


def test_solved_legs_posed_on_smpl_match_exact_landmarks():
    world, vis = _pose_landmarks()
    sol = solver.solve(world[0], vis[0])
    legs = li.posed_legs(sol)
    pts = li.landmark_points(world[0])
    for s in "lr":
        for j in ("hip", "knee", "ankle"):                        # SMPL proportions are the landmarks' own
            assert np.linalg.norm(legs[f"{s}_{j}"] - pts[f"{s}_{j}"]) < 1e-3, (s, j)
        # The sole's direction is solved, its roll is not (camera_legs.solver): compare directions.
        assert pm.angle_deg(legs[f"{s}_toe"] - legs[f"{s}_heel"], pts[f"{s}_toe"] - pts[f"{s}_heel"]) < 0.5


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_score_is_zero_for_the_truth_in_any_camera_frame(seed):
    world, vis = _pose_landmarks(seed)
    sol = solver.solve(world[0], vis[0])
    est = li.Estimate(li.posed_legs(sol), li.landmark_points(world[0]), 5.0)
    acc = li.ModelScores()
    li.score(est, _gt_from(world[0], _rot([0.2, 1.0, 0.1], 35.0 * (seed + 1))), acc)
    assert acc.no_fit == 0
    for s in li.SEGMENTS:
        assert len(acc.angles[s]) == 2 and max(acc.angles[s]) < 0.2, s
    assert acc.pa_solver_mm[0] < 1.0 and acc.pa_landmarks_mm[0] < 1e-6


def test_score_measures_a_bent_shin_and_needs_hips_and_shoulders():
    world, _ = _pose_landmarks(3)
    pts = li.landmark_points(world[0])
    est = li.Estimate(dict(pts), pts, 5.0)
    gt = _gt_from(world[0])
    shin = gt["l_ankle"] - gt["l_knee"]
    axis = np.cross(shin, [1.0, 0.0, 0.0])
    moved = _rot(axis / np.linalg.norm(axis), 20.0) @ shin
    gt["l_ankle"] = gt["l_knee"] + moved
    gt["l_toe"] = gt["l_toe"] + moved - shin
    gt["l_heel"] = gt["l_heel"] + moved - shin
    acc = li.ModelScores()
    li.score(est, gt, acc)
    assert max(acc.angles["shin"]) == pytest.approx(20.0, abs=0.5)
    assert max(acc.angles["thigh"]) < 0.5 and acc.pa_landmarks_mm[0] > 10.0
    no_shoulders = {k: v for k, v in gt.items() if k != "r_shoulder"}
    li.score(est, no_shoulders, acc)
    assert acc.no_fit == 1


def test_evaluate_reports_missing_and_unreadable_images_and_scores_the_rest(tmp_path):
    world, _ = _pose_landmarks(4)
    pts = li.landmark_points(world[0])
    gt_joints = _gt_from(world[0])
    (tmp_path / "ok.png").write_bytes(b"image")
    (tmp_path / "broken.png").write_bytes(b"garbage")
    (tmp_path / "nobody.png").write_bytes(b"image")
    gt = pose_npz.GroundTruth([pose_npz.Sample("a.npz[0]", tmp_path / "ok.png", gt_joints),
                               pose_npz.Sample("a.npz[1]", tmp_path / "missing.png", gt_joints),
                               pose_npz.Sample("a.npz[2]", tmp_path / "broken.png", gt_joints),
                               pose_npz.Sample("a.npz[3]", tmp_path / "nobody.png", gt_joints)],
                              ["b.npz: key 'S' missing"], files=2)
    frames = {"ok.png": np.zeros((64, 64, 3), np.uint8), "nobody.png": np.ones((64, 64, 3), np.uint8)}

    def model(image, center):
        return li.Estimate(dict(pts), pts, 3.0) if image.max() == 0 else None
    res = li.evaluate(gt, {"fake": model}, read=lambda p: frames.get(p.name))
    m = res["models"]["fake"]
    assert m["images"] == 2 and m["detected"] == 1 and m["detection_rate"] == 0.5
    assert m["angle_deg"]["thigh"]["n"] == 2 and m["angle_deg"]["thigh"]["mean"] < 1e-6
    assert m["ms_per_image"]["p50"] == 3.0
    assert res["problems"][0] == "b.npz: key 'S' missing"
    assert any(p.startswith("a.npz[1]: key 'imgname' -> missing.png: no such file") for p in res["problems"])
    assert any(p == "a.npz[2]: key 'imgname' -> broken.png: not a readable colour image" for p in res["problems"])
    table = li.format_table(res)
    assert "fake" in table and "50.0 %" in table and "problem: a.npz[1]" in table
