"""A tiny recurrent lower body trained on procedural walks (no mocap), for the stateful-model tests."""
from pathlib import Path

import numpy as np
from virtooair.training import dataset, export
from virtooair.training import learned_legs as L
from virtooair.training import learned_legs_gru as G

from .motions import walk

HIDDEN = 16


def data(n_motions: int = 2, n: int = 450) -> dataset.IKData:
    parts = [walk(n, cadence_hz=0.7 + 0.4 * k, turn=0.2 * (k + 1)) for k in range(n_motions)]
    return dataset.IKData(np.concatenate([np.full(n, 40 + k, np.int16) for k in range(n_motions)]),
                          np.concatenate([np.full(n, k, np.int32) for k in range(n_motions)]),
                          np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
                          [f"{40 + k}_01" for k in range(n_motions)])


def make(folder: Path) -> tuple[list[dict], dict, Path]:
    """(sequences, numpy parameters, the exported ONNX file)."""
    seqs = G.motion_sequences(data(), 0, 1, residual=True)
    v = L.Variant("tinygru", (16,), epochs=2, lr=3e-3, batch=4, history=False, recurrent=HIDDEN)
    params, _ = G.train(v, seqs, seqs, progress=False)
    path = export.write(G.to_onnx(params, True, {"variant": "tinygru", "seed": 0}), folder / "lower_body_gru.onnx")
    return seqs, params, path
