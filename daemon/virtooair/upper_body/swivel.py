"""The arm's swivel from the hand: after CCD has put the wrist on the controller, each arm is
turned about its shoulder → wrist line toward the swivel that gives the wrist its typical
local rotation.

CCD places the wrist joint, not the arm's plane: turning the whole arm about the line from the
shoulder to the wrist keeps the wrist where it is, so the network's guess of that swivel stays,
and the network never sees the controllers' rotations.  The hand's rotation is known (the
controller's), and a wrist bends little next to what the arm can swivel: the swivel that leaves
the wrist's local rotation nearest the training people's mean (``PRIOR``) is the hand's vote ψ0,
faded out where the wrist would have to turn past ``FADE_DEG`` to reach the mean (the closed form
flips between its two solutions there; faded, the arm moves continuously).  The turn is learned:
weights fitted with the network by ``train ik`` (``training.swivel``) times ``expand(FEATURES)``
— the vote among them — clipped to ±``MAX_TURN``; a network without them turns ``SHRINK`` × ψ0
(``HAND_VOTE``).  The elbow's bend, the
wrist's position and the hand's rotation are unchanged; the shoulder's rotation changes and
the wrist's local rotation follows from the hand's (``assemble.finish``).

Closed form: with the forearm's global rotation ``G_e``, the hand's ``G_h`` and the swivel
axis ``a``, the wrist after a swivel by 2u is ``conj(G_e) (cos u − sin u a) G_h``, so its
inner product with the mean ``m`` is ``A cos u + B sin u``, largest at ``u = atan(B / A)``.
The compiled twin is ``swivel_arm`` in ``native/csrc/upper.c``.  Measurements:
``models/ik_upper.md`` "The arm's swivel from the hand".
"""
from __future__ import annotations

import math
from typing import Final

import numpy as np

from ..core import quat, smpl
from ..core import scalar as S
from ..ik import chain as ch

SHRINK = 0.25
"""The hand vote's share of ψ0 (``HAND_VOTE``: a network without fitted weights).  Chosen on the
validation people before the learned swivel: 0.25 (λ = 3 in the card)."""
FADE_DEG = 120.0
"""Beyond this turn of the wrist to the mean the swivel fades to nothing (at 180° it flips)."""
PRIOR: dict[str, S.Quat] = {
    "left": (-0.011434, -0.072084, 0.078608, 0.99423),
    "right": (-0.018568, 0.054754, -0.101652, 0.993139),
}
"""The wrists' mean local rotation (x y z w) over the CMU training subjects (31–144 without the
validation people 38, 60, 90, 120, 138; 49,021 frames at 30 fps): ``fit_prior``, checked
against the data by ``tests/upper_body/test_swivel.py``."""
FADE_COS = math.cos(math.radians(FADE_DEG) / 2.0)
"""|A| (the cosine of half the wrist's turn to the mean) below which the swivel fades."""


def fit_prior(local: np.ndarray) -> dict[str, S.Quat]:
    """``PRIOR`` from SMPL local rotations (N, 24, 4): each wrist's normalised sign-aligned mean."""
    out = {}
    for side in ("left", "right"):
        q = quat.canonical(np.asarray(local, dtype=np.float64)[:, smpl.J[f"{side}_wrist"]])
        m = quat.normalize(q.mean(axis=0))
        out[side] = (float(m[0]), float(m[1]), float(m[2]), float(m[3]))
    return out


FEATURES: Final[tuple[str, ...]] = (
    "vote", "vote_weight",                                   # the hand's vote ψ0 (rad, faded) and |A|
    "hand_xx", "hand_xy", "hand_yx", "hand_yy", "hand_zx", "hand_zy",   # hand rotation, heading frame (6D)
    "axis_x", "axis_y", "axis_z",                            # shoulder → wrist line, heading frame
    "reach",                                                 # shoulder → wrist ÷ upper arm + forearm
    "wrist_x", "wrist_y", "wrist_z",                         # the wrist's local rotation vector at no turn
    "bias")
"""What the learned swivel sees, per arm, after CCD (``features``): all of it from the devices
and the solved arm, nothing from the truth.  The heading frame is the headset's
(``features.heading``): the same whichever spine3 the solve has."""
N_FEATURES: Final[int] = len(FEATURES)
N_WEIGHTS: Final[int] = N_FEATURES + (N_FEATURES - 1) * N_FEATURES // 2
"""The learned turn is quadratic in the features: ``expand`` appends every product of two of
them but the bias (i ≤ j, row by row); a linear one left a third more error on the validation
people (card)."""
MAX_TURN: Final[float] = math.pi / 2.0
"""rad: a learned turn is clipped to this (the range its targets were searched over)."""
Weights = tuple[float, ...]
"""One arm's swivel weights (``N_WEIGHTS``): turn ψ = weights · expand(features) (rad)."""
HAND_VOTE: Final[dict[str, Weights]] = {side: (SHRINK,) + (0.0,) * (N_WEIGHTS - 1) for side in ("left", "right")}
"""The weights of the plain hand vote: ``SHRINK`` of ψ0 — for a network that carries no
fitted swivel (``onnx_model.IKModel.swivel``; ``ik_upper_paper.onnx``)."""


def _vote(sc: ch.ScalarChain, base_pos: S.Vec, base_rot: S.Quat, local: list[S.Quat], hand_rot: S.Quat,
          prior: S.Quat) -> tuple[float, float, S.Vec, list[S.Vec], list[S.Quat], S.Quat] | None:
    """(ψ0, |A|, axis, joint positions, global rotations, wrist at no turn) of the arm; None when
    the shoulder and wrist coincide (no axis)."""
    pos, rot = ch.forward_scalar(sc, base_pos, base_rot, local)
    d = S.sub(pos[3], pos[1])
    n = S.norm(d)
    if not n > 1e-9:
        return None
    a = S.scale(d, 1.0 / n)
    inv_e = S.conj(rot[2])
    x0 = S.mul(inv_e, hand_rot)
    x1 = S.mul(inv_e, S.mul((-a[0], -a[1], -a[2], 0.0), hand_rot))
    A = x0[0] * prior[0] + x0[1] * prior[1] + x0[2] * prior[2] + x0[3] * prior[3]
    B = x1[0] * prior[0] + x1[1] * prior[1] + x1[2] * prior[2] + x1[3] * prior[3]
    fade = min(1.0, abs(A) / FADE_COS)
    sign = 1.0 if A >= 0.0 else -1.0      # atan(B / A): the solution within a quarter turn
    return 2.0 * fade * math.atan2(sign * B, sign * A), abs(A), a, pos, rot, x0


def _features(v: tuple[float, float, S.Vec, list[S.Vec], list[S.Quat], S.Quat], hand_rot: S.Quat,
              heading: S.Quat) -> tuple[float, ...]:
    psi0, w, a, pos, _, x0 = v
    hc = S.conj(heading)
    h = S.mul(hc, hand_rot)
    c0, c1 = S.rotate(h, (1.0, 0.0, 0.0)), S.rotate(h, (0.0, 1.0, 0.0))
    ax = S.rotate(hc, a)
    span = S.dist(pos[1], pos[2]) + S.dist(pos[2], pos[3])
    reach = S.dist(pos[1], pos[3]) / span if span > 1e-9 else 0.0
    r = S.to_rotvec(x0)
    return (psi0, w, c0[0], c1[0], c0[1], c1[1], c0[2], c1[2], ax[0], ax[1], ax[2], reach, r[0], r[1], r[2], 1.0)


def expand(x: tuple[float, ...]) -> tuple[float, ...]:
    """``x`` (``FEATURES``) and its pairwise products but the bias's: ``N_WEIGHTS`` values."""
    n = N_FEATURES - 1
    return x + tuple(x[i] * x[j] for i in range(n) for j in range(i, n))


def expand_batch(x: np.ndarray) -> np.ndarray:
    """``expand`` of (N, N_FEATURES) rows."""
    z = np.asarray(x, dtype=np.float64)[:, :-1]
    i, j = np.triu_indices(z.shape[1])
    return np.concatenate([x, z[:, i] * z[:, j]], axis=1)


def features(sc: ch.ScalarChain, base_pos: S.Vec, base_rot: S.Quat, local: list[S.Quat], hand_rot: S.Quat,
             heading: S.Quat, prior: S.Quat) -> tuple[float, ...] | None:
    """``FEATURES`` of the arm ``local`` (collar, shoulder, elbow) on chain ``sc`` from spine3's
    ``base_pos`` / ``base_rot``, the hand's global rotation and the headset's heading; None
    when the arm has no shoulder → wrist line."""
    v = _vote(sc, base_pos, base_rot, local, hand_rot, prior)
    return None if v is None else _features(v, hand_rot, heading)


def turn(sc: ch.ScalarChain, base_pos: S.Vec, base_rot: S.Quat, local: list[S.Quat], hand_rot: S.Quat,
         prior: S.Quat, shrink: float = SHRINK, heading: S.Quat = S.IDENTITY,
         weights: Weights | None = None) -> S.Quat:
    """The shoulder's new local rotation for the arm ``local`` (collar, shoulder, elbow) on
    chain ``sc`` from ``base_pos`` / ``base_rot`` (spine3), the hand's global rotation
    ``hand_rot`` and the wrist's mean local rotation ``prior``: turned by ``shrink`` × ψ, ψ the
    hand's vote ψ0 (``weights`` None) or the learned ψ = ``weights`` · ``expand(features)`` (within
    ±``MAX_TURN``; the features need the headset's ``heading``).  ``shrink`` 0: unchanged."""
    if shrink <= 0.0:
        return local[1]
    v = _vote(sc, base_pos, base_rot, local, hand_rot, prior)
    if v is None:
        return local[1]
    if weights is None:
        psi = v[0]
    else:
        x = expand(_features(v, hand_rot, heading))
        psi = 0.0
        for w, f in zip(weights, x, strict=True):      # in order, as the compiled twin sums
            psi += w * f
        psi = max(-MAX_TURN, min(MAX_TURN, psi))
    a, rot = v[2], v[4]
    u = 0.5 * shrink * psi
    r = (a[0] * math.sin(u), a[1] * math.sin(u), a[2] * math.sin(u), math.cos(u))
    return S.normalize(S.mul(S.conj(rot[0]), S.mul(r, rot[1])))
