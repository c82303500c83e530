"""`virtooair eval legs --trackers`: rows of the camera stage with simulated Vive trackers."""
import argparse

import numpy as np
import pytest
from virtooair.evaluation import legs as ev
from virtooair.sources.synthetic_motion import SyntheticMotion


def walk(n: int, fps: float = 90.0):
    """The synthetic source's procedural motion from its walking phase."""
    m = SyntheticMotion(0)
    t0 = float(m._centres[0]) - 4.0
    return m.pose(t0 + np.arange(n) / fps)


def test_tracker_rows_on_a_walk():
    root, local = walk(720)
    s = ev.run([("02_01", root, local)], descriptions={"02_01": "walk"}, trackers=("hip", "feet"))
    rows = s["systems"]
    assert list(rows) == ["stance", "stage", "+ hip tracker", "+ hip and foot trackers"]
    for r in rows.values():
        assert np.isfinite([r["hip"]["mean"], r["knee"]["mean"], r["foot"]["mean"], r["jitter_ratio"]]).all()
    hip, feet, stage = rows["+ hip tracker"], rows["+ hip and foot trackers"], rows["stage"]
    assert hip["hip"]["mean"] < stage["hip"]["mean"] and hip["pelvis_deg"] < stage["pelvis_deg"]
    assert feet["foot"]["mean"] < 40.0 and feet["ankle"]["mean"] < hip["ankle"]["mean"]
    table = ev.format_systems(rows, s["motion_types"])
    assert "+ hip and foot trackers" in table and "simulated Vive trackers" in table
    # the cameras are the same draws with and without the tracker rows
    plain = ev.run([("02_01", root, local)], descriptions={"02_01": "walk"})["systems"]
    assert plain["stage"] == stage


@pytest.mark.parametrize("text", ["feet", "knee", "hip,elbow"])
def test_bad_tracker_items_are_refused(text):
    p = argparse.ArgumentParser()
    ev.add_arguments(p)
    with pytest.raises(SystemExit):
        p.parse_args(["--trackers", text])
    assert p.parse_args(["--trackers", "hip,feet"]).trackers == ("hip", "feet")
