"""The real `virtooair eval ik` and `virtooair eval legs` commands on small generated BVH files
(tests/mocap/bvh_gen.py: known SMPL poses), checking numbers known by construction:

* eval ik, root table, "head-rotation heuristic" row: the heuristic turns spine3 like the
  head with a straight neck.  In a take whose only motion is a neck nod of 30 deg (head
  straight on the neck), its rotation error is exactly the nod, 30 deg, and its position
  error the chord the neck's offset n sweeps: 2 |n_perp| sin(15 deg) (n_perp: n without its
  component along the nod's axis).
  Table 1: the virtual controllers are the true wrists, so the analytic Limb row and every
  "+ CCD" row put both wrists on them (0 mm, within CCD's tolerance).
* eval legs: a person standing still on a floor that glides at 5 cm/s has both feet
  planted in every frame (under the 10 cm/s plant speed) moving at 5 cm/s, so every
  system row's ground-truth foot skating is 5.0 cm/s; the "fused" variant poses the legs under
  the true pelvis at the true root, so its hip error is exactly 0.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from virtooair import cli
from virtooair.core import quat, smpl
from virtooair.ik import ccd

from mocap import bvh_gen

ROOT = Path(__file__).resolve().parents[2]
J = smpl.J
NOD_DEG = 30.0


def _arms_down(frames: int) -> np.ndarray:
    """Local rotations (T, 24, 4): arms hanging (not a T-pose, so no frame is taken for a
    calibration pose and dropped), everything else straight."""
    local = np.repeat(quat.identity((1, 24)), frames, 0)
    local[:, J["left_shoulder"]] = quat.from_axis_angle(np.array([0.0, 0, 1]), np.deg2rad(-70.0))
    local[:, J["right_shoulder"]] = quat.from_axis_angle(np.array([0.0, 0, 1]), np.deg2rad(70.0))
    return local


def test_eval_ik_head_heuristic_row_on_a_nod(tmp_path):
    frames = 10
    local = _arms_down(frames)
    local[:, J["neck"]] = quat.from_axis_angle(np.array([1.0, 0, 0]), np.deg2rad(NOD_DEG))
    root = np.repeat([[0.0, 0.95, 0.0]], frames, 0)
    (tmp_path / "mocap" / "me").mkdir(parents=True)
    bvh_gen.write(tmp_path / "mocap" / "me" / "nod.bvh", bvh_gen.Layout(units=100.0, fps=30.0), root, local)
    out = tmp_path / "out"
    rc = cli.main(["eval", "ik", "--data", str(tmp_path / "mocap"), "--out", str(out), "--cache", str(tmp_path / "c"),
                   "--model", str(ROOT / "models" / "ik_upper.onnx"),
                   "--paper-model", str(ROOT / "models" / "ik_upper_paper.onnx"), "--scaled", "0"])
    assert rc == 0
    res = json.loads((out / "eval_ik.json").read_text())
    assert res["frames"] == frames and res["motions"] == 1
    heur = next(r for r in res["root"] if r["method"] == "head-rotation heuristic")
    n = smpl.DEFAULT_OFFSETS[J["neck"]]
    chord_mm = 2 * np.hypot(n[1], n[2]) * np.sin(np.deg2rad(NOD_DEG / 2)) * 1000
    # BVH text keeps 6 decimals: the import is exact to ~0.01 deg / ~0.01 mm
    assert heur["spine3_mpjre_deg"] == pytest.approx(NOD_DEG, abs=0.02)
    assert heur["spine3_pos_mm"] == pytest.approx(chord_mm, abs=0.05)
    assert chord_mm > 50.0               # spine3 -> neck is ~21 cm: the case is not degenerate
    # Table 1: the virtual controllers sit on the true wrists, and hanging arms are in reach, so
    # the analytic solver puts both wrists exactly on them and every "+ CCD" row to within CCD's
    # tolerance.
    rows = {r["method"]: r for r in res["table1"]}
    for side in ("left_wrist", "right_wrist"):
        assert rows["Limb (analytic two-bone)"]["per_joint_mpjpe_mm"][side] < 1e-3
        for name, r in rows.items():
            if name.endswith("+ CCD"):
                assert r["per_joint_mpjpe_mm"][side] <= ccd.DEFAULT_TOL * 1000, (name, side)


def test_eval_legs_ground_truth_skating_of_a_glide(tmp_path):
    fps, seconds, speed = 90.0, 3.0, 0.05
    frames = int(fps * seconds)
    local = _arms_down(frames)
    root = np.array([0.0, 0.95, 0.0]) + np.arange(frames)[:, None] / fps * [speed, 0.0, 0.0]
    (tmp_path / "mocap" / "me").mkdir(parents=True)
    bvh_gen.write(tmp_path / "mocap" / "me" / "glide.bvh", bvh_gen.Layout(units=100.0, fps=fps), root, local)
    out = tmp_path / "out"
    rc = cli.main(["eval", "legs", "--data", str(tmp_path / "mocap"), "--out", str(out), "--model", "",
                   "--views", "none", "--noise", "none"])
    assert rc == 0
    res = json.loads((out / "eval_legs.json").read_text())
    assert res["motions"] == 1 and res["frames"] == frames // 3          # the camera sees every 3rd frame
    assert set(res["systems"]) == {"stage", "stance"}
    for name, row in res["systems"].items():
        assert row["skate_gt_cm_s"] == pytest.approx(100 * speed, abs=0.011), name   # rounded to 2 dp
    # "fused" poses the solved legs under the true pelvis at the true root: the hips, children of
    # the pelvis, are exact whatever the solver does
    hip = res["joints"]["hip"]
    assert hip["pos_fused_mm"] == {"mean": 0.0, "median": 0.0, "p95": 0.0}
    # --noise none is the solver's self-check (exact landmarks): every joint within 1 mm, 0.1 deg
    for kind, j in res["joints"].items():
        assert j["pos_camera_mm"]["mean"] <= 1.0 and j["pos_fused_mm"]["mean"] <= 1.0, kind
        assert j["rot_deg"]["mean"] <= 0.1, kind
