"""`virtooair eval body` end to end: the real CLI on a small generated BVH folder (with
unreadable files beside it), its table and JSON; bad models and empty folders."""
from __future__ import annotations

import json

import numpy as np
import pytest

from virtooair import cli, exit_codes
from virtooair.core import quat
from virtooair.core.smpl import J
from virtooair.evaluation import body as B

from mocap import bvh_gen


def _walk(n: int, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """A procedural walk forward after standing 1 s: hips swing, knees bend in the swing
    phase, arms swing."""
    t = np.arange(n) / fps
    local = quat.identity((n, 24))
    ph = 2 * np.pi * 0.9 * np.clip(t - 1.0, 0.0, None)
    for side, sgn in (("left", 1.0), ("right", -1.0)):
        local[:, J[f"{side}_hip"]] = quat.from_axis_angle([1.0, 0, 0], -0.45 * sgn * np.sin(ph))
        local[:, J[f"{side}_knee"]] = quat.from_axis_angle([1.0, 0, 0], 0.6 * np.clip(sgn * np.sin(ph + 1.2), 0, None))
        local[:, J[f"{side}_shoulder"]] = quat.from_axis_angle([0, 0, 1.0], sgn * -1.2)
        local[:, J[f"{side}_elbow"]] = quat.from_axis_angle([0, 1.0, 0], sgn * 0.3 * (1 + np.sin(ph)))
    root = np.stack((0.02 * np.sin(ph), 0.93 + 0.02 * np.sin(2 * ph), 0.9 * np.clip(t - 1.0, 0.0, None)), axis=-1)
    return root, local


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("mocap")
    (d / "actor").mkdir()
    root, local = _walk(240, 60.0)                  # 4 s at 60 fps
    bvh_gen.write(d / "actor" / "walk_forward.bvh", bvh_gen.Layout(fps=60.0), root, local)
    (d / "actor" / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    (d / "actor" / "latin1.bvh").write_bytes(b"\xff\xfe\x00garbage\n")
    return d


@pytest.fixture(scope="module")
def run(folder, tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli.main(["eval", "body", "--data", str(folder), "--out", str(out), "--seed", "0"])
    return rc, buf.getvalue(), out


def test_the_cli_prints_the_table_and_writes_json_and_markdown(run):
    rc, text, out = run
    assert rc == 0, text
    res = json.loads((out / "eval_body.json").read_text())
    assert list(res["rows"]) == list(B.ROWS)
    assert res["motions"] == 1 and res["frames"] == 359          # 239 / 60 s at the 90 Hz fusion rate
    assert len(res["joints"]) == 22 and "left_hand" not in res["joints"]
    for name in B.ROWS:
        assert f"| {name} |" in text
    assert "AvatarPoser (AMASS, published)" in text
    assert (out / "eval_body.md").read_text() == B.markdown(res)
    assert res["motion_types"] == {"walk": 1}                     # from the file name (no CMU index)


def test_unreadable_files_are_named_and_skipped(run):
    _, text, out = run
    res = json.loads((out / "eval_body.json").read_text())
    skipped = {f.rsplit("/", 1)[-1] for f, _ in res["skipped_files"]}
    assert skipped == {"broken.bvh", "latin1.bvh"}
    assert "skipped" in text and "broken.bvh" in text and "latin1.bvh" in text


def test_the_published_body_keeps_head_and_hands_on_the_devices_and_trackers_help(run):
    """What the pipeline guarantees, whatever the models: the learned upper body + CCD puts
    head and wrists on the headset and controllers (devices and camera rows); foot and hip
    trackers place the feet and the pelvis better than the devices alone."""
    res = json.loads(run[2].joinpath("eval_body.json").read_text())
    rows = res["rows"]
    for name in ("devices only", "+ 1 camera", "+ 2 cameras"):
        assert rows[name]["head_mm"] < 5.0 and rows[name]["hands_mm"] < 10.0, name
    feet = rows["+ hip and foot trackers"]
    assert feet["feet_mm"] < 0.5 * rows["devices only"]["feet_mm"]
    assert feet["root_mm"] < 30.0 and rows["+ hip tracker"]["root_mm"] < 30.0
    for r in rows.values():
        assert r["frames"] == res["frames"] and 0 < r["mpjpe_mm"] < 1000 and 0 <= r["mpjre_deg"] <= 180
        assert r["jitter_ratio"] > 0 and r["skate_cm_s"] is not None


def test_rows_and_seconds_options(folder, tmp_path, capsys):
    rc = cli.main(["eval", "body", "--data", str(folder), "--out", str(tmp_path), "--rows", "feet,devices",
                   "--seconds", "1"])
    assert rc == 0
    res = json.loads((tmp_path / "eval_body.json").read_text())
    assert list(res["rows"]) == ["devices only", "+ hip and foot trackers"] and res["frames"] == 90


def test_a_refused_lower_body_model(folder, tmp_path, capsys):
    bad = tmp_path / "not_a_model.onnx"
    bad.write_bytes(b"nope")
    rc = cli.main(["eval", "body", "--data", str(folder), "--out", str(tmp_path), "--lower-model", str(bad)])
    assert rc == exit_codes.CONFIG
    assert "not_a_model.onnx" in capsys.readouterr().out


def test_a_folder_without_usable_motions_fails_with_a_message(tmp_path, capsys):
    (tmp_path / "x.bvh").write_text("not a bvh\n")
    rc = cli.main(["eval", "body", "--data", str(tmp_path), "--out", str(tmp_path / "o")])
    assert rc == exit_codes.FAIL
    text = capsys.readouterr().out
    assert "no usable test motions" in text and "x.bvh" in text


def test_a_missing_folder_and_unknown_rows_are_refused(tmp_path, capsys):
    assert cli.main(["eval", "body", "--data", str(tmp_path / "nope")]) == exit_codes.CONFIG
    assert "does not exist" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        cli.main(["eval", "body", "--rows", "devices,legs"])


def test_a_split_file_picks_the_test_motions_of_any_folder(tmp_path):
    """As `eval ik --split`: only the motions the split file's test patterns match."""
    d = tmp_path / "data"
    for name, seed in (("actor1/stand_a.bvh", 1), ("actor2/stand_b.bvh", 2)):
        (d / name).parent.mkdir(parents=True, exist_ok=True)
        root, local = bvh_gen.random_pose(40, seed)
        bvh_gen.write(d / name, bvh_gen.Layout(fps=30.0), root, local)
    split = tmp_path / "split.toml"
    split.write_text('test = ["actor2/*"]\ntrain = ["*"]\n')
    out = tmp_path / "out"
    rc = cli.main(["eval", "body", "--data", str(d), "--split", str(split), "--out", str(out), "--rows", "devices"])
    assert rc == 0
    res = json.loads((out / "eval_body.json").read_text())
    assert res["motions"] == 1 and res["split"] == str(split) and res["subjects"] is None
