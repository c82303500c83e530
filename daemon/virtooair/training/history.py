"""The training record both trainers keep: per-epoch validation and the best epoch."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field


@dataclass
class History:
    """One variant's training: the epochs done, their validation angle (degrees), the best
    epoch and its angle, and the training time; the trainers add their own curves."""
    variant: str
    epochs: list[int] = field(default_factory=list)
    val_deg: list[float] = field(default_factory=list)
    best_epoch: int = -1
    best_val_deg: float = math.inf
    seconds: float = 0.0

    def add_epoch(self, epoch: int, val_deg: float) -> bool:
        """Record an epoch's validation angle; True when it is the best so far."""
        self.epochs.append(epoch)
        self.val_deg.append(val_deg)
        if val_deg < self.best_val_deg:
            self.best_val_deg, self.best_epoch = val_deg, epoch
            return True
        return False

    def to_json(self) -> dict:
        return asdict(self)


def cosine_lr(base: float, step: int, total: int) -> float:
    """The learning rate at ``step`` of ``total``: a cosine from ``base`` down to 2 % of it."""
    return base * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * step / total)))
