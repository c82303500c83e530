"""JAX for the trainer, set up to be reproducible and to share the machine.

Imported before anything touches ``jax``: it pins XLA's CPU backend to one thread (no
Eigen thread pool, one intra-op thread) and to the CPU platform.  One thread is what makes
a training run bit-reproducible on one machine — a multi-threaded matrix product splits
its sums by the pool's size and timing — and it keeps a training run from fighting the
test suite for the two cores of the CI machine.  ``VIRTOOAIR_TRAIN_THREADS`` > 1 lifts the
pin (faster on a big machine, no longer byte-for-byte).
"""
from __future__ import annotations

import os

_THREADS = max(1, int(os.environ.get("VIRTOOAIR_TRAIN_THREADS", "1") or "1"))
if _THREADS == 1:
    _flags = os.environ.get("XLA_FLAGS", "")
    for flag in ("--xla_cpu_multi_thread_eigen=false", "intra_op_parallelism_threads=1"):
        if flag.split("=")[0] not in _flags:
            _flags = f"{_flags} {flag}".strip()
    os.environ["XLA_FLAGS"] = _flags
os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("OMP_NUM_THREADS", str(_THREADS))

try:
    import jax
    import jax.numpy as jnp
    import optax
except ImportError as e:    # pragma: no cover - the message is the point
    raise ImportError("training needs the [train] extra (jax, optax, onnx): "
                      "pip install -e 'daemon[train]' (make train installs it)") from e

jax.config.update("jax_default_matmul_precision", "highest")

THREADS = _THREADS
__all__ = ["jax", "jnp", "optax", "THREADS"]
