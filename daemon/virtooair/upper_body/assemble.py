"""Network outputs + tracked devices → SMPL upper body (the paper's assembly, §3.3).

spine3 world rotation from the network (turned back by the heading), local neck /
collar / shoulder / elbow rotations from the network; head rotation from the headset
and wrist rotations from the controllers (``core.rig`` offsets); spine3 position walked
back from the headset through the head and neck offsets.  ``refine`` then runs CCD so
the wrists sit exactly on the controllers and the head joint on the headset.

What the legs allow (``limit_spine3``): the network's spine3 rotation, walked back from the
headset, puts spine3 higher the more it leans, and the pelvis hung below it (upright with
the chest's heading, the spine bent in thirds: the fusion's torso) higher still; a lean the
body cannot have (typically when the controllers are out of reach and the network
extrapolates) would lift that pelvis above what the legs reach from the floor, and the
feet would float.  Above ``pelvis_max_y`` the lean is taken back toward upright (same
heading, the head still exactly on the headset) just far enough; when even upright is too
high (the head itself is high: a jump, tiptoes) the headset wins and the pelvis stays as
low as the head allows.

The bones solved on (``Skeleton``): the default body's (``DEFAULT_SKELETON``, today's
constants) or a calibrated user's (``skeleton``: ``core.body_scale`` from arm span and head
height) — the neck and head offsets that place spine3 under the headset and the arm chains
CCD bends, so the hands reach the controllers with the user's own arm lengths.  The torso
below spine3 (the hung pelvis of ``limit_spine3``, the record's rigid stand-in) stays the
default one: that is the fusion's torso, which re-parents spine3 onto the lower body.

Single frames (the live stage, the evaluation) take scalar paths (``scalar``, float
tuples: same formulas as ``core.quat``/``core.rig``, ~10× less numpy overhead); batches
go through ``core.quat``.  Tests check both agree.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Final

import numpy as np

from ..core import body_scale, fk, quat, rig, smpl
from ..core import scalar as s
from ..fusion.grounding import ANKLE_REST_HEIGHT
from ..fusion.pelvis import spine_chain, split_spine
from ..ik import ccd
from ..ik import chain as ch
from . import swivel
from .features import TARGET_INDICES, heading_scalar, spine3_to_world
from .features import heading as hmd_heading

J = smpl.J
OFF = smpl.DEFAULT_OFFSETS
EVAL_JOINTS: tuple[str, ...] = ("neck", "head", "left_collar", "right_collar", "left_shoulder",
                                "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist")
EVAL_INDICES: tuple[int, ...] = tuple(J[n] for n in EVAL_JOINTS)
ARMS = {side: ch.arm(side) for side in ("left", "right")}
NECK = ch.neck()
_ARM_IDX = {side: list(c.joints) for side, c in ARMS.items()}
_OFF_HEAD, _OFF_NECK = s.vec(OFF[J["head"]]), s.vec(OFF[J["neck"]])
_HMD_POS, _HMD_ROT_INV = s.vec(rig.HEAD_TO_HMD_POS), s.conj(s.quat(rig.HEAD_TO_HMD_ROT))
_CTRL = {side: (s.vec(rig.WRIST_TO_CONTROLLER_POS[side]), s.conj(s.quat(rig.WRIST_TO_CONTROLLER_ROT[side])))
         for side in ("left", "right")}


@dataclass(frozen=True)
class Skeleton:
    """The bones one solve runs on: the chains CCD bends and the head/neck offsets that walk
    spine3 back from the headset (``s.Vec``), for ``scale`` (``core.body_scale``)."""
    scale: body_scale.BodyScale
    neck: ch.Chain
    arms: dict[str, ch.Chain]
    off_head: s.Vec
    off_neck: s.Vec

    @property
    def offsets(self) -> np.ndarray:
        """(24, 3) rest offsets of the whole scaled body."""
        return body_scale.offsets(self.scale)


DEFAULT_SKELETON: Final[Skeleton] = Skeleton(body_scale.DEFAULT, NECK, ARMS, _OFF_HEAD, _OFF_NECK)
"""The default body: the module constants themselves, so an uncalibrated solve is today's to the bit."""


@lru_cache(maxsize=16)
def skeleton(scale: body_scale.BodyScale) -> Skeleton:
    """The skeleton of a body scale (built once per scale: a user's calibration changes rarely)."""
    if scale.is_default:
        return DEFAULT_SKELETON
    off = body_scale.offsets(scale)
    return Skeleton(scale, ch.neck(off), {side: ch.arm(side, off) for side in ("left", "right")},
                    s.vec(off[J["head"]]), s.vec(off[J["neck"]]))


def _detach1(dev_pos: s.Vec, dev_rot: s.Quat, off_pos: s.Vec, off_rot_inv: s.Quat) -> tuple[np.ndarray, np.ndarray]:
    """``rig.detach`` for one device on tuples."""
    jrot = s.normalize(s.mul(dev_rot, off_rot_inv))
    return np.array(s.sub(dev_pos, s.rotate(jrot, off_pos))), np.array(jrot)


@dataclass
class Targets:
    """Joint poses implied by the devices (exact given the rig offsets)."""

    head_pos: np.ndarray
    head_rot: np.ndarray
    wrist_pos: dict[str, np.ndarray]
    wrist_rot: dict[str, np.ndarray]
    heading: np.ndarray                   # the headset's heading (features.heading): the swivel's frame


def device_targets(hmd_pos: np.ndarray, hmd_rot: np.ndarray, ctrl_pos: np.ndarray, ctrl_rot: np.ndarray) -> Targets:
    """ctrl_pos (2, 3) / ctrl_rot (2, 4): left then right (works on batches too)."""
    if np.shape(hmd_pos) == (3,):
        cp, cr = np.asarray(ctrl_pos, dtype=np.float64).tolist(), np.asarray(ctrl_rot, dtype=np.float64).tolist()
        hp1, hr1 = _detach1(s.vec(np.asarray(hmd_pos, dtype=np.float64)), s.quat(np.asarray(hmd_rot, dtype=np.float64)),
                            _HMD_POS, _HMD_ROT_INV)
        w1 = {side: _detach1(tuple(cp[k]), tuple(cr[k]), *_CTRL[side]) for k, side in enumerate(("left", "right"))}
        return Targets(hp1, hr1, {k: v[0] for k, v in w1.items()}, {k: v[1] for k, v in w1.items()},
                       np.array(heading_scalar(s.quat(np.asarray(hmd_rot, dtype=np.float64)))))
    hp, hr = rig.detach(hmd_pos, hmd_rot, rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT)
    wp, wr = {}, {}
    for k, side in enumerate(("left", "right")):
        wp[side], wr[side] = rig.detach(ctrl_pos[..., k, :], ctrl_rot[..., k, :],
                                        rig.WRIST_TO_CONTROLLER_POS[side], rig.WRIST_TO_CONTROLLER_ROT[side])
    return Targets(hp, hr, wp, wr, hmd_heading(hmd_rot))


@dataclass
class UpperBody:
    spine3_pos: np.ndarray                 # (3,) world
    spine3_rot: np.ndarray                 # (4,) world
    local: np.ndarray                      # (24, 4) SMPL local rotations (upper body filled)
    flags: dict[str, bool] = field(default_factory=dict)   # e.g. {"left_unreachable": True}


def spine3_from_head(head_pos: np.ndarray, spine3_rot: np.ndarray, neck_local: np.ndarray,
                     sk: Skeleton = DEFAULT_SKELETON) -> np.ndarray:
    """spine3 position walked back from the head joint through neck and head offsets."""
    if np.shape(head_pos) == (3,) and np.shape(spine3_rot) == (4,) and np.shape(neck_local) == (4,):
        r = s.quat(np.asarray(spine3_rot, dtype=np.float64))
        gn = s.mul(r, s.quat(np.asarray(neck_local, dtype=np.float64)))
        neck = s.sub(s.vec(np.asarray(head_pos, dtype=np.float64)), s.rotate(gn, sk.off_head))
        return np.array(s.sub(neck, s.rotate(r, sk.off_neck)))
    g_neck = quat.mul(spine3_rot, neck_local)
    neck_pos = head_pos - quat.rotate(g_neck, np.array(sk.off_head))
    return neck_pos - quat.rotate(spine3_rot, np.array(sk.off_neck))


def _max_pelvis_height() -> float:
    """Highest pelvis of the default body above the floor with an ankle where a planted one
    stands (``fusion.grounding``) and that leg straight below its hip."""
    legs = [float(np.linalg.norm(OFF[J[f"{side}_knee"]]) + np.linalg.norm(OFF[J[f"{side}_ankle"]])
                  - OFF[J[f"{side}_hip"]][1]) for side in ("left", "right")]
    return ANKLE_REST_HEIGHT + max(legs)


PELVIS_MAX_HEIGHT: Final[float] = _max_pelvis_height()
"""m above the floor: a pelvis higher than this leaves the default body's feet in the air."""
SPINE_LENGTH: Final[float] = float(np.linalg.norm(OFF[J["spine1"]] + OFF[J["spine2"]] + OFF[J["spine3"]]))
DEFAULT_HEAD_HEIGHT: Final[float] = rig.default_head_height()
_LIMIT_STEPS = 40           # at most this many regula falsi steps on the lean (typically 3–6) ...
_LIMIT_TOL = 1e-6           # ... until the pelvis is within this (m) below the limit
_LIMIT_GAP = 1e-10          # ... or the bracket is this narrow (rad)
_LOWEST_GRID = 32           # no lean is low enough: the lowest of this many + 1 evenly spaced
_AXIS_EPS = 1e-12


def pelvis_max_y(floor_y: float, head_height: float = 0.0) -> float:
    """The highest pelvis (world y) the legs allow: the default body's, or — a taller user by
    the calibration's head height — raised by the difference of their standing spine3
    heights (never lowered: the published skeleton is the default one)."""
    scale = head_height / DEFAULT_HEAD_HEIGHT if math.isfinite(head_height) and head_height > 0.0 else 1.0
    return floor_y + PELVIS_MAX_HEIGHT + (max(1.0, scale) - 1.0) * (PELVIS_MAX_HEIGHT + SPINE_LENGTH)


def hung_pelvis_y(head_pos: s.Vec, spine3_rot: s.Quat, neck_local: s.Quat, sk: Skeleton = DEFAULT_SKELETON) -> float:
    """Height of the pelvis hung from the head joint: spine3 through the neck (local
    ``neck_local``), then the fusion's torso below it (``fusion.pelvis``: upright pelvis with
    spine3's heading, spine1..3 sharing the bend)."""
    s3y = head_pos[1] - s.rotate(spine3_rot, s.add(sk.off_neck, s.rotate(neck_local, sk.off_head)))[1]
    pelvis = s.canonical(s.twist_y(spine3_rot))
    chain, _ = spine_chain(pelvis, *split_spine(pelvis, spine3_rot))
    return s3y - chain[1]


def lowered_spine3(head_pos: s.Vec, spine3_rot: s.Quat, neck_local: s.Quat, max_y: float,
                   sk: Skeleton = DEFAULT_SKELETON) -> s.Quat | None:
    """spine3's world rotation with its lean taken back toward upright just so far that the
    pelvis hung from the head (``hung_pelvis_y``) is no higher than ``max_y``; None when it is
    not above it, or no turn toward upright lowers it.

    spine3's rotation is swing · twist_y, the swing a turn by θ about a horizontal axis a;
    the candidates are rot(a, φ) · twist for φ in [0, θ] (0: upright).  The φ meeting
    ``max_y`` (to within ``_LIMIT_TOL`` below it) is found by regula falsi between upright and
    θ; when upright is too high as well, the lowest of evenly spaced φ is taken (the head is
    where the headset is).
    """
    if hung_pelvis_y(head_pos, spine3_rot, neck_local, sk) <= max_y:
        return None
    tw = s.twist_y(spine3_rot)
    sw = s.mul(spine3_rot, s.conj(tw))                  # (x, 0, z, w): a horizontal axis
    if sw[3] < 0.0:
        sw = (-sw[0], -sw[1], -sw[2], -sw[3])
    sn = math.sqrt(sw[0] * sw[0] + sw[2] * sw[2])
    if sn < _AXIS_EPS:
        return None
    ax = (sw[0] / sn, 0.0, sw[2] / sn)
    theta = 2.0 * math.atan2(sn, sw[3])

    def at(phi: float) -> s.Quat:
        return s.normalize(s.mul(s.from_axis_angle(ax, phi), tw))

    def height(phi: float) -> float:
        return hung_pelvis_y(head_pos, at(phi), neck_local, sk)

    f_lo = height(0.0) - max_y
    if f_lo <= 0.0:
        # Illinois regula falsi on f = height − max_y, f(lo) <= 0 < f(hi): a few evaluations;
        # lo (always within the limit) is the answer once it is within _LIMIT_TOL of it.
        lo, hi, f_hi = 0.0, theta, height(theta) - max_y
        w_lo, w_hi, kept = f_lo, f_hi, 0
        for _ in range(_LIMIT_STEPS):
            if f_lo > -_LIMIT_TOL or hi - lo < _LIMIT_GAP:
                break
            x = (lo * w_hi - hi * w_lo) / (w_hi - w_lo)
            if not lo < x < hi:
                x = 0.5 * (lo + hi)
            fx = height(x) - max_y
            if fx <= 0.0:
                lo, f_lo, w_lo = x, fx, fx
                if kept == -1:
                    w_hi *= 0.5
                kept = -1
            else:
                hi, w_hi = x, fx
                if kept == 1:
                    w_lo *= 0.5
                kept = 1
        best = lo
    else:
        best, top = theta, math.inf
        for k in range(_LOWEST_GRID + 1):
            phi = theta * k / _LOWEST_GRID
            h = height(phi)
            if h < top:
                best, top = phi, h
        if best >= theta:
            return None
    return at(best)


def limit_spine3(ub: UpperBody, t: Targets, max_y: float, sk: Skeleton = DEFAULT_SKELETON) -> bool:
    """Take back a lean that lifts the hung pelvis above ``max_y`` (``lowered_spine3``) before
    the CCD: spine3's rotation and position change, the head stays on the headset.  True
    when it did."""
    head = s.vec(np.asarray(t.head_pos, dtype=np.float64))
    neck = s.quat(np.asarray(ub.local[J["neck"]], dtype=np.float64))
    r = lowered_spine3(head, s.quat(np.asarray(ub.spine3_rot, dtype=np.float64)), neck, max_y, sk)
    if r is None:
        return False
    ub.spine3_rot = np.array(r)
    ub.spine3_pos = spine3_from_head(t.head_pos, ub.spine3_rot, ub.local[J["neck"]], sk)
    return True


def from_network(q: np.ndarray, heading: np.ndarray, t: Targets, spine3_rot: np.ndarray | None = None,
                 spine3_pos: np.ndarray | None = None, sk: Skeleton = DEFAULT_SKELETON) -> UpperBody:
    """Assemble one frame; pass ``spine3_rot/pos`` to align spine3 to ground truth (paper §4)."""
    local = quat.identity((smpl.NUM_JOINTS,))
    q = np.asarray(q, dtype=np.float64)
    local[list(TARGET_INDICES[1:])] = q[1:]
    if spine3_rot is not None:
        s3 = spine3_rot
    elif np.shape(heading) == (4,):                    # spine3_to_world on tuples
        s3 = np.array(s.normalize(s.mul(s.quat(np.asarray(heading, dtype=np.float64)), s.quat(q[0]))))
    else:
        s3 = spine3_to_world(q[0], heading)
    pos = spine3_from_head(t.head_pos, s3, local[J["neck"]], sk) if spine3_pos is None else spine3_pos
    ub = UpperBody(np.asarray(pos, float), np.asarray(s3, float), local)
    finish(ub, t, sk)
    return ub


def finish(ub: UpperBody, t: Targets, sk: Skeleton = DEFAULT_SKELETON) -> UpperBody:
    """Head and wrist local rotations from the devices, given the rest of the chain
    (one frame; on tuples)."""
    loc = ub.local.tolist()
    bp, br = s.vec(np.asarray(ub.spine3_pos, dtype=np.float64)), s.quat(np.asarray(ub.spine3_rot, dtype=np.float64))
    g_neck = s.mul(br, tuple(loc[J["neck"]]))
    ub.local[J["head"]] = s.normalize(s.mul(s.conj(g_neck), s.quat(t.head_rot)))
    for side, c in sk.arms.items():
        _, rot = ch.forward_scalar(ch.scalar_chain(c), bp, br, [tuple(loc[j]) for j in _ARM_IDX[side]])
        ub.local[J[f"{side}_wrist"]] = s.normalize(s.mul(s.conj(rot[-1]), s.quat(t.wrist_rot[side])))
    return ub


def refine(ub: UpperBody, t: Targets, tol: float = ccd.DEFAULT_TOL, max_iter: int = ccd.DEFAULT_MAX_ITER,
           solve: ccd.Solve = ccd.solve, sk: Skeleton = DEFAULT_SKELETON,
           arm_swivel: float = 1.0, swivel_weights: dict[str, swivel.Weights] | None = None) -> UpperBody:
    """CCD: neck so the head joint meets the headset, each arm so the wrist meets its controller
    (``solve``: ``ccd.solve`` or the compiled one), on ``sk``'s bones; then each arm turned about
    its shoulder → wrist line by ``arm_swivel`` × the learned swivel (``upper_body.swivel``:
    ``swivel_weights``, the network's fitted ones, ``IKModel.swivel``; None: the plain hand
    vote, ``swivel.HAND_VOTE``; ``arm_swivel`` 0 = CCD's arm as it is)."""
    weights = swivel.HAND_VOTE if swivel_weights is None else swivel_weights
    r = solve(sk.neck, ub.spine3_pos, ub.spine3_rot, ub.local[[J["neck"]]], t.head_pos, tol, max_iter)
    ub.local[J["neck"]] = r.local[0]
    bp, br = s.vec(np.asarray(ub.spine3_pos, dtype=np.float64)), s.quat(np.asarray(ub.spine3_rot, dtype=np.float64))
    for side, c in sk.arms.items():
        idx = list(c.joints)
        r = solve(c, ub.spine3_pos, ub.spine3_rot, ub.local[idx], t.wrist_pos[side], tol, max_iter)
        ub.local[idx] = r.local
        if arm_swivel > 0.0:
            ub.local[idx[1]] = swivel.turn(ch.scalar_chain(c), bp, br, [s.quat(q) for q in r.local.tolist()],
                                           s.quat(np.asarray(t.wrist_rot[side], dtype=np.float64)),
                                           swivel.PRIOR[side], arm_swivel,
                                           s.quat(np.asarray(t.heading, dtype=np.float64)), weights[side])
        ub.flags[f"{side}_unreachable"] = not r.reachable
        ub.flags[f"{side}_not_converged"] = r.reachable and not r.converged
    return finish(ub, t, sk)


def upper_fk(spine3_pos: np.ndarray, spine3_rot: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Batched joint positions (…, 24, 3) with spine3 placed at the given world pose
    (pelvis/spine1/spine2 set so FK lands spine3 there; only its subtree is meaningful)."""
    loc = np.array(local, dtype=np.float64, copy=True)
    loc[..., 0, :] = spine3_rot
    loc[..., [J["spine1"], J["spine2"], J["spine3"]], :] = quat.identity()
    lift = OFF[J["spine1"]] + OFF[J["spine2"]] + OFF[J["spine3"]]
    root = spine3_pos - quat.rotate(spine3_rot, lift)
    gpos, _ = fk.forward_kinematics(root, loc)
    return gpos
