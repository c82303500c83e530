"""Write the committed references of the shipped networks (tests/networks/test_references.py).

    PYTHONPATH=daemon .venv/bin/python tests/networks/make_references.py

Run it only when a model was retrained or re-exported ON PURPOSE (and say so in the commit):
the test exists to catch a model file, an onnxruntime upgrade or an export change that moves
the outputs without anyone meaning it.

* ``network_io.json``: per model, fixed inputs (seeded normal draws, float32-exact) and the
  outputs onnxruntime gave for them, plus the file's sha256 (for the failure message).
* ``card_subset.json`` (only where ../shared/data/cmu is present; the previous numbers are
  kept otherwise): the cards' evaluation rows on a fixed small subset of the CMU test
  subjects -- `eval ik` Table 1 and root table, and `eval legs`' learned rows, on the
  motions of test subject 9 (11 short runs, 13 s in all; eval legs on the first 4) -- so a test reproduces them in
  seconds.  The cards' own numbers are over all 52 test motions (minutes).
"""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
MODELS = ROOT / "models"
CMU = ROOT.parent / "shared" / "data" / "cmu"
HDM05 = ROOT.parent / "shared" / "data" / "hdm05"
NETWORKS = ("ik_upper.onnx", "ik_upper_paper.onnx", "lower_body.onnx")
ROWS = 6
SUBJECT = 9
IK_STRIDE = 1
LEGS_SEED = 0
LEGS_MOTIONS = 4                                   # the first 4 of them (by id) for eval legs


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def run_network(path: Path, x: np.ndarray) -> np.ndarray:
    import onnxruntime as ort
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    ins = sess.get_inputs()
    if len(ins) == 2:                     # a stateful model: the rows are one sequence from a zero state
        h = np.zeros((1, int(ins[1].shape[-1])), np.float32)
        rows = []
        for row in x.astype(np.float32):
            y, h = sess.run(None, {ins[0].name: row[None], ins[1].name: h})
            rows.append(y[0])
        return np.asarray(rows, np.float64)
    (out,) = sess.run(None, {ins[0].name: x.astype(np.float32)})
    return np.asarray(out, np.float64)


def network_io() -> dict:
    import onnxruntime as ort
    res = {}
    for k, name in enumerate(NETWORKS):
        path = MODELS / name
        sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        width = int(sess.get_inputs()[0].shape[1])
        rng = np.random.default_rng([31, k])
        x = rng.normal(0.0, 1.0, (ROWS, width)).astype(np.float32)
        x[0] = 0.0                                   # the all-zero input: biases only
        res[name] = {"sha256": sha256(path), "inputs": x.astype(np.float64).tolist(),
                     "outputs": run_network(path, x).tolist()}
    return res


def ik_subset(cache: Path) -> dict:
    from virtooair.evaluation import ik as evik
    from virtooair.training import dataset
    data = dataset.load_cached(CMU, cache, subjects={SUBJECT})
    from virtooair.upper_body.onnx_model import IKModel
    paper, best = (IKModel(MODELS / n, warmup=0).variant for n in ("ik_upper_paper.onnx", "ik_upper.onnx"))
    models = {paper: MODELS / "ik_upper_paper.onnx", best: MODELS / "ik_upper.onnx"}
    res = evik.evaluate(data, models, best=best, paper=paper, stride=IK_STRIDE)
    rows = {r["method"]: {"mpjpe_mm": r["mpjpe_mm"], "mpjre_deg": r["mpjre_deg"]} for r in res["table1"]
            if r["method"].startswith(("learned", "best"))}
    root = {r["method"]: {"spine3_pos_mm": r["spine3_pos_mm"], "spine3_mpjre_deg": r["spine3_mpjre_deg"]}
            for r in res["root"]}
    return {"subject": SUBJECT, "stride": IK_STRIDE, "frames": res["frames"], "motions": res["motions"],
            "table1": rows, "root": root}


def legs_subset() -> dict:
    from virtooair.evaluation import legs as evlegs
    from virtooair.learned_legs.model import LowerBodyModel
    from virtooair.mocap.loader import load_all
    seqs: dict[str, tuple] = {}
    for m in load_all(CMU, subjects={SUBJECT}, target_fps=90.0):      # one per id, as cmu_sequences
        seqs.setdefault(m.ref.motion_id, (m.ref.motion_id, m.data.root, m.data.local))
    res = evlegs.run(list(seqs.values())[:LEGS_MOTIONS], seed=LEGS_SEED, learned=LowerBodyModel(MODELS / "lower_body.onnx"))
    keep = ("hip", "knee", "ankle", "foot", "rot_deg", "pelvis_deg", "jitter_ratio", "skate_cm_s")
    rows = {n: {k: (r[k]["mean"] if isinstance(r[k], dict) else r[k]) for k in keep}
            for n, r in res["systems"].items() if n.startswith(("learned", "stage+learned"))}
    return {"subject": SUBJECT, "motions": res["motions"], "frames": res["frames"], "seed": LEGS_SEED,
            "systems": rows}


def main() -> int:
    (HERE / "network_io.json").write_text(json.dumps(network_io(), indent=1) + "\n")
    print(f"wrote {HERE / 'network_io.json'}")
    if not CMU.is_dir():
        print(f"{CMU} not present: card_subset.json left as it is")
        return 0
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        subset = {"ik": ik_subset(Path(d)), "legs": legs_subset()}
    (HERE / "card_subset.json").write_text(json.dumps(subset, indent=1) + "\n")
    print(f"wrote {HERE / 'card_subset.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
