"""Fit the arms' learned swivel (``upper_body.swivel``) to the network it corrects.

After CCD has put each wrist on its controller, the arm can still turn about its shoulder →
wrist line without moving the wrist; the network's guess of that swivel stays.  ``train ik``
fits, per arm, a ridge regression from the live features (``swivel.FEATURES``: the hand's vote,
the hand rotation and the arm's line in the headset's heading frame, the reach, the wrist at no
turn) to the turn that would have been best on the training people's own frames: of a grid of
turns (``GRID_DEG``), the one with the least shoulder + wrist local rotation error against the
truth (an oracle no live solve has; the regression is what is left of it from the features).
The frames are solved as the evaluation solves them (``eval ik``, paper §4: spine3 at its
true pose, the default body), through the shipped network and the same CCD, swivel off.

The weights travel inside the network's ONNX file (metadata ``arm_swivel``, read by
``IKModel.swivel``): they belong to that network's errors.  Measurements: ``models/ik_upper.md``
"The learned swivel".
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from ..core import quat, smpl
from ..core import scalar as S
from ..ik import ccd
from ..ik import chain as ch
from ..upper_body import assemble as asm
from ..upper_body import swivel
from ..upper_body.features import default_arm_span
from ..upper_body.onnx_model import IKModel
from . import body
from .dataset import IKData, virtual_vive

log = logging.getLogger(__name__)
J = smpl.J
SIDES: Final[tuple[str, str]] = ("left", "right")
STRIDE: Final[int] = 3
"""Every this-many-th training frame (30 fps data: 10 frames a second; neighbours add little)."""
GRID_DEG: Final[np.ndarray] = np.arange(-90.0, 90.0 + 1e-9, 3.0)
"""The turns (°) the best one is searched among (± ``swivel.MAX_TURN``)."""
LAMBDA: Final[float] = 10.0
"""Ridge penalty on the raw features and products (chosen on the validation people: 1, 10, 100 in the card)."""
META_KEY: Final[str] = "arm_swivel"


@dataclass
class Arm:
    """One arm's training frames after CCD (swivel off)."""
    x: np.ndarray            # (N, N_FEATURES) swivel.features
    axis: np.ndarray         # (N, 3) the shoulder → wrist line (world)
    g_collar: np.ndarray     # (N, 4) global rotations of the solved collar, shoulder, elbow and hand
    g_shoulder: np.ndarray
    g_elbow: np.ndarray
    g_hand: np.ndarray
    true_shoulder: np.ndarray   # (N, 4) the truth's local shoulder and wrist rotations
    true_wrist: np.ndarray

    def subset(self, keep: np.ndarray) -> Arm:
        return Arm(*(getattr(self, f)[keep] for f in self.__dataclass_fields__))


def solve_arms(model: IKModel, data: IKData, solve: ccd.Solve = ccd.solve,
               bodies: np.ndarray | None = None) -> dict[str, Arm]:
    """Every frame of ``data`` through the network and CCD (swivel off), as ``eval ik`` solves it;
    the arms' features and rotations.  ``bodies`` (N, 24, 3): each frame's body (rest offsets),
    its devices, arm span and calibrated skeleton as ``eval ik --scaled`` has them (None: the
    default body).  Frames whose arm has no shoulder → wrist line are left out."""
    from ..evaluation.ik import calibrated_skeletons  # here: evaluation imports training
    span: float | np.ndarray = default_arm_span()
    sks = None
    if bodies is None:
        sig = data.signals()
    else:
        sig = virtual_vive(data.root, data.local, bodies)
        span, sks = body.arm_span(bodies), calibrated_skeletons(bodies)
    x, h = model.build_inputs(sig.hmd_pos, sig.hmd_rot, sig.ctrl_pos, sig.ctrl_rot, span)
    q = model.predict(x) if model.window == 1 else None
    if q is None:
        raise ValueError("the learned swivel is fitted to frame-by-frame networks only")
    rows: dict[str, list[list]] = {side: [] for side in SIDES}
    for i in range(len(data)):
        t = asm.device_targets(sig.hmd_pos[i], sig.hmd_rot[i], sig.ctrl_pos[i], sig.ctrl_rot[i])
        sk = asm.DEFAULT_SKELETON if sks is None else sks[i]
        ub = asm.from_network(q[i], h[i], t, spine3_rot=sig.grot[i, J["spine3"]], spine3_pos=sig.gpos[i, J["spine3"]],
                              sk=sk)
        asm.refine(ub, t, solve=solve, sk=sk, arm_swivel=0.0)
        bp, br = S.vec(ub.spine3_pos), S.quat(ub.spine3_rot)
        hh = S.quat(t.heading)
        for side in SIDES:
            c = sk.arms[side]
            sc = ch.scalar_chain(c)
            local = [S.quat(ub.local[j]) for j in c.joints]
            hand = S.quat(np.asarray(t.wrist_rot[side], dtype=np.float64))
            f = swivel.features(sc, bp, br, local, hand, hh, swivel.PRIOR[side])
            if f is None:
                continue
            pos, rot = ch.forward_scalar(sc, bp, br, local)
            rows[side].append([f, S.unit(S.sub(pos[3], pos[1])), rot[0], rot[1], rot[2], hand,
                               data.local[i, J[f"{side}_shoulder"]], data.local[i, J[f"{side}_wrist"]]])
    out = {}
    for side in SIDES:
        cols = list(zip(*rows[side], strict=True))
        out[side] = Arm(*(np.array(col, dtype=np.float64) for col in cols))
    return out


def _about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    half = np.asarray(angle, dtype=np.float64)[..., None] / 2.0
    return np.concatenate([axis * np.sin(half), np.cos(half)], axis=-1)


def turned(arm: Arm, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The shoulder's and wrist's local rotations with each arm turned by ``psi`` (rad)."""
    r = _about(arm.axis, psi)
    shoulder = quat.mul(quat.conj(arm.g_collar), quat.mul(r, arm.g_shoulder))
    wrist = quat.mul(quat.conj(quat.mul(r, arm.g_elbow)), arm.g_hand)
    return shoulder, wrist


def error_deg(arm: Arm, psi: np.ndarray) -> np.ndarray:
    """(N,) shoulder + wrist local rotation error (°) with the arm turned by ``psi``."""
    shoulder, wrist = turned(arm, psi)
    return np.rad2deg(quat.geodesic_angle(shoulder, arm.true_shoulder)
                      + quat.geodesic_angle(wrist, arm.true_wrist))


def best_turn(arm: Arm, grid_deg: np.ndarray = GRID_DEG) -> np.ndarray:
    """(N,) the grid turn (rad) with the least ``error_deg`` per frame (the first of equals)."""
    best, best_err = np.zeros(len(arm.x)), np.full(len(arm.x), np.inf)
    for g in np.deg2rad(grid_deg):
        e = error_deg(arm, np.full(len(arm.x), g))
        better = e < best_err
        best[better], best_err[better] = g, e[better]
    return best


def design(arm: Arm) -> np.ndarray:
    """(N, N_WEIGHTS): the features and their products (``swivel.expand``)."""
    return swivel.expand_batch(arm.x)


def ridge(x: np.ndarray, y: np.ndarray, lam: float = LAMBDA) -> np.ndarray:
    """argmin_w |x w − y|² + lam |w|²."""
    return np.linalg.solve(x.T @ x + lam * np.eye(x.shape[1]), x.T @ y)


def predict(arm: Arm, w: np.ndarray, share: float = 1.0) -> np.ndarray:
    """The live turn (rad) of ``swivel.turn`` for these frames: share × clip(x · w)."""
    return share * np.clip(design(arm) @ np.asarray(w, dtype=np.float64), -swivel.MAX_TURN, swivel.MAX_TURN)


def fit(arms: dict[str, Arm], lam: float = LAMBDA) -> dict[str, swivel.Weights]:
    """Each arm's weights: ridge from its features to its best turn."""
    return {side: tuple(float(v) for v in ridge(design(arms[side]), best_turn(arms[side]), lam)) for side in SIDES}


def to_metadata(weights: dict[str, swivel.Weights], frames: int, lam: float = LAMBDA) -> str:
    """The ``arm_swivel`` metadata value (``IKModel`` reads it back)."""
    return json.dumps({"features": list(swivel.FEATURES), "products": "i <= j of all but the bias",
                       "left": list(weights["left"]),
                       "right": list(weights["right"]), "lambda": lam, "frames": frames,
                       "grid_deg": [float(GRID_DEG[0]), float(GRID_DEG[-1]), float(GRID_DEG[1] - GRID_DEG[0])],
                       "stride": STRIDE})


def fit_network(path: Path, data: IKData, solve: ccd.Solve = ccd.solve) -> tuple[dict[str, swivel.Weights], int]:
    """The swivel weights for the network at ``path`` from ``data`` (its training frames,
    every ``STRIDE``-th), and the number of frames fitted."""
    sub = data.subset(np.arange(len(data)) % STRIDE == 0)
    arms = solve_arms(IKModel(path, warmup=0), sub, solve)
    w = fit(arms)
    for side in SIDES:
        a = arms[side]
        log.info("swivel %s: %d frames, shoulder + wrist %.2f° → %.2f° (fitted), oracle %.2f°", side, len(a.x),
                 error_deg(a, np.zeros(len(a.x))).mean(), error_deg(a, predict(a, np.array(w[side]))).mean(),
                 error_deg(a, best_turn(a)).mean())
    return w, len(sub)
