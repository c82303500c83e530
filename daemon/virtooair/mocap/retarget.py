"""Retarget a parsed source motion onto the SMPL skeleton at its default size.

The motion is y-up already (``normalize.to_y_up``).  The reference pose is, in this
order: a frame the user names as the T-pose (``tpose_frame``); the file's leading frame
when it is a T-pose; the rest offsets (the zero pose) when they make a body; else the
file's first frame.  The zero pose makes no body in rigs with joint orients (Maya,
MotionBuilder): every bone runs along its joint's own x axis, so with all rotations zero
the whole skeleton lies on one line, and the twist between the joints' frames is
arbitrary — only a posed frame says how the rig's world joint frames sit on the body.
The reference is turned by its body frame B to face +z with its left along +x (B snapped
to the nearest axes when within 10° of them, as exported rest poses are).  A reference
that is not a T-pose (an
A-pose, bent elbows or knees, any rest pose) is first swung into SMPL's rest pose down
each limb chain — shoulder→elbow, elbow→wrist, hip→knee, knee→ankle, each turning its
whole subtree by the shortest arc onto SMPL's rest direction — which reproduces a rest
pose made by swinging joints out of a T-pose, twist included.

For every mapped SMPL joint j with source joint s(j):

1. Rest alignment: A_j = shortest arc from SMPL's rest bone direction to the source
   bone direction in the reference pose (identity for a joint without a child to aim at:
   the reference then already holds it as SMPL's rest pose does).
2. Per frame: G_j = G_src,s(j)(t) · G_src,s(j)(ref)⁻¹ · A_j carries the source's bend
   and twist; then a swing correction makes SMPL's bone point exactly along the source
   segment (intermediate source joints, e.g. extra spine links, bend that segment).
3. Pelvis and spine3 have several children: their global rotation is the frame spanned
   by the source's spine segment (exact) and the reference pose's left − right hip /
   shoulder axis turned by the source joint's own rotation.

Root translation is the source root scaled by SMPL / source leg length, so one fixed
SMPL body follows every subject (paper §3.2.1).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import fk, quat, smpl
from ..ik.geometry import align_two, angle_between, swing_to, unit
from .normalize import snap_axis
from .profiles import Resolved
from .source import MocapError, SourceMotion

J = smpl.J
# Multi-child joints: primary child and the (left, right) pair that fixes their twist.
_MULTI = {J["pelvis"]: (J["spine1"], J["left_hip"], J["right_hip"]),
          J["spine3"]: (J["neck"], J["left_shoulder"], J["right_shoulder"])}
# SMPL bones (joint, child) checked by the limb-direction test.
LIMBS: tuple[tuple[str, str], ...] = (
    ("left_hip", "left_knee"), ("right_hip", "right_knee"), ("left_knee", "left_ankle"),
    ("right_knee", "right_ankle"), ("spine3", "neck"), ("neck", "head"),
    ("left_collar", "left_shoulder"), ("right_collar", "right_shoulder"),
    ("left_shoulder", "left_elbow"), ("right_shoulder", "right_elbow"),
    ("left_elbow", "left_wrist"), ("right_elbow", "right_wrist"),
    ("left_wrist", "left_hand"), ("right_wrist", "right_hand"),
)


@dataclass
class Retargeted:
    local: np.ndarray             # (T, 24, 4) SMPL local quaternions
    root: np.ndarray              # (T, 3) pelvis position (m), SMPL default size
    fps: float
    limb_error_deg: dict[str, float] = field(default_factory=dict)    # per limb, mean over frames
    rest_align_error_deg: float = 0.0   # mean direction error before the swing correction


def _primary_child(j: int) -> int | None:
    if j in _MULTI:
        return _MULTI[j][0]
    kids = smpl.children(j)
    return kids[0] if len(kids) == 1 else None


def _direction_targets(si: list[int], ref_pos: np.ndarray) -> dict[int, int]:
    """For each SMPL joint, the descendant whose source segment gives its direction.

    Walks down the primary-child chain past SMPL joints whose source position coincides
    (zero-length source segments, e.g. ASF lowerback starts at the root).
    """
    out: dict[int, int] = {}
    for j in range(smpl.NUM_JOINTS):
        if si[j] < 0:
            continue
        c = _primary_child(j)
        while c is not None:
            if si[c] >= 0 and np.linalg.norm(ref_pos[si[c]] - ref_pos[si[j]]) > 1e-6:
                out[j] = c
                break
            c = _primary_child(c)
    return out


def source_indices(motion: SourceMotion, profile: Resolved) -> list[int]:
    return [motion.index(n) if (n := profile.source(name)) else -1 for name in smpl.JOINT_NAMES]


def is_tpose(pos: np.ndarray, si: list[int]) -> bool:
    """Arms straight and horizontal along the hip line, legs pointing down (one frame)."""
    def d(a: str, b: str) -> np.ndarray:
        return unit(pos[si[J[b]]] - pos[si[J[a]]])
    lateral = unit(pos[si[J["left_hip"]]] - pos[si[J["right_hip"]]])
    for side, sgn in (("left", 1.0), ("right", -1.0)):
        up, fore = d(f"{side}_shoulder", f"{side}_elbow"), d(f"{side}_elbow", f"{side}_wrist")
        if abs(up[1]) > np.sin(np.deg2rad(20)) or sgn * float(up @ lateral) < np.cos(np.deg2rad(30)):
            return False
        if float(up @ fore) < np.cos(np.deg2rad(25)):
            return False
        if d(f"{side}_hip", f"{side}_knee")[1] > -np.cos(np.deg2rad(25)):
            return False
    return True


# Bones whose joint has one child: in a rig with joint orients each runs along its joint's
# own x axis, so in the zero pose they all lie on one line.
_CHAIN_BONES: tuple[tuple[str, str], ...] = (
    ("spine1", "spine2"), ("spine2", "spine3"), ("neck", "head"),
    *((f"{side}_{a}", f"{side}_{b}") for side in ("left", "right")
      for a, b in (("hip", "knee"), ("knee", "ankle"), ("shoulder", "elbow"), ("elbow", "wrist"))))
_LINE_COS = np.cos(np.deg2rad(15.0))
_STANDING_COS = np.cos(np.deg2rad(30.0))


def is_line_pose(pos: np.ndarray, si: list[int]) -> bool:
    """Whether a pose lays every chain bone along one line without being a standing body
    (legs pointing away from the head): the zero pose of a rig with joint orients.  A rest
    pose with the arms hanging is a line too, but its legs point down."""
    dirs = [unit(pos[si[J[b]]] - pos[si[J[a]]]) for a, b in _CHAIN_BONES
            if si[J[a]] >= 0 and si[J[b]] >= 0 and np.linalg.norm(pos[si[J[b]]] - pos[si[J[a]]]) > 1e-9]
    if len(dirs) < 4 or any(abs(float(d @ dirs[0])) < _LINE_COS for d in dirs):
        return False
    up = unit(pos[si[J["head"]]] - pos[si[J["pelvis"]]])
    legs = [unit(pos[si[J[f"{side}_ankle"]]] - pos[si[J[f"{side}_hip"]]]) for side in ("left", "right")]
    return not all(float(d @ up) < -_STANDING_COS for d in legs)


def use_leading_tpose(motion: SourceMotion, profile: Resolved, tpose_frame: int | None = None) -> SourceMotion:
    """Set the retarget reference: frame ``tpose_frame`` when given (dropped when it is
    frame 0, as a leading T-pose is), else frame 0 if it is a T-pose (then dropped), else
    the zero pose if it makes a body, else frame 0 (kept); turned to face +z, and swung
    into SMPL's rest pose if it is not a T-pose."""
    si = source_indices(motion, profile)
    drop = False
    if tpose_frame is not None:
        if not 0 <= tpose_frame < motion.frames:
            raise MocapError(f"{motion.path}: T-pose frame {tpose_frame} is outside the file's "
                             f"{motion.frames} frames (0 = the first)")
        ref_p, ref_r = motion.positions[tpose_frame].copy(), motion.rotations[tpose_frame].copy()
        drop = tpose_frame == 0 and motion.frames >= 2
    elif motion.frames >= 2 and is_tpose(motion.positions[0], si):
        ref_p, ref_r = motion.positions[0].copy(), motion.rotations[0].copy()
        drop = True
    elif is_line_pose(motion.ref_positions, si):
        ref_p, ref_r = motion.positions[0].copy(), motion.rotations[0].copy()
        motion.notes.append("zero pose is no body (joint orients: every bone along one line): frame 0 is the "
                            "reference (pass the T-pose frame if the file has one elsewhere)")
    else:
        ref_p, ref_r = motion.ref_positions, motion.ref_rotations
    if drop:
        motion.positions = motion.positions[1:]
        motion.rotations = motion.rotations[1:]
        motion.dropped_tpose = True
    b = body_frame(ref_p, si)
    ref_p, ref_r = quat.rotate(b, ref_p), quat.mul(b, ref_r)
    if not is_tpose(ref_p, si):
        ref_p, ref_r = swing_to_rest(ref_p, ref_r, si, motion.parents)
        motion.notes.append("rest pose is not a T-pose: limbs swung into SMPL's rest pose")
    motion.ref_positions, motion.ref_rotations = ref_p, ref_r
    return motion


_SNAP_COS = np.cos(np.deg2rad(10.0))
# Limb bones whose reference direction is swung onto SMPL's rest direction, parents first.
_REST_CHAINS: tuple[tuple[str, str], ...] = tuple(
    (f"{side}_{a}", f"{side}_{b}") for side in ("left", "right")
    for a, b in (("shoulder", "elbow"), ("elbow", "wrist"), ("hip", "knee"), ("knee", "ankle")))


def body_frame(ref_p: np.ndarray, si: list[int]) -> np.ndarray:
    """Rotation turning a reference pose upright, its left (hips + shoulders) along +x."""
    up = snap_axis(ref_p[si[J["spine3"]]] - ref_p[si[J["pelvis"]]])
    lat = (ref_p[si[J["left_hip"]]] - ref_p[si[J["right_hip"]]]
           + ref_p[si[J["left_shoulder"]]] - ref_p[si[J["right_shoulder"]]])
    lat = unit(lat - (lat @ up) * up)
    near = snap_axis(lat)
    if float(lat @ near) > _SNAP_COS:
        lat = near
    return align_two(up, lat, np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]))


def _subtree(root: int, parents: tuple[int, ...]) -> list[int]:
    """``root`` and every joint below it (any joint order)."""
    inside = {root}
    grew = True
    while grew:
        grew = False
        for k, p in enumerate(parents):
            if p in inside and k not in inside:
                inside.add(k)
                grew = True
    return sorted(inside)


# A bone pointing opposite to SMPL's leaves the shortest arc's axis undefined: legs
# then fold about the lateral axis (as from a pike), arms swing about the vertical.
_FOLD_AXIS: dict[bool, np.ndarray] = {True: np.array([1.0, 0.0, 0.0]), False: np.array([0.0, 1.0, 0.0])}
_OPPOSITE_COS = np.cos(np.deg2rad(179.9))


def _swing(a: np.ndarray, b: np.ndarray, fold: np.ndarray) -> np.ndarray:
    """Shortest arc a → b, or 180° about ``fold`` (made perpendicular to a) when opposite."""
    ua, ub = unit(a), unit(b)
    if float(ua @ ub) > _OPPOSITE_COS:
        return quat.from_two_vectors(ua, ub)
    axis = fold - (fold @ ua) * ua
    if np.linalg.norm(axis) < 1e-6:
        axis = np.cross(ua, np.array([0.0, 0.0, 1.0]))
    half = quat.from_axis_angle(unit(axis), np.pi / 2)          # a quarter turn about the fold axis,
    mid = quat.rotate(half, ua)                                  # then the (now defined) shortest arc
    return quat.normalize(quat.mul(quat.from_two_vectors(mid, ub), half))


def swing_to_rest(ref_p: np.ndarray, ref_r: np.ndarray, si: list[int],
                  parents: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The reference pose with each ``_REST_CHAINS`` bone swung onto SMPL's rest direction."""
    rest = fk.rest_positions()
    p, r = ref_p.copy(), ref_r.copy()
    for a, b in _REST_CHAINS:
        sa, sb = si[J[a]], si[J[b]]
        if sa < 0 or sb < 0 or np.linalg.norm(p[sb] - p[sa]) < 1e-9:
            continue
        q = _swing(p[sb] - p[sa], rest[J[b]] - rest[J[a]], _FOLD_AXIS["hip" in a or "knee" in a])
        sub = _subtree(sa, parents)
        p[sub] = p[sa] + quat.rotate(q, p[sub] - p[sa])
        r[sub] = quat.mul(q, r[sub])
    return p, r


def _leg_length(pos: np.ndarray, idx: list[int]) -> float:
    total = 0.0
    for side in ("left", "right"):
        h, k, a = (idx[J[f"{side}_{n}"]] for n in ("hip", "knee", "ankle"))
        total += float(np.linalg.norm(pos[k] - pos[h]) + np.linalg.norm(pos[a] - pos[k]))
    return total / 2.0


def retarget(motion: SourceMotion, profile: Resolved) -> Retargeted:
    si = source_indices(motion, profile)
    for need in ("pelvis", "spine3", "left_shoulder", "right_shoulder", "left_hip", "right_hip"):
        if si[J[need]] < 0:
            raise MocapError(f"{motion.path}: profile {profile.name!r} maps no joint to SMPL {need}")
    rest = fk.rest_positions()
    ref_p, ref_r = motion.ref_positions, motion.ref_rotations
    P, G = motion.positions, motion.rotations
    T = motion.frames
    tgt = _direction_targets(si, ref_p)

    out = np.empty((T, smpl.NUM_JOINTS, 4))
    raw_err: list[np.ndarray] = []
    for j in range(smpl.NUM_JOINTS):
        p = smpl.PARENTS[j]
        s = si[j]
        if j in _MULTI and s >= 0:
            c, left, right = _MULTI[j]
            cs = tgt.get(j, c)
            # the side-to-side axis turns with the source joint itself: shoulder positions
            # also move with the collars, which would leak shrugs into spine3's twist
            lat = quat.rotate(quat.mul(G[:, s], quat.conj(ref_r[s])), ref_p[si[left]] - ref_p[si[right]])
            out[:, j] = align_two(rest[cs] - rest[j], rest[left] - rest[right], P[:, si[cs]] - P[:, s], lat)
            continue
        if s < 0:
            out[:, j] = out[:, p] if p >= 0 else quat.identity((T,))
            continue
        if j in tgt:
            c = tgt[j]
            d_rest = rest[c] - rest[j]
            a = quat.from_two_vectors(d_rest, ref_p[si[c]] - ref_p[s])
        else:
            d_rest, a = None, quat.identity()
        r0 = quat.mul(quat.mul(G[:, s], quat.conj(ref_r[s])), a)
        if d_rest is not None:
            d_src = P[:, si[c]] - P[:, s]
            raw_err.append(angle_between(quat.rotate(r0, d_rest), d_src))
            r0 = swing_to(r0, d_rest, d_src)
        out[:, j] = r0
    local = fk.local_from_global(out)
    local = quat.canonical(local)

    scale = _leg_length(rest, list(range(smpl.NUM_JOINTS))) / max(_leg_length(ref_p, si), 1e-9)
    root = P[:, si[J["pelvis"]]] * scale
    res = Retargeted(local, root, motion.fps)
    res.limb_error_deg = limb_direction_errors(res, motion, si)
    res.rest_align_error_deg = float(np.rad2deg(np.mean(np.concatenate(raw_err)))) if raw_err else 0.0
    return res


def limb_direction_errors(res: Retargeted, motion: SourceMotion, si: list[int]) -> dict[str, float]:
    """Mean angle (deg) between each SMPL limb after FK and the same source limb."""
    gpos, _ = fk.forward_kinematics(res.root, res.local)
    out: dict[str, float] = {}
    for a, b in LIMBS:
        ia, ib = J[a], J[b]
        if si[ia] < 0 or si[ib] < 0:
            continue
        src = motion.positions[:, si[ib]] - motion.positions[:, si[ia]]
        if np.linalg.norm(src, axis=-1).min() < 1e-9:
            continue
        ang = angle_between(gpos[:, ib] - gpos[:, ia], src)
        out[f"{a}->{b}"] = float(np.rad2deg(ang.mean()))
    return out
