"""HDM05 folders: generated ones (Latin-1 first lines, CRLF, a manifest, a broken file) and,
when present, the shared copy (../shared/data/hdm05, all 171 motions)."""
import collections
import json
import logging

import numpy as np
import pytest

from conftest import SHARED_HDM05
from virtooair.core import fk, smpl
from virtooair.mocap import hdm05, loader

from . import hdm05_gen as gen

ACTORS = {"bd": {"squat1Reps": 2, "kickLFront1Reps": 1}, "mm": {"squat1Reps": 1, "jogLeftCircle4StepsRstart": 2}}


def _upright(m, frame):
    """cos of the angle between the retargeted pelvis→head and +y at ``frame``."""
    gpos, _ = fk.forward_kinematics(m.data.root[frame], m.data.local[frame])
    d = gpos[smpl.J["head"]] - gpos[smpl.J["pelvis"]]
    return float(d[1] / np.linalg.norm(d))


def test_folder_loads_names_the_broken_file_and_goes_on(tmp_path, caplog):
    recs = gen.folder(tmp_path, ACTORS)
    gen.truncate(tmp_path / recs[1]["path"])
    raw = (tmp_path / recs[0]["path"]).read_bytes()
    assert b"\r\n" in raw and "für".encode("latin-1") in raw.split(b"\r\n")[0]       # what the real files have
    rep = loader.LoadReport()
    with caplog.at_level(logging.WARNING):
        got = list(loader.load_all(tmp_path, target_fps=120.0, report=rep))
    assert rep.loaded == len(recs) - 1 == len(got)
    assert len(rep.skipped) == 1 and rep.skipped[0][0].endswith(recs[1]["path"])
    assert "incomplete" in rep.skipped[0][1] and recs[1]["path"] in caplog.text
    by_id = {m.ref.motion_id: m for m in got}
    m = by_id["mm/HDM_mm_jogLeftCircle4StepsRstart_002_120"]
    assert (m.ref.dataset, m.ref.person, m.ref.motion_class, m.ref.trial) == (
        "hdm05", "mm", "jogLeftCircle4StepsRstart", 2)
    assert m.ref.subject == hdm05.SUBJECTS["mm"] == 1004 and m.ref.asf.name == "HDM_mm.asf"
    assert m.flavour == "cmu" and m.source_fps == 120.0 and m.data.local.shape[0] == 48
    assert not any("turned" in n for n in m.notes) and _upright(m, 0) > 0.9
    assert 1.3 < m.height_m < 1.8
    assert {g.ref.subject for g in got} == {1001, 1004}


def test_a_broken_skeleton_skips_that_actor_only(tmp_path):
    recs = gen.folder(tmp_path, ACTORS)
    (tmp_path / "bd" / "HDM_bd.asf").write_bytes(b":bonedata\r\n  begin\r\n     name lfemur\r\n  end\r\n")
    rep = loader.LoadReport()
    got = list(loader.load_all(tmp_path, report=rep))
    assert {m.ref.person for m in got} == {"mm"} and len(got) + len(rep.skipped) == len(recs)
    assert all(f.split("/")[-2] == "bd" and "HDM_bd.asf" in why for f, why in rep.skipped), rep.skipped


def test_crlf_and_latin1_read_as_plain_ascii_does(tmp_path):
    """The same motion written with LF and no Latin-1 bytes loads to the same bits."""
    vals = gen.pose(30, seed=3, knee_deg=50.0)
    gen.write_asf(tmp_path / "a" / "HDM_bk.asf")
    gen.write_amc(tmp_path / "a" / "HDM_bk_squat1Reps_001_120.amc", vals, "bk")
    gen.write_asf(tmp_path / "b" / "HDM_bk.asf", crlf=False)
    plain = gen.write_amc(tmp_path / "b" / "HDM_bk_squat1Reps_001_120.amc", vals, "bk", crlf=False, encoding="utf-8")
    assert b"\r" not in plain.read_bytes()
    (a,), (b,) = (list(loader.load_all(tmp_path / d, target_fps=120.0)) for d in ("a", "b"))
    assert np.array_equal(a.data.local, b.data.local) and np.array_equal(a.data.root, b.data.root)
    # the left knee bends as the AMC says (ltibia rx): thigh and shin of the SMPL body 50° apart
    gpos, _ = fk.forward_kinematics(a.data.root, a.data.local)
    thigh = gpos[:, smpl.J["left_knee"]] - gpos[:, smpl.J["left_hip"]]
    shin = gpos[:, smpl.J["left_ankle"]] - gpos[:, smpl.J["left_knee"]]
    cos = np.sum(thigh * shin, axis=-1) / np.linalg.norm(thigh, axis=-1) / np.linalg.norm(shin, axis=-1)
    assert np.allclose(np.rad2deg(np.arccos(cos)), 50.0, atol=0.01)


def test_without_a_manifest_the_file_names_say_the_same(tmp_path):
    gen.folder(tmp_path / "m", ACTORS)
    recs = gen.folder(tmp_path / "n", ACTORS, manifest=False)
    with_m, by_name = loader.discover(tmp_path / "m"), loader.discover(tmp_path / "n")
    assert [r.motion_id for r in by_name] == sorted(r["path"].removesuffix(".amc") for r in recs)

    def key(r):
        return r.motion_id, r.subject, r.trial, r.person, r.motion_class, r.fps, r.asf.name, r.dataset
    assert sorted(map(key, with_m)) == sorted(map(key, by_name))
    assert all(r.frames is None for r in by_name) and all(r.frames == 48 for r in with_m)


def test_frame_rate_from_the_manifest_or_the_name(tmp_path):
    gen.write_asf(tmp_path / "tr" / "HDM_tr.asf")
    gen.write_amc(tmp_path / "tr" / "HDM_tr_hopBothLegs1hops_001_60.amc", gen.pose(61), "tr")
    (m,) = loader.load_all(tmp_path, target_fps=30.0)
    assert m.source_fps == 60.0 and m.data.local.shape[0] == 31 and m.ref.subject == 1005       # 1 s at 30 fps
    (tmp_path / "MANIFEST.json").write_text(json.dumps([{"path": "tr/HDM_tr_hopBothLegs1hops_001_60.amc",
                                                         "actor": "tr", "fps": 120, "frames": 60}]))
    (m,) = loader.load_all(tmp_path, target_fps=30.0)
    assert m.source_fps == 120.0 and m.data.local.shape[0] == 16                                 # 0.5 s
    assert "61 frames where the manifest lists 60" in m.notes


def test_a_broken_manifest_falls_back_to_file_names(tmp_path, caplog):
    recs = gen.folder(tmp_path, {"bd": {"squat1Reps": 2}})
    (tmp_path / "MANIFEST.json").write_text('[{"path": ')
    with caplog.at_level(logging.WARNING):
        refs = loader.discover(tmp_path)
    assert "MANIFEST.json: cannot read" in caplog.text and len(refs) == len(recs)
    (tmp_path / "MANIFEST.json").write_text(json.dumps(recs + [{"path": "../outside.amc"}, {"path": "bd/gone.amc"}]))
    rep = loader.LoadReport()
    assert len(list(loader.load_all(tmp_path, report=rep))) == 2
    assert [f for f, _ in rep.skipped] == [str(tmp_path / "bd" / "gone.amc")]       # listed, missing: named
    assert "cannot read" in rep.skipped[0][1] and "not a path under the folder" in caplog.text


def test_unknown_actors_are_one_pseudo_person_each(tmp_path):
    gen.folder(tmp_path, {"xy": {"squat1Reps": 2}, "zz": {"squat1Reps": 1}, "bd": {"squat1Reps": 1}})
    subj = collections.defaultdict(set)
    for r in loader.discover(tmp_path):
        subj[r.person].add(r.subject)
    assert subj["bd"] == {1001}
    assert len(subj["xy"]) == len(subj["zz"]) == 1 and subj["xy"] != subj["zz"]
    assert min(subj["xy"] | subj["zz"]) >= loader.PSEUDO_SUBJECT_BASE


def test_names_and_classes():
    n = hdm05.parse_name("HDM_bk_rotateArmsBothBackward1Reps_012_120")
    assert (n.actor, n.motion_class, n.take, n.fps) == ("bk", "rotateArmsBothBackward1Reps", 12, 120.0)
    n = hdm05.parse_name("HDM_tr_03-02_02_120")                     # a full (uncut) HDM05 recording
    assert (n.actor, n.motion_class, n.take) == ("tr", "03-02", 2)
    assert hdm05.parse_name("07_01") is None and hdm05.parse_name("HDM_bd_squat") is None
    assert hdm05.class_words("jogLeftCircle4StepsRstart") == "jog left circle 4 steps rstart"
    assert hdm05.class_words("kickLFront1Reps") == "kick l front 1 reps"


def test_a_take_bent_over_most_of_the_time_is_not_turned_on_its_side(tmp_path):
    """Bending to the floor (HDM05's depositFloor) leans the mean pelvis→head direction
    toward the horizontal; the standing frames and the reference pose say y is up."""
    t = 100
    bend = np.where(np.arange(t) < 15, 0.0, 85.0)
    gen.write_asf(tmp_path / "HDM_bk.asf")
    gen.write_amc(tmp_path / "HDM_bk_depositFloorR_001_120.amc", gen.pose(t, knee_deg=10.0, bend_deg=bend,
                                                                          jitter_deg=1.0), "bk")
    (m,) = loader.load_all(tmp_path, target_fps=120.0)
    assert not any("turned" in n for n in m.notes), m.notes
    assert any("stand along the reference pose's +y" in n for n in m.notes)
    assert _upright(m, 0) > 0.95 and _upright(m, t - 1) < 0.5       # stands, then bends over
    # the whole file lying on its back (a z-up export): the frames decide, as before
    vals = gen.pose(t, jitter_deg=1.0)
    vals["root"][:, 3] = -90.0
    gen.write_amc(tmp_path / "HDM_bk_depositFloorR_001_120.amc", vals, "bk")
    (m,) = loader.load_all(tmp_path, target_fps=120.0)
    assert any("up in the file: turned to +y" in n for n in m.notes) and _upright(m, 0) > 0.95


needs_hdm05 = pytest.mark.skipif(not (SHARED_HDM05 / "MANIFEST.json").is_file(),
                                 reason=f"HDM05 data not found at {SHARED_HDM05} (set VIRTOOAIR_HDM05)")


@needs_hdm05
def test_the_shared_copy_loads_all_171_motions():
    manifest = json.loads((SHARED_HDM05 / "MANIFEST.json").read_text())
    rep = loader.LoadReport()
    got = list(loader.load_all(SHARED_HDM05, target_fps=120.0, report=rep))
    assert rep.skipped == [] and len(got) == len(manifest) == 171
    frames = collections.Counter()
    for m, r in zip(got, manifest, strict=True):
        assert (m.ref.person, m.ref.motion_class, m.ref.trial) == (r["actor"], r["class"], r["take"])
        assert m.source_fps == 120.0 and m.data.local.shape[0] == r["frames"] and m.flavour == "cmu"
        assert not any("turned" in n for n in m.notes), (m.ref.motion_id, m.notes)
        assert _upright(m, 0) > 0.8, m.ref.motion_id          # every take starts standing
        frames[m.ref.subject] += r["frames"]
    assert set(frames) == {1001, 1002, 1004} and sum(frames.values()) / 120 / 60 > 5.5     # "about 6 minutes"
    assert len({m.ref.motion_class for m in got}) == 11
