import argparse

import numpy as np
import pytest

from virtooair.core import quat
from virtooair.core.smpl import J
from virtooair.evaluation import legs as ev
from virtooair.camera_legs import synthetic as syn

from conftest import SHARED_CMU


def _walk(n=720, fps=90.0):
    """A procedural walk: hips swing, knees bend in the swing phase, body turns slowly."""
    t = np.arange(n) / fps
    local = quat.identity((n, 24))
    ph = 2 * np.pi * 0.9 * t
    for side, sgn in (("left", 1.0), ("right", -1.0)):
        local[:, J[f"{side}_hip"]] = quat.from_axis_angle([1.0, 0, 0], -0.45 * sgn * np.sin(ph))
        local[:, J[f"{side}_knee"]] = quat.from_axis_angle([1.0, 0, 0], 0.6 * np.clip(sgn * np.sin(ph + 1.2), 0, None))
    local[:, 0] = quat.from_axis_angle([0, 1.0, 0], 0.3 * t)
    root = np.stack((0.1 * np.sin(0.3 * t), 0.95 + 0.02 * np.sin(2 * ph), 0.2 * t), axis=-1)
    return root, local


def test_exact_landmarks_give_near_zero_error():
    root, local = _walk()
    s = ev.run([("walk", root, local)], noise=None)
    for kind in ("knee", "ankle"):
        assert s["joints"][kind]["pos_fused_mm"]["mean"] < 1.0
        # Camera-only: frames with the shoulders out of view fall back to the camera's up.
        assert s["joints"][kind]["pos_camera_mm"]["mean"] < 5.0
    assert s["frames_in_view"] > 0.9 * s["frames"]


def test_realistic_noise_within_targets_and_reported_beside_paper():
    root, local = _walk()
    s = ev.run([("walk", root, local)] * 3, noise=syn.NoiseModel(), seed=1)
    j = s["joints"]
    assert j["knee"]["pos_fused_mm"]["mean"] < j["ankle"]["pos_fused_mm"]["mean"] < 150
    assert j["knee"]["pos_fused_mm"]["mean"] > 5          # noise does reach the output
    assert j["foot"]["paper_mm"] == 366 and j["knee"]["target_mm"] == 70
    assert "not directly comparable" in ev.format_table(s)


def test_missing_data_folder_is_a_clear_error(tmp_path, capsys):
    args = argparse.Namespace(data=tmp_path / "nope", seed=0, limit=None, noise="realistic", out=tmp_path)
    assert ev.main(args) == 2
    assert "does not exist" in capsys.readouterr().out


@pytest.mark.skipif(not SHARED_CMU.is_dir(), reason=f"CMU data not at {SHARED_CMU}")
def test_cmu_smoke(tmp_path):
    args = argparse.Namespace(data=SHARED_CMU, seed=0, limit=2, noise="realistic", out=tmp_path)
    assert ev.main(args) == 0
    assert (tmp_path / "eval_legs.json").is_file()
