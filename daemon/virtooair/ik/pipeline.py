"""`virtooair train ik`: data → variants → ONNX → checks → best-on-validation shipped."""
from __future__ import annotations

import hashlib
import json
import logging
import shutil
import time
from pathlib import Path

import numpy as np

from . import dataset, export, train
from .features import default_arm_span

log = logging.getLogger(__name__)
ORT_TOLERANCE = 1e-5


def split(data: dataset.IKData) -> tuple[dataset.IKData, dataset.IKData, set[int]]:
    tr = data.of_subjects(dataset.TRAIN_SUBJECTS)
    if len(tr) == 0:
        raise RuntimeError("no training frames (subjects 31–144) in the data")
    val_subj = dataset.validation_subjects(sorted({int(s) for s in np.unique(tr.subject)}))
    va = tr.of_subjects(val_subj)
    fit = tr.subset(~np.isin(tr.subject, sorted(val_subj)))
    return fit.concat(fit.mirrored()), va, val_subj


def run(data: dataset.IKData, variants: list[str], out_dir: Path, seed: int = 0, epochs: int | None = None,
        ship_dir: Path | None = None, progress: bool = True) -> dict:
    """Train ``variants``; write ONNX + history under ``out_dir``; copy paper and best to ``ship_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    fit, va, val_subj = split(data)
    results: dict[str, dict] = {}
    for name in variants:
        v = train.VARIANTS[name]
        x, y = fit.arrays(v.frame)
        xv, yv = va.arrays(v.frame)
        net, hist = train.train(v, x, y, xv, yv, seed=seed, epochs=epochs, progress=progress)
        meta = {"variant": name, "input_frame": v.frame, "hidden": list(v.hidden), "seed": seed,
                "epochs": hist.epochs[-1], "best_epoch": hist.best_epoch,
                "val_mean_angle_deg": round(hist.best_val_deg, 4),
                "arm_span_default_m": round(default_arm_span(), 6),
                "data_key": data.meta.get("key", ""), "producer": "virtooair train ik"}
        path = export.save(net, out_dir / f"ik_upper_{name}.onnx", meta)
        diff = export.max_difference(net, path, xv[:4096])
        if diff > ORT_TOLERANCE:
            raise RuntimeError(f"{path}: onnxruntime differs from numpy by {diff:.2e} > {ORT_TOLERANCE}")
        results[name] = {"path": str(path), "history": hist.to_json(), "ort_max_diff": diff,
                         "params": net.n_params(), "description": v.description,
                         "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
                         "variant": {k: (list(val) if isinstance(val, tuple) else val)
                                     for k, val in v.__dict__.items()}}
        log.info("%s: best val %.2f° at epoch %d, |ORT − numpy| = %.1e", name, hist.best_val_deg,
                 hist.best_epoch, diff)
    best = min(results, key=lambda k: results[k]["history"]["best_val_deg"])
    summary = {"date": time.strftime("%Y-%m-%d"), "seed": seed, "best": best,
               "train_frames": len(fit), "val_frames": len(va), "val_subjects": sorted(val_subj),
               "train_subjects": sorted({int(s) for s in np.unique(fit.subject)}),
               "variants": results}
    if ship_dir is not None:
        ship_dir.mkdir(parents=True, exist_ok=True)
        if "paper" in results:
            shutil.copyfile(results["paper"]["path"], ship_dir / "ik_upper_paper.onnx")
        shutil.copyfile(results[best]["path"], ship_dir / "ik_upper.onnx")
        summary["shipped"] = {"ik_upper.onnx": best, "ik_upper_paper.onnx": "paper" if "paper" in results else None}
    (out_dir / "train_ik.json").write_text(json.dumps(summary, indent=1))
    return summary
