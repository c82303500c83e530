"""Ablation for models/ik_upper.md: a GRU upper body (recurrent state over the 30 fps headset and
controller inputs) against the frame-by-frame ensemble (issue 28 groundwork; not shipped).

    OMP_NUM_THREADS=1 PYTHONPATH=daemon .venv/bin/python models/experiments/ik_upper_gru.py [T HIDDEN EPOCHS]

The same split, mirror augmentation and world-frame inputs as `train ik`; each motion cut into
chunks of T frames overlapping by a 10-frame burn-in (no loss there; zero state per chunk), every
chunk turned by one random yaw per epoch (the whole sequence, so the motion stays a motion);
validation runs each held-out motion whole from a zero state.  Loss: the paper's geodesic angle,
spine3 ×4 as `ensemble4r`.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from virtooair.core import quat
from virtooair.training import dataset, fit, ik, losses, models, sequences
from virtooair.training.jaxenv import jax, jnp

T = int(sys.argv[1]) if len(sys.argv) > 1 else 60
HID = int(sys.argv[2]) if len(sys.argv) > 2 else 128
EPOCHS = int(sys.argv[3]) if len(sys.argv) > 3 else 30
BURN = 10
UP = np.array([0.0, 1.0, 0.0])


def per_motion(d: dataset.IKData) -> list[tuple[np.ndarray, np.ndarray]]:
    x, y = d.arrays("world")
    return [(x[d.motion == m], y[d.motion == m].astype(np.float32)) for m in np.unique(d.motion)]


def turned(d: dict[str, np.ndarray], rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Every chunk turned about +y by its own random yaw (inputs and spine3 target)."""
    c, t = d["x"].shape[:2]
    yaw = quat.from_axis_angle(UP, np.repeat(rng.uniform(-np.pi, np.pi, c), t))
    x = d["x"].reshape(c * t, -1).astype(np.float64)
    y = d["y"].reshape(c * t, 8, 4).astype(np.float64).copy()
    x[:, 0:4] = quat.canonical(quat.mul(yaw, x[:, 0:4]))
    x[:, 4:7] = quat.rotate(yaw, x[:, 4:7])
    x[:, 7:10] = quat.rotate(yaw, x[:, 7:10])
    y[:, 0] = quat.canonical(quat.mul(yaw, y[:, 0]))
    return {"x": x.reshape(c, t, -1).astype(np.float32), "y": y.reshape(c, t, 8, 4).astype(np.float32), "mask": d["mask"]}


def main() -> None:
    # one yaw per motion: the IK data set turns every frame by its own yaw (right for the frame-by-frame
    # network), which makes a sequence jump about the room from frame to frame
    data = dataset.load_cached(Path("../shared/data/cmu"), Path(".cache/ik"), fps=30.0, yaw_per="motion")
    fit_d, val_d, _ = ik.split_parts(data)
    t0 = time.time()
    d = sequences.chunks([{"x": x, "y": y} for x, y in per_motion(fit_d) + per_motion(fit_d.mirrored())],
                          T, BURN)
    val_seqs = per_motion(val_d)
    print(f"{d['x'].shape[0]} chunks of {T}, {len(val_seqs)} validation motions ({time.time() - t0:.0f} s)", flush=True)
    w = jnp.asarray(np.array([4.0, 1, 1, 1, 1, 1, 1, 1], np.float32))

    def loss(p, b, key):
        x = b["x"] + 0.02 * jax.random.normal(key, b["x"].shape)
        out, _ = models.gru_scan(p, jnp.swapaxes(x, 0, 1), jnp.zeros((x.shape[0], HID)))
        ang = losses.geodesic(models.normalise_quats(jnp.swapaxes(out, 0, 1)), b["y"])
        return jnp.sum(jnp.mean(ang * w, axis=-1) * b["mask"]) / jnp.maximum(jnp.sum(b["mask"]), 1)

    @jax.jit
    def run_seq(p, x):
        out, _ = models.gru_scan(p, x[:, None], jnp.zeros((1, HID)))
        return out[:, 0]

    def angles(p, x, y):
        return np.asarray(losses.geodesic(models.normalise_quats(run_seq(p, jnp.asarray(x))), jnp.asarray(y)))

    def val(p):
        return float(np.rad2deg(np.concatenate([angles(p, x, y) for x, y in val_seqs]).mean()))

    p0 = models.gru_init(jax.random.PRNGKey(0), 10, HID, (128,), 32, quat_outputs=8)
    best, hist = fit.fit(f"gru{HID}", p0, loss, d, fit.FitConfig(epochs=EPOCHS, lr=2e-3, batch=64), val,
                         epoch_data=lambda ep: turned(d, np.random.default_rng([0, ep, 1])))
    a = np.concatenate([angles(best, x, y) for x, y in val_seqs])
    print(f"best val {hist.best_val_deg:.2f}° at epoch {hist.best_epoch}, root {np.rad2deg(a[:, 0].mean()):.2f}°, "
          f"{models.n_params(best)} params, {hist.seconds:.0f} s; curve {[round(v, 2) for v in hist.val_deg]}")


if __name__ == "__main__":
    main()
