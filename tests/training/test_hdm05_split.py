"""HDM05 in training and evaluation: actors as persons, the default split (bd trains, bk
validates, mm is tested), beside CMU and other folders, the cache key, `eval ik` / `eval legs`."""
import json
from pathlib import Path

import numpy as np
import pytest

from conftest import SHARED_HDM05
from virtooair import cli
from virtooair.evaluation import legs as evlegs
from virtooair.mocap import loader, profiles
from virtooair.training import dataset
from virtooair.training.split import SplitFile, default_split, motion_roles, record_roles

from mocap import bvh_gen
from mocap import hdm05_gen as gen
from mocap.synth import write_bvh

MODELS = Path(__file__).resolve().parents[2] / "models"
THREE = {"bd": {"squat1Reps": 2, "kickLFront1Reps": 1}, "bk": {"squat1Reps": 2},
         "mm": {"squat1Reps": 1, "hopBothLegs1hops": 1}}


def _roles(data, purpose, split=None):
    return {(r["person"], r["id"]): role for r, role in zip(data.meta["motions"], motion_roles(data, purpose, split),
                                                            strict=True)}


def test_actors_are_persons_and_mm_is_held_out(tmp_path):
    gen.folder(tmp_path / "hdm", THREE)
    data = dataset.load_cached(tmp_path / "hdm", tmp_path / "cache")
    recs = data.meta["motions"]
    assert {(r["person"], r["subject"], r["dataset"]) for r in recs} == {
        ("bd", 1001, "hdm05"), ("bk", 1002, "hdm05"), ("mm", 1004, "hdm05")}
    assert recs[0]["motion_class"] == "squat1Reps" and not recs[0]["cmu"]
    assert sorted(np.unique(data.subject).tolist()) == [1001, 1002, 1004]
    ev, tr = _roles(data, "eval"), _roles(data, "train")
    assert {k for k, v in ev.items() if v == "test"} == {k for k in ev if k[0] == "mm"}
    assert all(tr[k] == {"mm": "test", "bk": "validation"}.get(k[0], "train") for k in tr)
    assert "*HDM_bk_*" in default_split("hdm05").patterns["validation"]


def test_beside_cmu_each_folder_keeps_its_default(tmp_path):
    cmu = tmp_path / "cmu"
    cmu.mkdir()
    for s in (7, 35, 40, 45):
        write_bvh(cmu / f"{s:02d}_01.bvh", frames=24, seed=s)
    gen.folder(tmp_path / "hdm", THREE)
    data = dataset.load_many([cmu, tmp_path / "hdm"], tmp_path / "cache")
    assert sorted(np.unique(data.subject).tolist()) == [7, 35, 40, 45, 1001, 1002, 1004]
    by_subject: dict[str, set] = {"train": set(), "validation": set(), "test": set()}
    for rec, role in zip(data.meta["motions"], motion_roles(data, "train"), strict=True):
        if role:
            by_subject[role].add(rec["subject"])
    # CMU: the paper's split, validation whole training subjects; HDM05: its split file
    assert by_subject == {"train": {35, 40, 1001}, "validation": {45, 1002}, "test": {7, 1004}}
    tested = {rec["subject"] for rec, role in zip(data.meta["motions"], motion_roles(data, "eval"), strict=True)
              if role == "test"}
    assert tested == {7, 1004}
    assert {r["source"] for r in data.meta["motions"]} == {str(cmu), str(tmp_path / "hdm")}


@pytest.mark.parametrize("hdm_first", [False, True])
def test_beside_another_folder_no_person_is_shared(tmp_path, hdm_first):
    gen.folder(tmp_path / "hdm", THREE)
    other = tmp_path / "mine"
    for a in ("actorA", "actorB"):
        (other / a).mkdir(parents=True)
        r, loc = bvh_gen.random_pose(8, seed=len(a))
        bvh_gen.write(other / a / "take.bvh", bvh_gen.Layout(profiles.PROFILES["mixamo"], units=100.0), r, loc)
    dirs = [tmp_path / "hdm", other] if hdm_first else [other, tmp_path / "hdm"]
    data = dataset.load_many(dirs, tmp_path / "cache")
    people = {}
    for r in data.meta["motions"]:
        people.setdefault(r["subject"], set()).add(r.get("person") or Path(r["file"]).parent.name)
    assert all(len(v) == 1 for v in people.values()) and len(people) == 5
    assert {s for s, v in people.items() if v & {"bd", "bk", "mm"}} == {1001, 1002, 1004}      # whatever the order
    assert set(np.unique(data.subject).tolist()) == set(people)


def test_a_split_file_replaces_the_default(tmp_path):
    gen.folder(tmp_path / "hdm", THREE)
    data = dataset.load_cached(tmp_path / "hdm", tmp_path / "cache")
    f = tmp_path / "split.toml"
    f.write_text('test = ["*HDM_bk_*"]\nvalidation = ["*HDM_bk_*", "*HDM_mm_*"]\ntrain = ["*HDM_bd_*"]\n')
    split = SplitFile.load(f)
    ev, tr = _roles(data, "eval", split), _roles(data, "train", split)
    assert {k[0] for k, v in ev.items() if v == "test"} == {"bk"}
    assert {k[0] for k, v in tr.items() if v == "validation"} == {"bk", "mm"}    # listed in both: validates
    assert {k[0] for k, v in tr.items() if v == "train"} == {"bd"}
    # without validation patterns, validation is drawn from the training actors (whole persons)
    f.write_text('test = ["*HDM_mm_*"]\ntrain = ["*"]\n')
    tr = _roles(data, "train", SplitFile.load(f))
    assert sorted({k[0] for k, v in tr.items() if v == "validation"}) in (["bd"], ["bk"])


def test_the_cache_key_follows_the_manifest_and_the_skeleton(tmp_path):
    recs = gen.folder(tmp_path / "hdm", {"bd": {"squat1Reps": 2}})
    cache = tmp_path / "cache"
    first = dataset.load_cached(tmp_path / "hdm", cache)
    assert dataset.load_cached(tmp_path / "hdm", cache).meta["key"] == first.meta["key"]        # cached
    recs[0]["fps"] = 60
    (tmp_path / "hdm" / "MANIFEST.json").write_text(json.dumps(recs))
    again = dataset.load_cached(tmp_path / "hdm", cache)
    assert again.meta["key"] != first.meta["key"]
    assert [m["source_fps"] for m in again.meta["motions"]] == [60.0, 120.0]
    gen.write_asf(tmp_path / "hdm" / "bd" / "HDM_bd.asf", scale=1.1)
    assert dataset.load_cached(tmp_path / "hdm", cache).meta["key"] != again.meta["key"]


def test_eval_ik_and_eval_legs_take_the_held_out_actor(tmp_path, capsys):
    recs = gen.folder(tmp_path / "hdm", THREE, frames=96)
    gen.truncate(tmp_path / "hdm" / recs[0]["path"])
    out = tmp_path / "out"
    rc = cli.main(["eval", "ik", "--data", str(tmp_path / "hdm"), "--model", str(MODELS / "ik_upper.onnx"),
                   "--paper-model", str(MODELS / "ik_upper_paper.onnx"), "--out", str(out), "--cache",
                   str(tmp_path / "cache"), "--scaled", "0", "--compiled", "off"])
    assert rc == 0
    res = json.loads((out / "eval_ik.json").read_text())
    assert res["subjects"] == [1004] and res["people"] == {"1004": "mm"}
    assert res["motions"] == 2 and res["frames"] == 2 * 24                       # 96 frames at 120 fps → 24 at 30
    assert res["skipped_files"][0][0].endswith(recs[0]["path"])
    md = (out / "eval_ik.md").read_text()
    assert "actor mm (1004)" in md and "Per motion class" in md
    for row in res["table1"]:                                       # one take of each of mm's classes
        assert {c: v[2] for c, v in row["per_class"].items()} == {"squat1Reps": 24, "hopBothLegs1hops": 24}
        assert np.mean([v[1] for v in row["per_class"].values()]) == pytest.approx(row["mpjre_deg"])
    rc = cli.main(["eval", "legs", "--data", str(tmp_path / "hdm"), "--model", "", "--views", "none",
                   "--out", str(out)])
    assert rc == 0
    legs = json.loads((out / "eval_legs.json").read_text())
    assert legs["motions"] == 2 and legs["motion_types"] == {"crouch-sit": 1, "other": 1}     # squat, hop


needs_hdm05 = pytest.mark.skipif(not (SHARED_HDM05 / "MANIFEST.json").is_file(),
                                 reason=f"HDM05 data not found at {SHARED_HDM05} (set VIRTOOAIR_HDM05)")


@needs_hdm05
def test_the_shared_copy_splits_by_actor():
    refs = loader.discover(SHARED_HDM05)
    recs = [r.record(SHARED_HDM05) for r in refs]
    for purpose, want in (("eval", {"test": {"mm"}, "validation": {"bk"}, "train": {"bd"}}),
                          ("train", {"validation": {"bk"}, "test": {"mm"}, "train": {"bd"}})):
        got: dict[str, set] = {}
        for rec, role in zip(recs, record_roles(recs, purpose), strict=True):
            got.setdefault(str(role), set()).add(rec["person"])
        assert got == want, purpose
    ids = [mid for mid, _, _ in evlegs.test_sequences(SHARED_HDM05, limit=3)]
    assert len(ids) == 3 and all(i.startswith("mm/HDM_mm_") for i in ids)



def test_two_processes_building_one_cache_both_succeed(tmp_path, monkeypatch):
    # Two evaluations started together used to share one temporary file: the second one's
    # rename found it gone and crashed.  Here the other process builds the same cache right
    # after this one has written its temporary file, before this one renames it.
    import subprocess
    import sys
    gen.folder(tmp_path / "hdm", {"bd": {"squat1Reps": 2}, "bk": {"squat1Reps": 1}})
    real = np.savez_compressed
    other = ("from pathlib import Path; from virtooair.training import dataset; "
             f"print(len(dataset.load_cached(Path({str(tmp_path / 'hdm')!r}), Path({str(tmp_path / 'cache')!r}))))")

    def write_then_race(*args, **kw):
        real(*args, **kw)
        done = subprocess.run([sys.executable, "-c", other], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        write_then_race.n = int(done.stdout)

    monkeypatch.setattr(dataset.np, "savez_compressed", write_then_race)
    n = len(dataset.load_cached(tmp_path / "hdm", tmp_path / "cache"))
    assert n == write_then_race.n > 0
    assert [p.suffix for p in (tmp_path / "cache").iterdir()] == [".npz"]     # one cache, no leftovers


def test_training_on_other_bodies_doubles_the_frames_with_the_same_targets(tmp_path):
    """``Variant.body_spread``: the fitted frames once more, each motion on its own random body
    (seeded by the motion: the same body whichever other motions are there); the targets are
    the same rotations, the inputs are that body's devices and arm span."""
    from dataclasses import replace
    from virtooair.training import body, ik
    gen.folder(tmp_path / "hdm", {"bd": {"squat1Reps": 1, "kickLFront1Reps": 1}})
    d = dataset.load_cached(tmp_path / "hdm", tmp_path / "cache")
    v = ik.VARIANTS["ensemble4rhb"]
    x, y = ik.fit_arrays(d, v, mirror=False)
    x0, y0 = ik.fit_arrays(d, replace(v, body_spread=0.0), mirror=False)
    n = len(d)
    assert x.shape == (2 * n, 22) and np.array_equal(x[:n], x0) and np.array_equal(y[:n], y0)
    assert np.array_equal(y[n:], y0)                                   # the same rotations ...
    assert not np.allclose(x[n:, 4:10], x0[:, 4:10], atol=1e-3)        # ... reached by other bodies
    b = body.per_motion(d.motion_ids, d.motion, 0.15, ik.BODY_SEED)
    assert np.array_equal(b, body.per_motion(d.motion_ids, d.motion, 0.15, ik.BODY_SEED))
    first = {m: b[np.argmax(d.motion == m)] for m in np.unique(d.motion)}
    assert all(np.array_equal(b[i], first[m]) for i, m in enumerate(d.motion))        # one body per motion
    assert not np.allclose(*first.values())
    one = d.subset(d.motion == d.motion[0])
    assert np.array_equal(body.per_motion(one.motion_ids, one.motion, 0.15, ik.BODY_SEED)[0], b[0])
