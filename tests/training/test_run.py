import json

import numpy as np

from virtooair.evaluation import ik as evik
from virtooair.training import export, ik

from ik.helpers import random_poses


def test_table1_pipeline_end_to_end_on_a_tiny_model(tmp_path):
    fit = random_poses(600, seed=5)
    test = random_poses(24, seed=6, motions=2, subject=3)
    paths = {}
    for name, frame in (("tiny", "world"), ("tiny-heading", "heading")):
        x, y = fit.arrays(frame)
        net, _ = ik.train(ik.Variant(name, (8,), frame, epochs=2, batch=64), x, y, x[:100], y[:100],
                             progress=False)
        paths[name] = export.save(net, tmp_path / f"{name}.onnx", {"variant": name, "input_frame": frame})
    res = evik.evaluate(test, paths, best="tiny-heading", paper="tiny")
    methods = [r["method"] for r in res["table1"]]
    assert len(methods) == 7 and methods[0].startswith("Limb") and methods[-1].endswith("+ CCD")
    rows = {r["method"]: r for r in res["table1"]}
    # CCD after the network puts the wrists on the controllers (exact rig): ~0 mm there.
    assert rows["best (tiny-heading) + CCD"]["per_joint_mpjpe_mm"]["left_wrist"] < 1.0
    assert rows["Limb (analytic two-bone)"]["per_joint_mpjpe_mm"]["right_wrist"] < 1.0
    assert all(np.isfinite(r["mpjre_deg"]) and r["ms_mean"] > 0 for r in res["table1"])
    assert [r["method"] for r in res["root"]][-1] == "head-rotation heuristic"
    j, m = evik.write(res, tmp_path)
    assert json.loads(j.read_text())["frames"] == 24 and "| Method |" in m.read_text()
