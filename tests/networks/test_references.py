"""The shipped networks (models/ik_upper.onnx, ik_upper_paper.onnx, lower_body.onnx) against
committed references made by make_references.py (read its docstring before regenerating).

* network_io.json: fixed inputs -> the outputs these files gave when committed, to 1e-5.
  A missing model is a failure: the files are committed, a checkout without them is broken.
* (needs ../shared/data/cmu) the IK card's validation numbers -- the mean angle over the 8
  outputs on the 5 validation subjects, 14,983 frames, also stored in each file's metadata
  (`val_mean_angle_deg`) -- recomputed from the ONNX files on the whole validation set (a
  few seconds), within 0.01 deg (the metadata keeps 4 decimals; the trainer ran float32
  numpy, these run onnxruntime).  lower_body.onnx's validation number needs the trainer's
  camera-sample builder, so its card is checked through the `eval legs` rows below.
* card_subset.json (needs ../shared/data/cmu): the cards' evaluation rows on a fixed small
  subset of the CMU test subjects (subject 9), reproduced within the tolerances below.  The
  computation is deterministic on one machine; the tolerances allow another CPU / BLAS /
  onnxruntime build to sum in another order (which moves these means in the 4th digit or
  later), and are far below what a changed model, loader, retargeting or fusion step moves.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from networks import make_references as ref

HERE = Path(__file__).resolve().parent
IO = json.loads((HERE / "network_io.json").read_text())
REGEN = ("if the model was retrained or re-exported on purpose, regenerate the references: "
         "PYTHONPATH=daemon .venv/bin/python tests/networks/make_references.py")
TOL_IK = 0.05          # mm and degrees (means over ~390 frames, full float64 precision stored)
TOL_LEGS = {"hip": 0.1, "knee": 0.1, "ankle": 0.1, "foot": 0.1, "rot_deg": 0.05, "pelvis_deg": 0.05,
            "jitter_ratio": 0.02, "skate_cm_s": 0.2}   # the command rounds to 2 decimals


def test_every_shipped_network_has_a_reference():
    assert sorted(IO) == sorted(ref.NETWORKS)


@pytest.mark.parametrize("name", ref.NETWORKS)
def test_network_outputs_match_the_committed_reference(name):
    path = ref.MODELS / name
    assert path.is_file(), f"{path} is committed with the project and missing here"
    r = IO[name]
    x = np.array(r["inputs"], np.float32)
    want = np.array(r["outputs"])
    got = ref.run_network(path, x)
    assert got.shape == want.shape
    err = float(np.max(np.abs(got - want)))
    changed = "" if ref.sha256(path) == r["sha256"] else f" ({name} is not the file the references were made from)"
    assert err <= 1e-5, f"{name}: max |output - reference| = {err:.3g}{changed}; {REGEN}"


needs_cmu = pytest.mark.skipif(not ref.CMU.is_dir(), reason=f"CMU data not at {ref.CMU}")


@pytest.fixture(scope="module")
def subset():
    return json.loads((HERE / "card_subset.json").read_text())


@needs_cmu
def test_eval_ik_card_rows_on_the_fixed_subset(subset, tmp_path):
    want = subset["ik"]
    got = ref.ik_subset(tmp_path / "cache")
    assert (got["frames"], got["motions"]) == (want["frames"], want["motions"])
    assert set(got["table1"]) == set(want["table1"]) and set(got["root"]) == set(want["root"])
    for part in ("table1", "root"):
        for method, row in want[part].items():
            for k, v in row.items():
                assert got[part][method][k] == pytest.approx(v, abs=TOL_IK), (part, method, k, REGEN)


@needs_cmu
def test_eval_legs_learned_rows_on_the_fixed_subset(subset):
    want = subset["legs"]
    got = ref.legs_subset()
    assert (got["frames"], got["motions"]) == (want["frames"], want["motions"])
    assert set(got["systems"]) == set(want["systems"])
    for name, row in want["systems"].items():
        for k, v in row.items():
            assert got["systems"][name][k] == pytest.approx(v, abs=TOL_LEGS[k]), (name, k, REGEN)


IK_VALIDATION_SUBJECTS = {38, 60, 90, 120, 138}        # models/ik_upper.md, "Data"
IK_VALIDATION_FRAMES = 14_983


@needs_cmu
def test_ik_cards_validation_numbers_reproduced_from_the_onnx_files(tmp_path):
    from virtooair.core import quat
    from virtooair.training import dataset
    from virtooair.upper_body import features
    from virtooair.upper_body.onnx_model import IKModel
    data = dataset.load_cached(ref.CMU, tmp_path / "cache", subjects=IK_VALIDATION_SUBJECTS)
    assert len(data) == IK_VALIDATION_FRAMES
    card = (ref.MODELS / "ik_upper.md").read_text()
    for name in ("ik_upper.onnx", "ik_upper_paper.onnx"):
        m = IKModel(ref.MODELS / name)
        x, y = data.arrays(m.input_frame, hands=m.hands)      # the trainer's validation arrays
        if m.window > 1:
            x = features.stack_window(x, data.motion, m.window, 1)
        q = m.predict(x).reshape(len(x), 8, 4)
        got = float(np.rad2deg(quat.geodesic_angle(q, y)).mean())
        want = float(m.metadata["val_mean_angle_deg"])
        assert got == pytest.approx(want, abs=0.01), (name, got, want)
        assert f"{want:.2f}°" in card, f"{name}: the card does not state its validation angle {want:.2f}°"


@needs_cmu
@pytest.mark.skipif(not ref.HDM05.is_dir(), reason=f"HDM05 data not at {ref.HDM05} (the lower body trains on it)")
def test_lower_body_cards_validation_number_reproduced_from_the_onnx_file(tmp_path):
    """The shipped lower body's validation angle (metadata and card) from the ONNX file alone:
    the trainer's validation samples (CMU's 5 held-out subjects and HDM05's validation actor,
    the eval legs camera protocol, seed + 1000) rebuilt, run through onnxruntime as the fusion
    runs it, scored with the trainer's targets."""
    from virtooair.core import quat
    from virtooair.learned_legs import features as F
    from virtooair.learned_legs.model import LowerBodyModel
    from virtooair.training import ik
    from virtooair.training import learned_legs as L
    m = LowerBodyModel(ref.MODELS / "lower_body.onnx")
    # the whole data set: the samples are seeded by each motion's index in it
    data = L.load_data([ref.CMU, ref.HDM05], ref.ROOT / ".cache" / "ik")
    _, val, subjects = ik.split_parts(data)
    assert IK_VALIDATION_SUBJECTS < subjects and len(subjects) == len(IK_VALIDATION_SUBJECTS) + 1   # + HDM05's bk
    seed = int(m.metadata["seed"]) + 1000
    if m.stateful:       # the recurrent model: each validation motion run whole from a zero state
        from virtooair.training import learned_legs_gru as G
        proto = L.Protocol(masked_stretch_s=float(m.metadata.get("masked_stretch_s", 0.0)))   # round 11's stretches
        seqs = G.motion_sequences(val, seed, 1, residual=False, proto=proto)
        xs, targets = [q["x"] for q in seqs], np.concatenate([q["q"] for q in seqs])
        y = np.concatenate([m.run(x) for x in xs])
    else:
        s = L.build_samples(val, seed, passes=1)
        y, targets = m.run(s.x), s.q
    q = y[:, :4 * F.N_QUATS].reshape(-1, F.N_QUATS, 4).astype(np.float64)
    got = float(np.rad2deg(quat.geodesic_angle(q, targets)).mean())
    want = float(m.metadata["val_mean_angle_deg"])
    assert got == pytest.approx(want, abs=0.01), (got, want)
    assert f"{want:.2f}" in (ref.MODELS / "lower_body.md").read_text()
