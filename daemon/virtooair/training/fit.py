"""The one training loop both networks use: optax AdamW, a cosine learning rate, seeded
shuffles, best-on-validation, and a checkpoint after every epoch.

An epoch is one compiled call: the shuffled batches are stacked on the host and the
optimiser steps run under ``jax.lax.scan``, so the per-step cost is the arithmetic, not
Python.  Shuffles come from ``numpy.random.default_rng([seed, epoch])`` and noise from
``jax.random.fold_in(key(seed), epoch)``: an epoch does not depend on how the run got there,
which is what lets an interrupted run resume to the same bits.

Checkpoints (``checkpoint``: an ``.npz`` path) hold the parameters, the optimiser state, the
best parameters so far and the history; they are written to a temporary file and renamed,
so a Ctrl-C (or a crash) during the write leaves the previous one intact.  Ctrl-C between
epochs raises ``Interrupted`` naming the checkpoint; ``resume=True`` continues from it.
"""
from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import history
from .jaxenv import jax, jnp, optax

Params = Any
Batch = Mapping[str, jax.Array]
LossFn = Callable[[Params, Batch, jax.Array], jax.Array]
"""(params, one batch, a PRNG key for this step) → scalar loss."""


@dataclass(frozen=True)
class FitConfig:
    epochs: int
    lr: float = 2e-3
    batch: int = 256
    weight_decay: float = 0.0      # decoupled (AdamW), per step, times the learning rate
    seed: int = 0
    final_lr_fraction: float = 0.02


@dataclass
class History(history.History):
    train_loss: list[float] = field(default_factory=list)
    extra: dict[str, list[float]] = field(default_factory=dict)


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during training; the last epoch's checkpoint is kept at ``path``."""

    def __init__(self, path: Path | None, epoch: int) -> None:
        super().__init__(f"training interrupted after epoch {epoch}" +
                         (f"; checkpoint kept at {path} (resume with --resume)" if path else ""))
        self.path, self.epoch = path, epoch


def optimizer(cfg: FitConfig, total_steps: int) -> optax.GradientTransformation:
    """AdamW (β 0.9 / 0.999, ε 1e-8), decay on weight matrices only, cosine from ``lr`` down
    to ``final_lr_fraction`` of it (``history.cosine_lr``)."""
    sched = optax.cosine_decay_schedule(cfg.lr, max(1, total_steps), alpha=cfg.final_lr_fraction)
    return optax.adamw(sched, b1=0.9, b2=0.999, eps=1e-8, weight_decay=cfg.weight_decay,
                       mask=lambda p: jax.tree_util.tree_map(lambda a: a.ndim == 2, p))


def _epoch_fn(loss_fn: LossFn, opt: optax.GradientTransformation) -> Callable:
    grad = jax.value_and_grad(loss_fn)

    @jax.jit
    def run(params: Params, state: Any, batches: Batch, key: jax.Array) -> tuple[Params, Any, jax.Array]:
        def step(carry: tuple[Params, Any], xs: tuple[jax.Array, Batch]) -> tuple[tuple[Params, Any], jax.Array]:
            p, s = carry
            i, b = xs
            loss, g = grad(p, b, jax.random.fold_in(key, i))
            updates, s = opt.update(g, s, p)
            return (optax.apply_updates(p, updates), s), loss
        n = next(iter(batches.values())).shape[0]
        (params, state), losses = jax.lax.scan(step, (params, state), (jnp.arange(n), batches))
        return params, state, jnp.mean(losses)
    return run


def _save(path: Path, params: Params, state: Any, best: Params, hist: History, epoch: int, fingerprint: str) -> None:
    leaves: dict[str, Any] = {}
    for tag, tree in (("p", params), ("s", state), ("b", best)):
        for k, leaf in enumerate(jax.tree_util.tree_leaves(tree)):
            leaves[f"{tag}{k}"] = np.asarray(leaf)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp.npz")     # per process: see dataset.load_cached
    np.savez(tmp, **leaves, meta=json.dumps({"epoch": epoch, "fingerprint": fingerprint,
                                             "history": asdict(hist)}))
    tmp.replace(path)


def load_checkpoint(path: Path, params: Params, state: Any, fingerprint: str | None = None
                    ) -> tuple[Params, Any, Params, History, int]:
    """(params, optimiser state, best params, history, epochs done) from ``path``, shaped like
    ``params`` / ``state``; a checkpoint of another run (``fingerprint``) is refused."""
    z = np.load(path, allow_pickle=False)
    meta = json.loads(str(z["meta"]))
    if fingerprint is not None and meta["fingerprint"] != fingerprint:
        raise ValueError(f"checkpoint {path} belongs to another run ({meta['fingerprint']}, expected {fingerprint})")

    def fill(tag: str, like: Any) -> Any:
        leaves, tree = jax.tree_util.tree_flatten(like)
        return jax.tree_util.tree_unflatten(tree, [jnp.asarray(z[f"{tag}{k}"]) for k in range(len(leaves))])
    h = meta["history"]
    hist = History(h.pop("variant"), **{k: v for k, v in h.items()})
    return fill("p", params), fill("s", state), fill("b", params), hist, int(meta["epoch"])


def fit(name: str, params: Params, loss_fn: LossFn, data: Mapping[str, np.ndarray], cfg: FitConfig,
        validate: Callable[[Params], float], *,
        epoch_data: Callable[[int], Mapping[str, np.ndarray]] | None = None,
        checkpoint: Path | None = None, resume: bool = False, progress: bool = True,
        after_epoch: Callable[[int, Params, History], None] | None = None) -> tuple[Params, History]:
    """Train ``params`` on ``data`` (arrays with the samples along axis 0); returns the
    parameters of the epoch with the lowest ``validate`` value (degrees, lower is better)
    and the history.  ``epoch_data(epoch)`` replaces ``data`` per epoch (augmentation drawn
    per epoch, e.g. a fresh yaw)."""
    n = int(next(iter(data.values())).shape[0])
    if n == 0:
        raise ValueError(f"{name}: no training samples")
    batch = min(cfg.batch, n)           # a data set smaller than a batch is one batch
    steps = n // batch
    opt = optimizer(cfg, cfg.epochs * steps)
    state = opt.init(params)
    run = _epoch_fn(loss_fn, opt)
    hist = History(name)
    best = params
    start = 0
    fingerprint = json.dumps({"name": name, **asdict(cfg), "n": n}, sort_keys=True)
    if resume and checkpoint is not None and checkpoint.is_file():
        params, state, best, hist, start = load_checkpoint(checkpoint, params, state, fingerprint)
    key = jax.random.PRNGKey(cfg.seed)
    t0 = time.perf_counter() - hist.seconds
    ep = start
    try:
        for ep in range(start + 1, cfg.epochs + 1):
            arrays = epoch_data(ep) if epoch_data is not None else data
            order = np.random.default_rng([cfg.seed, ep]).permutation(n)[:steps * batch]
            batches = {k: jnp.asarray(v[order].reshape((steps, batch) + v.shape[1:])) for k, v in arrays.items()}
            params, state, loss = run(params, state, batches, jax.random.fold_in(key, ep))
            val = float(validate(params))
            hist.train_loss.append(float(loss))
            if hist.add_epoch(ep, val):
                best = params
            hist.seconds = time.perf_counter() - t0
            if after_epoch is not None:
                after_epoch(ep, params, hist)
            if checkpoint is not None:
                _save(checkpoint, params, state, best, hist, ep, fingerprint)
            if progress:
                sys.stderr.write(f"[{name:>14}] epoch {ep}/{cfg.epochs} loss {float(loss):.4f} val {val:.2f}° "
                                 f"(best {hist.best_val_deg:.2f}° @ {hist.best_epoch}) {hist.seconds:5.0f}s\n")
    except KeyboardInterrupt as e:
        raise Interrupted(checkpoint if checkpoint is not None and checkpoint.is_file() else None, ep - 1) from e
    return best, hist
