"""Sequences for stateful models: whole motions cut into training chunks.

A recurrent model trained on whole motions would see one long backward pass per motion; cut
into chunks of ``length`` steps, a batch holds many motions at once.  Each chunk starts from a
zero state, so its first ``burn_in`` steps only warm the state up and carry no loss — except
in a motion's first chunk, whose zero state is the truth (the live model starts there too).
Consecutive chunks overlap by ``burn_in`` so every step of a motion is scored once.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

MASK = "mask"


def chunks(seqs: Sequence[Mapping[str, np.ndarray]], length: int, burn_in: int) -> dict[str, np.ndarray]:
    """Each sequence (arrays with time along axis 0, all the same length) cut into chunks of
    ``length`` steps overlapping by ``burn_in``; the last chunk of a sequence padded by
    repeating its last step.  Returns the stacked arrays (C, length, ...) and ``MASK``
    (C, length) float32: 1 where the loss counts (not burn-in, not padding)."""
    if not 0 <= burn_in < length:
        raise ValueError(f"burn_in must be in [0, length): {burn_in}, {length}")
    out: dict[str, list[np.ndarray]] = {}
    masks: list[np.ndarray] = []
    for seq in seqs:
        n = len(next(iter(seq.values())))
        for a in range(0, n, length - burn_in):
            b = min(n, a + length)
            warm = burn_in if a > 0 else 0
            if b - a <= warm:
                break                   # already scored by the previous chunk
            for k, v in seq.items():
                part = v[a:b]
                pad = [(0, length - (b - a))] + [(0, 0)] * (part.ndim - 1)
                out.setdefault(k, []).append(np.pad(part, pad, mode="edge"))
            m = np.zeros(length, np.float32)
            m[warm:b - a] = 1.0
            masks.append(m)
            if b == n:
                break
    res = {k: np.stack(v) for k, v in out.items()}
    res[MASK] = np.stack(masks)
    return res
