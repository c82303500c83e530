"""What the iterative baselines (FABRIK, reference CCD) share: the end effector's error,
the out-of-reach result, and the sweep loop with its stopping rule."""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import chain as ch
from ..ccd import Result


def end_error(c: ch.Chain, base_pos: np.ndarray, base_rot: np.ndarray, local: np.ndarray,
              target: np.ndarray) -> float:
    """|end effector - target| (m) of the chain posed by ``local``."""
    pos, _ = ch.forward(c, base_pos, base_rot, local)
    return float(np.linalg.norm(pos[-1] - target))


def out_of_reach(c: ch.Chain, base_pos: np.ndarray, base_rot: np.ndarray, local: np.ndarray,
                 target: np.ndarray) -> Result:
    """The result for a target beyond the chain's length: ``local`` is the straightened chain."""
    return Result(local, end_error(c, base_pos, base_rot, local, target), 0, False, False)


def sweep_until(sweep: Callable[[], float], residual: float, tol: float, max_iter: int) -> tuple[float, int]:
    """Run ``sweep`` (one pass, returns the new residual) until within ``tol`` or ``max_iter``
    passes; returns (residual, passes)."""
    it = 0
    while residual > tol and it < max_iter:
        it += 1
        residual = sweep()
    return residual, it
