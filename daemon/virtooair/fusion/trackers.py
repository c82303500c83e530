"""Vive trackers drive joints: a hip tracker places and orients the pelvis, foot trackers
place the ankles and feet (the knees by two-bone IK).

Each tracker is rigidly mounted on one joint (``ROLE_JOINT``); its mounting — the
tracker's pose in that joint's frame — comes from the T-pose calibration
(``tpose_offsets``, stored with the calibration file) or, without one, from a typical
mounting (``DEFAULT_OFFSETS``: belt clip at the back, strap on the instep).  The joint's
pose is then ``core.rig.detach`` of the tracker's.

A tracker's weight rises to 1 within ``blend_s`` while it tracks and falls back to 0
within ``blend_s`` when it stops (invalid, NaN, non-unit rotation, absent from the
sample): the joint moves from its last tracked pose to what the rest of the fusion gives,
never snapping either way.  The state lives in ``TrackerState`` (part of
``fusion.lower_body.FusionState``).

``role_problems`` says when a tracker's assigned role does not fit where it is (doctor,
calibration).
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..core import fk, quat, rig, smpl
from ..core import scalar as S
from . import one_euro
from .grounding import _bent_locals, _leg, _two_bone

J = smpl.J
ROLE_JOINT: dict[str, int] = {"hip": 0, "left_foot": J["left_ankle"], "right_foot": J["right_ankle"]}
"""Tracker roles that drive a joint, and the joint each is mounted on."""
FOOT_SIDE = {"left_foot": "left", "right_foot": "right"}
BLEND_S = 0.3
SMOOTHING = one_euro.Params()
"""The One-Euro filter on each tracked joint (``fusion.one_euro``; chosen in ``models/lower_body.md``,
trackers): a Vive tracker's jitter of a millimetre or two, shown as is on a planted foot, is
what the foot-speed and jitter scores see."""
_RY180 = (0.0, 1.0, 0.0, 0.0)


@dataclass(frozen=True)
class Offset:
    """A tracker's pose in the frame of the joint it is mounted on (m, quaternion x y z w)."""
    pos: S.Vec
    rot: S.Quat

    def to_dict(self) -> dict:
        return {"pos": [round(v, 5) for v in self.pos], "rot": [round(v, 6) for v in self.rot]}

    @classmethod
    def from_dict(cls, d: Mapping) -> Offset:
        """From a calibration file's entry; a ValueError says what is wrong."""
        try:
            pos, rot = S.vec(float(v) for v in d["pos"]), S.quat(float(v) for v in d["rot"])
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"tracker offset {d!r}: needs pos [x, y, z] and rot [x, y, z, w] ({e})") from None
        if len(pos) != 3 or len(rot) != 4 or not all(map(math.isfinite, pos + rot)):
            raise ValueError(f"tracker offset {d!r}: needs 3 finite pos and 4 finite rot values")
        if S.norm(pos) > 0.5 or abs(math.sqrt(sum(v * v for v in rot)) - 1.0) > 1e-2:
            raise ValueError(f"tracker offset {d!r}: more than 0.5 m from its joint or not a unit rotation")
        return cls(pos, S.normalize(rot))


# Typical mounting, in the joint's rest frame (SMPL: +z forward, +x left, y up): the hip
# tracker on a belt at the small of the back, the foot trackers strapped on the instep;
# their own frames turned 180 degrees about y (as core.rig's devices are).
DEFAULT_OFFSETS: dict[str, Offset] = {
    "hip": Offset((0.0, 0.03, -0.13), _RY180),
    "left_foot": Offset((0.0, -0.01, 0.08), _RY180),
    "right_foot": Offset((0.0, -0.01, 0.08), _RY180),
}


def joint_from_tracker(t: np.ndarray, off: Offset) -> tuple[S.Vec, S.Quat] | None:
    """The joint's world pose from a tracker pose (x y z qx qy qz qw), or None when the
    pose is not usable (non-finite, rotation far from unit length)."""
    v = [float(x) for x in np.asarray(t, dtype=np.float64).ravel()[:7]]
    if len(v) != 7 or not all(map(math.isfinite, v)):
        return None
    r = (v[3], v[4], v[5], v[6])
    n = math.sqrt(sum(x * x for x in r))
    if abs(n - 1.0) > 0.05:
        return None
    jrot = S.normalize(S.mul((r[0] / n, r[1] / n, r[2] / n, r[3] / n), S.conj(off.rot)))
    return S.sub((v[0], v[1], v[2]), S.rotate(jrot, off.pos)), jrot


@dataclass
class RoleTrack:
    """One driving tracker as the fusion has it."""
    weight: float = 0.0              # 0 = the rest of the fusion, 1 = the tracker
    pos: S.Vec | None = None         # the joint's last tracked world position ...
    rot: S.Quat | None = None        # ... and rotation (held while the weight falls)
    filt: one_euro.PoseFilter | None = None   # the joint pose's One-Euro filter (None: restarts)


@dataclass
class TrackerState:
    roles: dict[str, RoleTrack] = dataclasses.field(default_factory=lambda: {r: RoleTrack() for r in ROLE_JOINT})
    t: int | None = None             # sample time of the last update

    def copy(self) -> TrackerState:
        return TrackerState({k: dataclasses.replace(v) for k, v in self.roles.items()}, self.t)


class TrackerFusion:
    """Per frame: ``update`` with the sample's trackers, then ``hip`` (the pelvis to blend
    toward) and, after grounding, ``place_feet``."""

    def __init__(self, offsets: Mapping[str, Offset] | None = None, blend_s: float = BLEND_S,
                 bone_offsets: np.ndarray = smpl.DEFAULT_OFFSETS,
                 smoothing: one_euro.Params | None = SMOOTHING) -> None:
        """``smoothing``: the One-Euro filter on each tracked joint's pose (None: as measured)."""
        self.offsets = {**DEFAULT_OFFSETS, **(offsets or {})}
        self.blend_s = blend_s
        self.smoothing = smoothing
        self._off = [S.vec(o) for o in np.asarray(bone_offsets, dtype=np.float64)]
        self.state = TrackerState()

    def engaged(self, trackers: Mapping[str, np.ndarray]) -> bool:
        """A driving tracker is in the sample or one is still blending out."""
        return any(r in trackers for r in ROLE_JOINT) or any(rt.weight > 0 for rt in self.state.roles.values())

    def update(self, t_ns: int, trackers: Mapping[str, np.ndarray]) -> None:
        st = self.state
        dt = 0.0 if st.t is None else max(0.0, (t_ns - st.t) * 1e-9)
        st.t = t_ns
        step = dt / self.blend_s if self.blend_s > 0 else 1.0
        for role, rt in st.roles.items():
            got = trackers.get(role)
            pose = joint_from_tracker(got, self.offsets[role]) if got is not None else None
            if pose is None:
                rt.weight = max(0.0, rt.weight - step)
                rt.filt = None
                continue
            if self.smoothing is not None:
                rt.filt = one_euro.step(rt.filt, t_ns, *pose, self.smoothing)
                pose = rt.filt.pos, rt.filt.rot
            rt.pos, rt.rot = pose
            rt.weight = min(1.0, rt.weight + step)

    def weight(self, role: str) -> float:
        return self.state.roles[role].weight

    def hip(self) -> tuple[float, S.Vec, S.Quat] | None:
        """(weight, pelvis position, pelvis rotation) while the hip tracker has a say."""
        rt = self.state.roles["hip"]
        if rt.weight <= 0 or rt.pos is None or rt.rot is None:
            return None
        return rt.weight, rt.pos, rt.rot

    def place_feet(self, root: np.ndarray, quats: np.ndarray, src: np.ndarray, conf: np.ndarray,
                   tracker_src: int) -> np.ndarray:
        """Local rotations (24, 4) with each tracked ankle moved toward its tracker by its
        weight (knee by two-bone IK, bending toward where the pelvis and the foot face) and
        the ankle turned as the tracker;
        ``src`` / ``conf`` of a leg mostly driven by its tracker are set in place."""
        roles = [(r, rt.weight, rt.pos, rt.rot) for r, rt in self.state.roles.items()
                 if r in FOOT_SIDE and rt.weight > 0 and rt.pos is not None and rt.rot is not None]
        if not roles:
            return quats
        out = np.array(quats, dtype=np.float64, copy=True)
        q = [S.normalize(S.quat(r)) for r in out.tolist()]
        off = self._off
        r0 = S.vec(root)
        pelvis = q[0]
        for role, w, t_pos, t_rot in roles:
            s = FOOT_SIDE[role]
            hip, knee, ankle = (J[f"{s}_{n}"] for n in ("hip", "knee", "ankle"))
            leg = _leg(q, r0, off, hip, knee, ankle)
            target = S.add(S.scale(leg.p_ankle, 1.0 - w), S.scale(t_pos, w))
            g_target = t_rot if w >= 1.0 else S.slerp_q(leg.g_ankle, t_rot, w)
            # the knee bends toward where the body and the tracked foot face (the incoming
            # leg may be a straight stance leg, whose own bend side says nothing), turning
            # from the incoming knee's side with the weight so a fading tracker ends on it
            facing = S.add(S.rotate(pelvis, (0.0, 0.0, 1.0)), S.rotate(g_target, (0.0, 0.0, 1.0)))
            pole = S.add(S.scale(S.unit(S.sub(leg.p_knee, leg.p_hip)), 1.0 - w), S.scale(S.unit(facing), w))
            k_new, a_new, _ = _two_bone(leg.p_hip, leg.p_knee, leg.p_ankle, target, facing, pole)
            out[hip], out[knee], out[ankle] = _bent_locals(pelvis, leg, k_new, a_new, g_target)
            if w >= 0.5:
                for j in (hip, knee, ankle, J[f"{s}_foot"]):
                    src[j] = tracker_src
            for j in (knee, ankle, J[f"{s}_foot"]):
                conf[j] = max(float(conf[j]), w)
        return quat.canonical(out)


# ---- calibration ---------------------------------------------------------------------
def tpose_body(hmd_pos: np.ndarray, hmd_rot: np.ndarray, floor_y: float = 0.0,
               bone_offsets: np.ndarray = smpl.DEFAULT_OFFSETS) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions (24, 3) and rotations (24, 4) of the default skeleton in a
    T-pose, feet on the floor, facing and under the headset."""
    head_rot = quat.mul(np.asarray(hmd_rot, float), quat.conj(rig.HEAD_TO_HMD_ROT))
    heading = np.array(S.canonical(S.twist_y(S.quat(quat.normalize(head_rot)))))
    local = quat.identity((24,))
    local[0] = heading
    root = np.array([0.0, floor_y + smpl.PELVIS_HEIGHT, 0.0])
    gpos, grot = fk.forward_kinematics(root, local, bone_offsets)
    hp, _ = rig.attach(gpos[J["head"]], grot[J["head"]], rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT)
    shift = np.asarray(hmd_pos, float) - hp
    shift[1] = 0.0
    return gpos + shift, grot


def tpose_offsets(hmd_pos: np.ndarray, hmd_rot: np.ndarray, trackers: Mapping[str, np.ndarray],
                  floor_y: float = 0.0) -> dict[str, Offset]:
    """Each driving tracker's mounting, measured in a T-pose: its pose (x y z qx qy qz qw)
    relative to the joint it is on, the body being the default skeleton under the headset."""
    gpos, grot = tpose_body(hmd_pos, hmd_rot, floor_y)
    out = {}
    for role, t in trackers.items():
        if role not in ROLE_JOINT:
            continue
        t = np.asarray(t, float)
        j = ROLE_JOINT[role]
        jr = quat.conj(grot[j])
        pos = quat.rotate(jr, t[:3] - gpos[j])
        rot = quat.canonical(quat.normalize(quat.mul(jr, quat.normalize(t[3:7]))))
        out[role] = Offset(S.vec(pos), S.quat(rot))
    return out


# Heights above the floor (m): a hip tracker sits at 0.8-1.1 m on most adults, a foot
# tracker below 0.25 m when standing; the bounds leave room for crouching and short users.
HIP_MIN_HEIGHT = 0.45
FOOT_MAX_HEIGHT = 0.40
SIDE_MARGIN = 0.03


def role_problems(hmd_pos: np.ndarray, hmd_rot: np.ndarray, trackers: Mapping[str, np.ndarray],
                  floor_y: float = 0.0) -> list[str]:
    """What looks wrong about the trackers' roles for a user standing upright (doctor,
    calibration): a hip tracker near the floor, a foot tracker at hip height, left and
    right feet swapped relative to the headset's heading.  Empty when all fit."""
    out = []
    pos = {r: np.asarray(t, float)[:3] for r, t in trackers.items() if np.all(np.isfinite(np.asarray(t, float)[:3]))}
    if "hip" in pos and pos["hip"][1] - floor_y < HIP_MIN_HEIGHT:
        out.append(f"the 'hip' tracker is {pos['hip'][1] - floor_y:.2f} m above the floor: is it a foot tracker? "
                   "check the roles in source.openvr.trackers")
    for role in FOOT_SIDE:
        if role in pos and pos[role][1] - floor_y > FOOT_MAX_HEIGHT:
            out.append(f"the '{role}' tracker is {pos[role][1] - floor_y:.2f} m above the floor: is it the hip "
                       "tracker? check the roles in source.openvr.trackers")
    # the user's left in the headset's heading: the HMD looks along its -z, so left is its -x
    left = quat.rotate(np.asarray(hmd_rot, float), np.array([-1.0, 0.0, 0.0]))
    left[1] = 0.0
    if np.linalg.norm(left) < 1e-6 or not np.all(np.isfinite(left)):
        return out
    left /= np.linalg.norm(left)
    hmd = np.asarray(hmd_pos, float)
    side = {r: float(np.dot(pos[r] - hmd, left)) for r in FOOT_SIDE if r in pos}
    swapped = ("left_foot" in side and "right_foot" in side and side["left_foot"] < side["right_foot"] - SIDE_MARGIN)
    alone = len(side) == 1 and (side.get("left_foot", 0.0) < -SIDE_MARGIN or side.get("right_foot", 0.0) > SIDE_MARGIN)
    if swapped or alone:
        out.append("the foot trackers look swapped: 'left_foot' is right of the headset's heading "
                   "(or 'right_foot' left of it); swap their roles in source.openvr.trackers")
    return out


def from_config(cfg) -> TrackerFusion:
    """The daemon's tracker fusion: the user's calibrated mountings when the calibration
    file has them (a missing or unusable file: the typical mounting; the tracking stage
    reports that file's problems)."""
    from .. import calibration as calib
    path = calib.resolve_path(cfg.calibration.file, cfg.daemon.user)
    try:
        offsets = calib.tracker_offsets(calib.load(path)) if path.exists() else {}
    except calib.CalibrationError:
        offsets = {}
    f = cfg.fusion
    smoothing = one_euro.Params(f.tracker_smoothing_hz, f.tracker_smoothing_beta) if f.tracker_smoothing_hz > 0 \
        else None
    return TrackerFusion(offsets, smoothing=smoothing)
