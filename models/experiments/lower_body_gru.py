"""Ablation for models/lower_body.md: a GRU lower body (recurrent state instead of the 8-frame
device window) on the same samples as `train legs` (issue 27 groundwork; not shipped: the fusion
runs the window MLP).

    OMP_NUM_THREADS=1 PYTHONPATH=daemon .venv/bin/python models/experiments/lower_body_gru.py [T HIDDEN EPOCHS]

Sequences: every motion's 45 Hz samples (every 2nd 90 Hz sample, as `train legs`), the older
device frames masked (the state carries the history), cut into chunks of T steps overlapping by
the 16-step burn-in (no loss there; the state starts at zero per chunk); validation runs each
whole validation motion from a zero state.  Loss, targets (residual), weights, noise, AdamW and
schedule as residual256.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from virtooair.learned_legs import features as F
from virtooair.training import dataset, fit, ik, losses, models, sequences
from virtooair.training import learned_legs as L
from virtooair.training.jaxenv import jax, jnp

T = int(sys.argv[1]) if len(sys.argv) > 1 else 64
HID = int(sys.argv[2]) if len(sys.argv) > 2 else 256
EPOCHS = int(sys.argv[3]) if len(sys.argv) > 3 else 20
BURN = 16


def motion_sequences(d: dataset.IKData, seed: int, passes: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per motion and pass: (masked inputs, residual targets, heights), seeded as build_samples."""
    mask = L.input_mask(L.Variant("nohistory", (1,), history=False))
    out = []
    for p in range(passes):
        for m in np.unique(d.motion):
            sel = d.motion == m
            rng = np.random.default_rng([seed, p, int(m)])
            x, q, h, c = L.motion_samples(d.root[sel], d.local[sel], rng, L.Protocol(), 2)
            s = L.Samples(x, q, h, c, np.zeros(len(x), np.int16))
            out.append((x * mask, L.residual_targets(s).astype(np.float32), h.astype(np.float32)))
    return out


def main() -> None:
    data = L.load_data([Path("../shared/data/cmu")], Path(".cache/ik"))
    fit_d, val_d, _ = ik.split_parts(data)
    t0 = time.time()
    train_seqs = motion_sequences(fit_d, 0, 2) + motion_sequences(fit_d.mirrored(), 500, 2)
    val_seqs = motion_sequences(val_d, 1000, 1)
    d = sequences.chunks([{"x": x, "q": q, "h": h} for x, q, h in train_seqs], T, BURN)
    print(f"{len(train_seqs)} training sequences → {d['x'].shape[0]} chunks, {len(val_seqs)} validation "
          f"({time.time() - t0:.0f} s)", flush=True)
    w = jnp.asarray(L._norm_weights(L.Variant("r", (1,)).weights))
    noise = np.zeros(F.N_INPUTS, np.float32)
    noise[:F.DEVICE_FEATURES] = 0.02
    nq = 4 * F.N_QUATS

    def loss(p, b, key):
        x = b["x"] + noise * jax.random.normal(key, b["x"].shape)
        out, _ = models.gru_scan(p, jnp.swapaxes(x, 0, 1), jnp.zeros((x.shape[0], HID)))
        out = jnp.swapaxes(out, 0, 1)
        ang = losses.geodesic(models.normalise_quats(out[..., :nq]), b["q"])
        dh = out[..., nq] - b["h"]
        per = jnp.mean(ang * w, axis=-1) + L.HEIGHT_WEIGHT * dh * dh
        return jnp.sum(per * b["mask"]) / jnp.maximum(jnp.sum(b["mask"]), 1)

    @jax.jit
    def run_seq(p, x):
        out, _ = models.gru_scan(p, x[:, None], jnp.zeros((1, HID)))
        return out[:, 0]

    def angles(p, x, q):
        out = np.asarray(run_seq(p, jnp.asarray(x)))
        return np.asarray(losses.geodesic(models.normalise_quats(jnp.asarray(out[:, :nq])), jnp.asarray(q)))

    def val(p):
        a = np.concatenate([angles(p, x, q).ravel() for x, q, _ in val_seqs])
        return float(np.rad2deg(a.mean()))

    p0 = models.gru_init(jax.random.PRNGKey(0), F.N_INPUTS, HID, (256,), F.N_OUTPUTS, quat_outputs=F.N_QUATS)
    best, hist = fit.fit(f"gru{HID}", p0, loss, d, fit.FitConfig(epochs=EPOCHS, lr=2e-3, batch=64, weight_decay=0.05),
                         val)
    cam_sum = cam_n = dev_sum = dev_n = 0.0
    for x, q, _ in val_seqs:
        a = angles(best, x, q)
        c = x[:, F.CAMERA_OFFSET] > 0
        cam_sum += a[c].sum()
        cam_n += a[c].size
        dev_sum += a[~c].sum()
        dev_n += a[~c].size
    print(f"best val {hist.best_val_deg:.2f}° at epoch {hist.best_epoch} (camera {np.rad2deg(cam_sum / cam_n):.2f}°, "
          f"devices only {np.rad2deg(dev_sum / dev_n):.2f}°), {models.n_params(best)} params, "
          f"{hist.seconds:.0f} s; curve {[round(v, 2) for v in hist.val_deg]}")


if __name__ == "__main__":
    main()
