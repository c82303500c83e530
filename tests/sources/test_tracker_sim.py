"""Simulated Vive trackers: the synthetic source wears them, with noise and dropouts."""
import numpy as np
import pytest
from virtooair import config
from virtooair.core import fk, rig
from virtooair.fusion import trackers as T
from virtooair.fusion.compose import trackers_of
from virtooair.shm import layouts
from virtooair.sources.driver_synthetic import SyntheticSource


def test_synthetic_source_wears_trackers_with_noise_and_dropouts():
    src = SyntheticSource(seed=3, trackers=["hip", "left_foot", "right_foot"])
    rec = np.zeros((), layouts.TRACKER_SAMPLE)
    n = 90 * 40
    err = {r: [] for r in T.ROLE_JOINT}
    valid = np.zeros((n, 3), bool)
    for i in range(n):
        src.read(rec, 0)
        gpos, grot = fk.forward_kinematics(rec["gt_root"], rec["gt_quats"].astype(np.float64))
        trk = trackers_of(rec)
        for k, r in enumerate(("hip", "left_foot", "right_foot")):
            assert layouts.TRACKER_ROLES[rec["dev_role"][3 + k]] == r
            valid[i, k] = r in trk
            if r in trk:
                o, j = T.DEFAULT_OFFSETS[r], T.ROLE_JOINT[r]
                p, _ = rig.attach(gpos[j], grot[j], np.array(o.pos), np.array(o.rot))
                err[r].append(np.linalg.norm(trk[r][:3] - p))
    for r, e in err.items():
        assert 0.001 < np.mean(e) < 0.004 and np.max(e) < 0.015, r      # ~2 mm jitter
    lost = 1.0 - valid.mean(axis=0)
    assert lost.sum() > 0 and np.all(lost < 0.05)                       # occasional dropouts
    runs = [len(s) for k in range(3) for s in np.split(valid[:, k], np.flatnonzero(np.diff(valid[:, k])) + 1)
            if not s[0]]
    assert max(runs) <= 9                                               # 100 ms at 90 Hz


def test_same_seed_same_trackers():
    a, b = (SyntheticSource(seed=1, trackers=["hip"]) for _ in range(2))
    ra, rb = np.zeros((), layouts.TRACKER_SAMPLE), np.zeros((), layouts.TRACKER_SAMPLE)
    for _ in range(100):
        a.read(ra, 0)
        b.read(rb, 0)
        assert np.array_equal(ra["dev_pos"], rb["dev_pos"]) and np.array_equal(ra["dev_valid"], rb["dev_valid"])


@pytest.mark.parametrize("roles", [["knee"], ["hip", "hip"]])
def test_bad_tracker_roles_are_config_errors(roles):
    with pytest.raises(config.ConfigError, match="source.synthetic.trackers"):
        config.from_dict({"source": {"synthetic": {"trackers": roles}}})
