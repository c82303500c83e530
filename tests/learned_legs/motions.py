"""Procedural motions for the lower-body tests (no mocap needed)."""
import numpy as np

from virtooair.core import quat
from virtooair.core.smpl import J
from virtooair.training import dataset


def walk(n: int = 720, fps: float = 90.0, cadence_hz: float = 0.9, turn: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """(root (n, 3), local (n, 24, 4)): hips swing, knees bend in the swing phase, the
    body bobs and turns slowly."""
    t = np.arange(n) / fps
    local = quat.identity((n, 24))
    ph = 2 * np.pi * cadence_hz * t
    for side, sgn in (("left", 1.0), ("right", -1.0)):
        local[:, J[f"{side}_hip"]] = quat.from_axis_angle([1.0, 0, 0], -0.45 * sgn * np.sin(ph))
        local[:, J[f"{side}_knee"]] = quat.from_axis_angle([1.0, 0, 0], 0.6 * np.clip(sgn * np.sin(ph + 1.2), 0, None))
        local[:, J[f"{side}_shoulder"]] = quat.from_axis_angle([1.0, 0, 0], 0.3 * sgn * np.sin(ph))
    local[:, 0] = quat.from_axis_angle([0, 1.0, 0], turn * t)
    root = np.stack((0.1 * np.sin(0.3 * t), 0.95 + 0.02 * np.sin(2 * ph), 0.2 * t), axis=-1)
    return root, local


def walks(n_motions: int = 2, n: int = 450) -> dataset.IKData:
    """``n_motions`` walks of ``n`` frames (other cadences and turns) as one training data set."""
    parts = [walk(n, cadence_hz=0.7 + 0.4 * k, turn=0.2 * (k + 1)) for k in range(n_motions)]
    return dataset.IKData(np.concatenate([np.full(n, 40 + k, np.int16) for k in range(n_motions)]),
                          np.concatenate([np.full(n, k, np.int32) for k in range(n_motions)]),
                          np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
                          [f"{40 + k}_01" for k in range(n_motions)])
