"""The upper-body IK network: its variants, their training on JAX (``training.fit``), and
`virtooair train ik` (data → variants → ONNX → checks → best-on-validation shipped).

World-frame variants see a fresh random yaw per frame every epoch (paper §3.2.1 draws
one per frame; redrawing costs nothing and multiplies the data); heading-frame inputs
are yaw-free by construction.  Loss: the paper's eq. 1, the geodesic angle of the 8
output rotations (``losses.geodesic``).
"""
from __future__ import annotations

import hashlib
import json
import logging
import shutil
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..core import quat
from ..ik import ccd
from ..upper_body.features import N_INPUTS, TARGET_JOINTS, InputFrame, default_arm_span
from . import body, dataset, export, fit, models, swivel
from .jaxenv import jax, jnp
from .losses import geodesic
from .mlp import MLP, combine
from .split import SplitFile, frames_with, motion_roles

log = logging.getLogger(__name__)
ORT_TOLERANCE = 1e-5
BODY_SEED = 7           # the training bodies' seed (``Variant.body_spread``; eval ik --scaled draws with 0)

_UP = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class Variant:
    name: str
    hidden: tuple[int, ...]
    frame: InputFrame
    epochs: int = 60
    lr: float = 2e-3
    batch: int = 256
    weight_decay: float = 0.0      # decoupled (AdamW), per step, times lr
    input_noise: float = 0.0       # std of Gaussian noise on the inputs while training
    description: str = ""
    window: int = 1                # frames of inputs (1 = frame by frame; see features.stack_window)
    window_step: int = 1           # data frames between them (at the dataset's fps)
    members: int = 1               # > 1: an ensemble of that many seeds, exported as one MLP
    root_weight: float = 1.0       # weight of spine3's angle in the loss (the others weigh 1)
    out_scale: float = 0.1         # initial scale of the output layer (see models.mlp_init)
    hands: bool = False            # the controllers' rotations as inputs too (features.build_inputs)
    body_spread: float = 0.0       # > 0: the fitted frames once more on bodies scaled ±this per limb

    def __post_init__(self) -> None:
        if self.window > 1 and self.frame != "heading":
            raise ValueError(f"{self.name}: temporal windows need the heading input frame")
        if self.window > 1 and self.hands:
            raise ValueError(f"{self.name}: temporal windows take the paper's inputs only")


VARIANTS: dict[str, Variant] = {
    "paper": Variant("paper", (32, 32), "world", description="paper-exact: 10 → 32 → 32 → 32, world frame"),
    "paper-heading": Variant("paper-heading", (32, 32), "heading",
                             description="paper size, headset yaw removed from the inputs"),
    "wide": Variant("wide", (128, 128, 128), "heading", epochs=20, lr=1e-3, weight_decay=0.05, input_noise=0.02,
                    description="10 → 128 → 128 → 128 → 32, heading frame, weight decay + input noise"),
    "mid": Variant("mid", (64, 64), "heading", input_noise=0.01,
                   description="10 → 64 → 64 → 32, heading frame, input noise"),
    "temporal3": Variant("temporal3", (64, 64), "heading", epochs=30, weight_decay=0.05, input_noise=0.04,
                         window=3, window_step=3,
                         description="AvatarPoser-style window: inputs of now, −0.1 s, −0.2 s at 30 fps "
                                     "(30 → 64 → 64 → 32), heading frame, weight decay + input noise"),
    "world64": Variant("world64", (64, 64), "world", epochs=40, input_noise=0.02,
                       description="10 → 64 → 64 → 32, world frame (yaw redrawn every epoch), input noise"),
    "world128": Variant("world128", (128, 128), "world", epochs=30, lr=1e-3, weight_decay=0.05, input_noise=0.02,
                        description="10 → 128 → 128 → 32, world frame, weight decay + input noise"),
    "ensemble4": Variant("ensemble4", (64, 64), "world", epochs=40, input_noise=0.02, members=4,
                         description="4 × world64 (seeds 0–3) averaged, exported as one 10 → 256 → 256 → 32 MLP "
                                     "(block-diagonal middle layer)"),
    "ensemble4r": Variant("ensemble4r", (64, 64), "world", epochs=40, input_noise=0.02, members=4, root_weight=4.0,
                          description="ensemble4 with spine3's angle weighted ×4 in the loss (the chest turns the "
                                      "whole avatar)"),
    "ensemble4rh": Variant("ensemble4rh", (64, 64), "world", epochs=40, input_noise=0.02, members=4, root_weight=4.0,
                           hands=True,
                           description="ensemble4r that also sees the controllers' rotations (22 → 256 → 256 → 32): "
                                       "the hands say where the chest faces (issue 28)"),
    "ensemble4rhb": Variant("ensemble4rhb", (64, 64), "world", epochs=40, input_noise=0.02, members=4, root_weight=4.0,
                            hands=True, body_spread=0.15,
                            description="ensemble4rh trained on the default body and as many frames on bodies "
                                        "scaled ±15 % per limb (one per motion): people of other proportions "
                                        "(measured, not in make train: models/ik_upper.md)"),
    "deep96h": Variant("deep96h", (96, 96, 96), "world", epochs=60, input_noise=0.02, root_weight=4.0, hands=True,
                       description="one 22 → 96 → 96 → 96 → 32 network with the hands, 60 epochs: deeper instead of "
                                   "an ensemble (a third of ensemble4rh's weights; measured, not in make train: "
                                   "models/ik_upper.md)"),
}



History = fit.History


def yaw_augment(x: np.ndarray, y: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Turn world-frame samples about +y by fresh random angles (inputs and spine3 target)."""
    yaw = quat.from_axis_angle(_UP, rng.uniform(-np.pi, np.pi, size=x.shape[0]))
    xo = x.astype(np.float64).copy()
    xo[:, 0:4] = quat.canonical(quat.mul(yaw, xo[:, 0:4]))
    xo[:, 4:7] = quat.rotate(yaw, xo[:, 4:7])
    xo[:, 7:10] = quat.rotate(yaw, xo[:, 7:10])
    if x.shape[1] > N_INPUTS:                      # the hands' 6D: four column vectors, turned alike
        xo[:, N_INPUTS:] = quat.rotate(yaw[:, None, :], xo[:, N_INPUTS:].reshape(-1, 4, 3)).reshape(-1, 12)
    yo = y.copy()
    yo[:, 0] = quat.canonical(quat.mul(yaw, y[:, 0]))
    return xo.astype(np.float32), yo.astype(np.float32)


def _angles(params: list[dict], x: jax.Array, y: jax.Array) -> jax.Array:
    """(N, 8) geodesic angles (rad) of the network's rotations against targets."""
    return geodesic(models.normalise_quats(models.mlp(params, x)), y)


_angles_jit = jax.jit(_angles)


def evaluate_deg(net: MLP | list[dict], x: np.ndarray | jax.Array, y: np.ndarray | jax.Array,
                 chunk: int = 16384) -> float:
    """Mean angle (°) over all outputs and samples."""
    params = net.params() if isinstance(net, MLP) else net
    total = 0.0
    for i in range(0, x.shape[0], chunk):
        total += float(jnp.sum(_angles_jit(params, jnp.asarray(x[i:i + chunk], jnp.float32),
                                           jnp.asarray(y[i:i + chunk], jnp.float32))))
    return float(np.rad2deg(total / (x.shape[0] * y.shape[1])))


def loss_fn(variant: Variant) -> fit.LossFn:
    """The paper's loss: mean geodesic angle of the 8 rotations (spine3's weighted by
    ``root_weight``), on inputs with Gaussian noise of std ``input_noise``."""
    w = np.ones(len(TARGET_JOINTS), np.float32)
    w[0] = variant.root_weight

    def loss(params: list[dict], batch: fit.Batch, key: jax.Array) -> jax.Array:
        x = batch["x"]
        if variant.input_noise > 0:
            x = x + variant.input_noise * jax.random.normal(key, x.shape, jnp.float32)
        return jnp.mean(_angles(params, x, batch["y"]) * w)
    return loss


def train(variant: Variant, x: np.ndarray, y: np.ndarray, xv: np.ndarray, yv: np.ndarray,
          seed: int = 0, epochs: int | None = None, progress: bool = True,
          checkpoint: Path | None = None, resume: bool = False) -> tuple[MLP, History]:
    """Train one variant; returns the weights of the best validation epoch (ensembles:
    each member's best epoch, members seeded ``seed``, ``seed + 1``, …)."""
    if variant.members > 1:
        return _train_ensemble(variant, x, y, xv, yv, seed, epochs, progress, checkpoint, resume)
    cfg = fit.FitConfig(epochs or variant.epochs, variant.lr, variant.batch, variant.weight_decay, seed)
    params = models.mlp_init(jax.random.PRNGKey(seed), (x.shape[1], *variant.hidden, 4 * y.shape[1]),
                             quat_outputs=y.shape[1], out_scale=variant.out_scale)
    x32, y32 = np.asarray(x, np.float32), np.asarray(y, np.float32)
    xv32, yv32 = jnp.asarray(xv, jnp.float32), jnp.asarray(yv, jnp.float32)

    def epoch_data(ep: int) -> dict[str, np.ndarray]:
        # a fresh yaw per frame and epoch (seeded by the epoch: resumable)
        xe, ye = yaw_augment(x32, y32, np.random.default_rng([seed, ep, 1]))
        return {"x": xe, "y": ye}

    best, hist = fit.fit(variant.name, params, loss_fn(variant), {"x": x32, "y": y32}, cfg,
                         lambda p: evaluate_deg(p, xv32, yv32),
                         epoch_data=epoch_data if variant.frame == "world" else None,
                         checkpoint=checkpoint, resume=resume, progress=progress)
    net = MLP.from_params(best, dict(variant=variant.name, input_frame=variant.frame, hidden=list(variant.hidden),
                                     best_epoch=hist.best_epoch, val_deg=hist.best_val_deg, seed=seed))
    return net, hist


def _train_ensemble(variant: Variant, x: np.ndarray, y: np.ndarray, xv: np.ndarray, yv: np.ndarray,
                    seed: int, epochs: int | None, progress: bool, checkpoint: Path | None,
                    resume: bool) -> tuple[MLP, History]:
    """Members trained one after the other; history = the members' mean curves, best =
    the combined network's validation angle."""
    single = replace(variant, members=1)
    nets, hists = [], []
    for k in range(variant.members):
        ck = checkpoint.with_name(f"{checkpoint.stem}.m{k}.npz") if checkpoint is not None else None
        net, h = train(single, x, y, xv, yv, seed=seed + k, epochs=epochs, progress=progress,
                       checkpoint=ck, resume=resume)
        nets.append(net)
        hists.append(h)
    ref = x[np.random.default_rng(seed).choice(x.shape[0], size=min(8192, x.shape[0]), replace=False)]
    ens = combine(nets, ref)
    hist = History(variant.name, epochs=hists[0].epochs,
                   train_loss=[float(v) for v in np.mean([h.train_loss for h in hists], axis=0)],
                   val_deg=[float(v) for v in np.mean([h.val_deg for h in hists], axis=0)])
    hist.best_val_deg = evaluate_deg(ens, xv, yv)
    hist.best_epoch = int(round(np.mean([h.best_epoch for h in hists])))
    hist.seconds = float(sum(h.seconds for h in hists))
    ens.meta.update(variant=variant.name, input_frame=variant.frame, hidden=list(ens.hidden),
                    best_epoch=hist.best_epoch, val_deg=hist.best_val_deg, seed=seed,
                    members_val_deg=[h.best_val_deg for h in hists])
    if progress:
        log.info("%s: ensemble of %d: val %.2f° (members %s)", variant.name, variant.members, hist.best_val_deg,
                 ", ".join(f"{h.best_val_deg:.2f}" for h in hists))
    return ens, hist


# --- `virtooair train ik` ---------------------------------------------------------------------

def demo_reach_misses(path: Path, frames: int = 240, seed: int = 3) -> int:
    """Frames of the daemon's own synthetic motion (``sources.driver_synthetic``, what `make
    run` shows; every 4th sample of ``frames``) on which the upper-body solver with this
    model leaves a hand off its controller because the network's spine3 put it out of reach.

    A shipping gate, not a score: the validation angle picks the model, but a model that
    turns the chest of the demo so far that its arms cannot reach is not shipped (a seed
    of ensemble4 did this on 9 of 60 frames with the best validation angle of its run)."""
    from ..shm import layouts
    from ..sources.driver_synthetic import SyntheticSource
    from ..upper_body.onnx_model import IKModel
    from ..upper_body.solver import UpperBodySolver
    # the network's own chest, frame by frame: the live chest smoothing (upper_body.chest) would
    # hide a network that turns the chest out of the arms' reach, and lag is no cure for it
    solver = UpperBodySolver(IKModel(path, warmup=0), chest_tau_s=0.0)
    src = SyntheticSource(seed)
    rec = np.zeros((), layouts.TRACKER_SAMPLE)
    out = np.zeros((), layouts.POSE)
    misses = 0
    for i in range(frames):
        src.read(rec, 0)
        src.idle()
        if i % 4 == 0:
            misses += bool(solver.solve(rec, out).unreachable)
    return misses

def _compiled_ccd() -> ccd.Solve:
    """The compiled CCD where the library builds (the fit solves ~16 k frames), else Python's:
    the two agree to rounding (``tests/native``)."""
    from .. import native
    lib = native.load("auto")
    if lib is None:
        return ccd.solve
    from ..native.upper import CompiledCCD
    return CompiledCCD(lib).solve


def split(data: dataset.IKData, mirror: bool = True,
          split_file: SplitFile | None = None) -> tuple[dataset.IKData, dataset.IKData, set[int]]:
    """(fitted, validation, validation subjects); the fitted part doubled by its left/right
    mirror image unless ``mirror`` is False."""
    fit_d, va, val_subj = split_parts(data, split_file)
    return (fit_d.concat(fit_d.mirrored()) if mirror else fit_d), va, val_subj


def split_parts(data: dataset.IKData,
                split_file: SplitFile | None = None) -> tuple[dataset.IKData, dataset.IKData, set[int]]:
    """(fitted, validation, validation subjects) by ``training.split`` (CMU: subjects 31–144)."""
    roles = motion_roles(data, "train", split_file)
    fit_d, va = frames_with(data, roles, "train"), frames_with(data, roles, "validation")
    if len(fit_d) == 0 or len(va) == 0:
        raise RuntimeError(f"no {'training' if len(fit_d) == 0 else 'validation'} frames in the data "
                           "(CMU: subjects 31–144; other folders: see --split)")
    return fit_d, va, {int(s) for s in np.unique(va.subject)}


def fit_arrays(fit_d: dataset.IKData, v: Variant, mirror: bool) -> tuple[np.ndarray, np.ndarray]:
    """Training arrays; the mirror half built on its own so windows never span the join."""
    parts = [fit_d, fit_d.mirrored()] if mirror else [fit_d]
    arrays = [p.arrays(v.frame, window=v.window, step=v.window_step, hands=v.hands) for p in parts]
    if v.body_spread > 0.0:
        # each part again, one random body per motion (seeded by the part): people of other proportions
        arrays += [p.arrays(v.frame, window=v.window, step=v.window_step, hands=v.hands,
                            bodies=body.per_motion(p.motion_ids, p.motion, v.body_spread, BODY_SEED + k))
                   for k, p in enumerate(parts)]
    xs, ys = zip(*arrays, strict=True)
    return np.concatenate(xs), np.concatenate(ys)


def run(data: dataset.IKData, variants: list[str], out_dir: Path, seed: int = 0, epochs: int | None = None,
        ship_dir: Path | None = None, progress: bool = True, mirror: bool = True,
        split_file: SplitFile | None = None, resume: bool = False) -> dict:
    """Train ``variants``; write ONNX + history under ``out_dir``; copy paper and best to ``ship_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    fit_d, va, val_subj = split_parts(data, split_file)
    fps = float(data.meta.get("fps", dataset.DEFAULT_FPS))
    results: dict[str, dict] = {}
    exported: dict[str, tuple[MLP, dict]] = {}
    for name in variants:
        v = VARIANTS[name]
        x, y = fit_arrays(fit_d, v, mirror)
        xv, yv = va.arrays(v.frame, window=v.window, step=v.window_step, hands=v.hands)
        net, hist = train(v, x, y, xv, yv, seed=seed, epochs=epochs, progress=progress,
                          checkpoint=out_dir / f"ckpt_ik_{name}.npz", resume=resume)
        meta = {"variant": name, "input_frame": v.frame, "hidden": list(v.hidden), "seed": seed,
                "epochs": hist.epochs[-1], "best_epoch": hist.best_epoch,
                "val_mean_angle_deg": round(hist.best_val_deg, 4),
                "arm_span_default_m": round(default_arm_span(), 6),
                "data_key": data.meta.get("key", ""), "data_fps": fps, "mirror": mirror,
                "window": v.window, "window_dt_s": round(v.window_step / fps, 6) if v.window > 1 else 0.0,
                "producer": "virtooair train ik (jax)"}
        if v.hands:
            meta["inputs"] = "hands"       # absent: the paper's 10 (the files before issue 28's hands)
        path = export.save(net, out_dir / f"ik_upper_{name}.onnx", meta)
        exported[name] = (net, meta)
        diff = export.max_difference(net, path, xv[:4096])
        if diff > ORT_TOLERANCE:
            raise RuntimeError(f"{path}: onnxruntime differs from JAX by {diff:.2e} > {ORT_TOLERANCE}")
        results[name] = {"path": str(path), "history": hist.to_json(), "ort_max_diff": diff,
                         "params": net.n_params(), "description": v.description,
                         "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
                         "variant": {k: (list(val) if isinstance(val, tuple) else val)
                                     for k, val in v.__dict__.items()}}
        log.info("%s: best val %.2f° at epoch %d, |ORT − JAX| = %.1e, %.0f s", name, hist.best_val_deg,
                 hist.best_epoch, diff, hist.seconds)
    for name in results:
        results[name]["demo_reach_misses"] = demo_reach_misses(Path(results[name]["path"]))
    # the lowest validation angle among the models that pass the demo's reach gate (all fail: the lowest)
    gated = [k for k in results if results[k]["demo_reach_misses"] == 0] or list(results)
    best = min(gated, key=lambda k: results[k]["history"]["best_val_deg"])
    if VARIANTS[best].window == 1:
        # the shipped network carries the arms' swivel fitted to its own errors (training.swivel)
        weights, frames = swivel.fit_network(Path(results[best]["path"]), fit_d, _compiled_ccd())
        net, meta = exported[best]
        path = export.save(net, Path(results[best]["path"]), dict(meta, arm_swivel=swivel.to_metadata(weights, frames)))
        results[best]["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
        results[best]["swivel_frames"] = frames
    sources = sorted({str(m.get("source", "")) for m in data.meta.get("motions", [])} - {""})
    summary = {"date": time.strftime("%Y-%m-%d"), "seed": seed, "best": best, "fps": fps, "mirror": mirror,
               "data": sources, "split_file": str(split_file.path) if split_file and split_file.path else None,
               "train_frames": len(fit_d) * (2 if mirror else 1), "val_frames": len(va),
               "val_subjects": sorted(val_subj),
               "train_subjects": sorted({int(s) for s in np.unique(fit_d.subject)}),
               "variants": results}
    if ship_dir is not None:
        ship_dir.mkdir(parents=True, exist_ok=True)
        if "paper" in results:
            shutil.copyfile(results["paper"]["path"], ship_dir / "ik_upper_paper.onnx")
        shutil.copyfile(results[best]["path"], ship_dir / "ik_upper.onnx")
        summary["shipped"] = {"ik_upper.onnx": best, "ik_upper_paper.onnx": "paper" if "paper" in results else None}
    (out_dir / "train_ik.json").write_text(json.dumps(summary, indent=1))
    return summary
