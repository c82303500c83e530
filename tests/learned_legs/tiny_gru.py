"""A tiny recurrent lower body trained on procedural walks (no mocap), for the stateful-model tests."""
from pathlib import Path

from virtooair.training import export
from virtooair.training import learned_legs as L
from virtooair.training import learned_legs_gru as G

from .motions import walks

HIDDEN = 16


def make(folder: Path) -> tuple[list[dict], dict, Path]:
    """(sequences, numpy parameters, the exported ONNX file)."""
    seqs = G.motion_sequences(walks(), 0, 1, residual=True)
    v = L.Variant("tinygru", (16,), epochs=2, lr=3e-3, batch=4, history=False, recurrent=HIDDEN)
    params, _ = G.train(v, seqs, seqs, progress=False)
    path = export.write(G.to_onnx(params, True, {"variant": "tinygru", "seed": 0}), folder / "lower_body_gru.onnx")
    return seqs, params, path
