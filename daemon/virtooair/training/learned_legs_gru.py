"""The recurrent lower body (issue 27): a GRU whose state carries the history instead of the
window MLP's 8 device frames, run once per 90 Hz sample live (``lower_body.model``: the state
fed back).

Same samples as the window MLP (``learned_legs.motion_samples`` with the camera protocol), but
every 90 Hz sample of each motion in order (``every=1``: the live rate).  A variant without
``history`` masks the older device frames (the newest frame, the torso and the camera are the
inputs; the mask is folded into the input weights on export, so the live window's full row can be
fed as it is); the shipped ``gru256lostw`` keeps the whole window.  A variant with
``masked_stretch_s`` loses the camera for seconds at a time (``Protocol.masked_stretch_s``), as
live; with the camera masked sample by sample the state always held a camera a sample old.  Each motion is cut
into chunks (``sequences.chunks``: ``CHUNK`` steps with a ``BURN_IN`` of state warm-up and no
loss); validation runs each whole validation motion from a zero state, as the fusion starts.

Loss, weights, residual targets and noise as the window MLP (``learned_legs.loss_fn``, the
position loss too when the variant has one), per step, plus the contact head's cross-entropy.
Exported by ``export.gru_step_model`` with this model's head (``learned_legs.head_nodes``):
``inputs`` (1, N_INPUTS) and ``state`` (1, H) → ``outputs`` (1, N_OUTPUTS) and ``state_out``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx

from ..learned_legs import features as F
from . import dataset, export, fit, models, sequences
from . import learned_legs as L
from .jaxenv import jax, jnp
from .losses import distances, geodesic

CHUNK = 128          # 1.4 s at 90 Hz
BURN_IN = 32         # 0.36 s of state warm-up per chunk (the first chunk of a motion starts at zero, as live)
BATCH = 64


def motion_sequences(data: dataset.IKData, seed: int, passes: int, residual: bool,
                     proto: L.Protocol | None = None) -> list[dict[str, np.ndarray]]:
    """Per motion and camera draw (seeded as ``learned_legs.build_samples``): the 90 Hz inputs
    ``x``, targets ``q`` (residual ones for a residual model), heights ``h``, contacts ``c``."""
    out = []
    for p in range(passes):
        for m in np.unique(data.motion):
            sel = data.motion == m
            rng = np.random.default_rng([seed, p, int(m)])
            x, q, h, c = L.motion_samples(data.root[sel], data.local[sel], rng, proto or L.Protocol(), every=1)
            s = L.Samples(x, q, h, c, np.zeros(len(x), np.int16))
            out.append({"x": x, "q": L._targets(s, residual).astype(np.float32), "h": h.astype(np.float32),
                        "c": c})
    return out


def loss_fn(variant: L.Variant, mask: np.ndarray) -> fit.LossFn:
    """``learned_legs.loss_fn`` per step of a chunk, averaged over the steps ``sequences.MASK`` scores."""
    w = jnp.asarray(L._norm_weights(variant.weights))
    noise = np.zeros(F.N_INPUTS, np.float32)
    noise[:F.WINDOW * F.DEVICE_FEATURES] = variant.input_noise * mask[:F.WINDOW * F.DEVICE_FEATURES]
    mask_j = jnp.asarray(mask)
    hid = variant.recurrent
    nq = 4 * F.N_QUATS

    def loss(p: dict, b: fit.Batch, key: jax.Array) -> jax.Array:
        x = b["x"] * mask_j
        if variant.input_noise > 0:
            x = x + noise * jax.random.normal(key, x.shape, jnp.float32)
        out, _ = models.gru_scan(p, jnp.swapaxes(x, 0, 1), jnp.zeros((x.shape[0], hid), jnp.float32))
        out = jnp.swapaxes(out, 0, 1)                                    # (B, T, N_OUTPUTS)
        pred = models.normalise_quats(out[..., :nq])
        ang = geodesic(pred, b["q"])
        dh = out[..., F.HEIGHT_COLUMN] - b["h"]
        lg = out[..., F.CONTACT_COLUMN:]
        bce = jnp.mean(jnp.maximum(lg, 0.0) - lg * b["c"] + jnp.log1p(jnp.exp(-jnp.abs(lg))), axis=-1)
        per = jnp.mean(ang * w, axis=-1) + L.HEIGHT_WEIGHT * dh * dh + variant.contact_weight * bce
        if variant.position_weight > 0:
            pa, ta = L.absolute_rotations(pred, b["q"], b["x"], variant.residual)
            per = per + variant.position_weight * jnp.mean(distances(L.leg_positions(pa), L.leg_positions(ta)), -1)
        m = b[sequences.MASK]
        return jnp.sum(per * m) / jnp.maximum(jnp.sum(m), 1.0)
    return loss


def _run_sequence(hid: int):
    @jax.jit
    def run(p: dict, x: jax.Array) -> jax.Array:
        out, _ = models.gru_scan(p, x[:, None], jnp.zeros((1, hid), jnp.float32))
        return out[:, 0]
    return run


def sequence_angles(params: dict, seqs: list[dict[str, np.ndarray]], mask: np.ndarray,
                    hid: int) -> list[np.ndarray]:
    """Per sequence, the angle (rad, (T, 9)) of every step's rotations against its targets, the
    whole sequence run from a zero state."""
    run = _run_sequence(hid)
    out = []
    nq = 4 * F.N_QUATS
    for s in seqs:
        y = run(params, jnp.asarray(s["x"] * mask))
        out.append(np.asarray(geodesic(models.normalise_quats(y[:, :nq]), jnp.asarray(s["q"]))))
    return out


def train(variant: L.Variant, fit_seqs: list[dict[str, np.ndarray]], val_seqs: list[dict[str, np.ndarray]],
          seed: int = 0, epochs: int | None = None, progress: bool = True, checkpoint: Path | None = None,
          resume: bool = False) -> tuple[dict, fit.History]:
    """(numpy parameters of the best validation epoch, the input mask folded into ``Wx``; history)."""
    mask = L.input_mask(variant)
    hid = variant.recurrent
    data = sequences.chunks(fit_seqs, CHUNK, BURN_IN)
    cfg = fit.FitConfig(epochs or variant.epochs, variant.lr, variant.batch, variant.weight_decay, seed)
    p0 = models.gru_init(jax.random.PRNGKey(seed), F.N_INPUTS, hid, variant.hidden, F.N_OUTPUTS,
                         quat_outputs=F.N_QUATS)

    def validate(p: dict) -> float:
        a = np.concatenate([v.ravel() for v in sequence_angles(p, val_seqs, mask, hid)])
        return float(np.rad2deg(a.mean()))

    best, hist = fit.fit(variant.name, p0, loss_fn(variant, mask), data, cfg, validate, checkpoint=checkpoint,
                         resume=resume, progress=progress)
    params = models.to_numpy(best)
    params["Wx"] = params["Wx"] * mask[:, None]
    return params, hist


def split_deg(params: dict, val_seqs: list[dict[str, np.ndarray]], hid: int) -> tuple[float | None, float | None]:
    """(mean angle (°) of the validation steps with the camera, of those without)."""
    cam_sum = cam_n = dev_sum = dev_n = 0.0
    ones = np.ones(F.N_INPUTS, np.float32)
    for s, a in zip(val_seqs, sequence_angles(params, val_seqs, ones, hid), strict=True):
        c = s["x"][:, F.CAMERA_OFFSET] > 0
        cam_sum, cam_n = cam_sum + float(a[c].sum()), cam_n + a[c].size
        dev_sum, dev_n = dev_sum + float(a[~c].sum()), dev_n + a[~c].size
    return (float(np.rad2deg(cam_sum / cam_n)) if cam_n else None,
            float(np.rad2deg(dev_sum / dev_n)) if dev_n else None)


def contact_scores(params: dict, val_seqs: list[dict[str, np.ndarray]], hid: int) -> dict[str, float]:
    """``learned_legs.contact_scores`` of the contact head over the validation sequences."""
    run = _run_sequence(hid)
    p = np.concatenate([np.asarray(jax.nn.sigmoid(run(params, jnp.asarray(s["x"]))[:, F.CONTACT_COLUMN:]))
                        for s in val_seqs])
    c = np.concatenate([s["c"] for s in val_seqs])
    return L.contact_agreement(p, c)


def to_onnx(params: dict, residual: bool, metadata: dict[str, object] | None = None) -> onnx.ModelProto:
    """The one-step graph: ``inputs`` + ``state`` → ``outputs`` + ``state_out``."""
    return export.gru_step_model(params, F.N_QUATS, L.GRAPH_NAME, L._metadata(metadata), "outputs",
                                 head_nodes=lambda raw, out: L.head_nodes(raw, out, residual))


def max_difference(params: dict, residual: bool, path: Path, seq: np.ndarray) -> float:
    """|onnxruntime − JAX| over one sequence (T, N_INPUTS) run step by step through the exported
    graph (its state fed back) and by ``models.gru_scan``, on the final outputs and the state."""
    from ..learned_legs.model import LowerBodyModel
    model = LowerBodyModel(path, warmup=0)          # the file loads as the fusion loads it
    hid = int(np.asarray(params["Wh"]).shape[0])
    h = np.zeros((1, hid), np.float32)
    ys, hs = [], []
    for x in np.asarray(seq, np.float32):
        y, h = model.step(x[None], h)
        ys.append(y[0])
        hs.append(h[0])
    xj = jnp.asarray(np.asarray(seq, np.float32))
    raw, _ = models.gru_scan(params, xj[:, None], jnp.zeros((1, hid), jnp.float32))
    ref = np.asarray(L.finish_outputs(raw[:, 0], xj, residual))
    states = []
    hj = jnp.zeros((1, hid), jnp.float32)
    for t in range(len(seq)):
        hj = models.gru_cell(params, xj[t:t + 1], hj)
        states.append(np.asarray(hj)[0])
    return float(max(np.max(np.abs(np.array(ys) - ref)), np.max(np.abs(np.array(hs) - np.array(states)))))
