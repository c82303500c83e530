"""`virtooair eval legs` systems rows: jitter, skating, motion types, and the learned rows."""
import argparse

import numpy as np

from virtooair.evaluation import legs as ev
from virtooair.evaluation import legs_metrics as M
from virtooair.learned_legs.model import LowerBodyModel

from .motions import walk


def test_motion_types_from_descriptions():
    assert M.motion_type("walk") == "walk"
    assert M.motion_type("run/jog") == "run"
    assert M.motion_type("playground - climb, sit, dangle legs") == "crouch-sit"
    assert M.motion_type("walk, turn around") == "turn"
    assert M.motion_type("stand and talk") == "stand"
    assert M.motion_type("punch/strike") == "other"


def test_jerk_and_skating_measures():
    t = np.arange(50)[:, None, None] / 90.0
    pos = np.broadcast_to(np.array([1.0, 0.5, 0.2]) * t, (50, 24, 3)).copy()   # constant velocity
    s, n = M.jerk_sum(pos, 90.0)
    assert n == 47 * 24 and s < 1e-6
    still = np.zeros((30, 24, 3))
    assert M.planted(still, 90.0).all() and not M.foot_speed(still, 90.0).any()
    moving = still.copy()
    moving[:, M.FEET, 0] = np.arange(30)[:, None] * 0.01                        # 0.9 m/s
    assert not M.planted(moving, 90.0).any()
    np.testing.assert_allclose(M.foot_speed(moving, 90.0), 0.9)


def test_read_descriptions(tmp_path):
    (tmp_path / "index.csv").write_text('Subject,Trial #,Motion Description,framerate\n'
                                        '2,1,walk,120\n2,3,"run/jog",120\n')
    assert M.read_descriptions(tmp_path) == {"02_01": "walk", "02_03": "run/jog"}
    assert M.read_descriptions(tmp_path / "nope") == {}


def test_learned_rows_on_a_walk():
    import committed
    root, local = walk(720)
    s = ev.run([("02_01", root, local)], learned=LowerBodyModel(committed.model("lower_body.onnx")),
               descriptions={"02_01": "walk"})
    rows = s["systems"]
    assert list(rows) == list(ev.SYSTEMS)
    for r in rows.values():
        assert np.isfinite([r["knee"]["mean"], r["foot"]["mean"], r["rot_deg"], r["jitter_ratio"]]).all()
        assert set(r["by_type"]) == {"walk"}
    assert s["motion_types"] == {"walk": 1}
    # the camera rows see the legs, the camera-lost ones do not
    assert rows["stage"]["knee"]["mean"] < rows["stance"]["knee"]["mean"]
    assert rows["learned+camera"]["knee"]["mean"] < rows["learned-devices"]["knee"]["mean"]
    assert "learned+camera" in ev.format_systems(rows, s["motion_types"])


def test_missing_model_is_a_clear_error(tmp_path, capsys):
    args = argparse.Namespace(data=tmp_path, seed=0, limit=None, noise="realistic", out=tmp_path,
                              model=str(tmp_path / "none.onnx"))
    assert ev.main(args) == 2
    assert "not found" in capsys.readouterr().out
