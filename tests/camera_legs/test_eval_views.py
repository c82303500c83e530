"""`eval legs` with several virtual cameras (evaluation.legs_views)."""
import argparse
import json

import numpy as np

from virtooair.evaluation import legs as ev
from virtooair.evaluation import legs_views as lv

from learned_legs.motions import walk


def test_rows_for_one_and_two_cameras():
    root, local = walk(900, turn=0.05)
    s = ev.run([("walk", root, local)], noise=None, views=True)
    rows = s["cameras"]
    assert list(rows) == list(lv.VIEW_ROWS)
    one, side, diag = (rows[n] for n in lv.VIEW_ROWS)
    # exact landmarks: a second view sees what the front one has out of frame or hidden
    for two in (side, diag):
        assert two["knee"]["mean"] < one["knee"]["mean"] and two["foot"]["mean"] < one["foot"]["mean"]
    text = lv.format_rows(rows)
    assert "knee ≤ 55 mm" in text and "front + side 90°" in text


def test_views_rows_in_the_command_output(tmp_path, monkeypatch, capsys):
    root, local = walk(300, turn=0.05)
    monkeypatch.setattr(ev, "test_sequences", lambda data, limit, **kw: iter([("walk", root, local)]))
    args = argparse.Namespace(data=tmp_path, seed=0, limit=1, noise="realistic", out=tmp_path, model="",
                              views="all")
    assert ev.main(args) == 0
    out = json.loads((tmp_path / "eval_legs.json").read_text())
    assert set(out["cameras"]) == set(lv.VIEW_ROWS)
    assert all(np.isfinite(r["knee"]["mean"]) for r in out["cameras"].values())
    assert "2 cameras (front + 45°)" in capsys.readouterr().out
