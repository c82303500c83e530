"""The pelvis under a learned upper body: upright under the chest by default, tilted
so the hips hang where the camera sees them once it can.

The headset and the learned IK fix spine3; the pelvis is not observed by them.  The
legs stage locates the hip centre in the universe (``camera_legs.extrinsics``: the landmarks'
origin is the hip centre, the camera calibrated on the upper body); here that point,
kept as an offset from spine3 in spine3's heading frame (so it follows the user for the
40–70 ms until the next camera estimate), turns the pelvis about its own heading until
the spine chain pelvis → spine3 points from the hips to spine3.  The heading stays the
chest's (the hip line seen by the camera is 14 cm long: 16° yaw error against 9°).
Without a fresh observation the pelvis blends back to upright within ``blend_s``.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from ..core import scalar as S
from ..core import smpl
from ..native import fusion as fusion_native
from . import handover
from .grounding import _bent_locals, _Leg, _two_bone
from .handover import Step

J = smpl.J
_OFF = {j: S.vec(smpl.DEFAULT_OFFSETS[j]) for j in (J["spine1"], J["spine2"], J["spine3"])}
_HIP_MID = S.scale(S.add(S.vec(smpl.DEFAULT_OFFSETS[J["left_hip"]]), S.vec(smpl.DEFAULT_OFFSETS[J["right_hip"]])), 0.5)
MAX_TILT = math.radians(70.0)   # a bent-over user; beyond this an observation is not believed


def split_spine(pelvis: S.Quat, spine3: S.Quat) -> tuple[S.Quat, S.Quat, S.Quat]:
    """spine1..3 local rotations taking a third of the bend pelvis -> spine3 each (how a
    real spine distributes it), spine3's closing the chain exactly."""
    rel = S.mul(S.conj(pelvis), spine3)
    third = S.slerp_from_identity(rel, 1.0 / 3.0)
    return third, third, S.mul(S.conj(S.mul(third, third)), rel)


def reach_spine3(root: S.Vec, pelvis: S.Quat, s3_pos: S.Vec, s3_rot: S.Quat
                 ) -> tuple[S.Vec, tuple[S.Quat, S.Quat, S.Quat]]:
    """(root, spine1..3 local rotations) with the pelvis at ``root`` turned ``pelvis`` (a hip
    tracker's) and spine3 exactly at ``s3_pos`` / ``s3_rot`` (where the upper body put it,
    so head and hands stay on the devices): the spine bends between them (two-bone IK over
    spine1 -> spine2 -> spine3 from the spine split in thirds, its bend side kept).  Where the
    default spine cannot reach (the user's is longer or shorter), the root gives way by what
    is left, never spine3."""
    s1, s2, s3 = split_spine(pelvis, s3_rot)
    g1 = S.mul(pelvis, s1)
    g2 = S.mul(g1, s2)
    p1 = S.add(root, S.rotate(pelvis, _OFF[J["spine1"]]))
    p2 = S.add(p1, S.rotate(g1, _OFF[J["spine2"]]))
    p3 = S.add(p2, S.rotate(g2, _OFF[J["spine3"]]))
    # a straight spine compresses by rounding the back: spine2 goes backward
    back = S.rotate(pelvis, (0.0, 0.0, -1.0))
    k_new, a_new, _ = _two_bone(p1, p2, p3, s3_pos, back)
    chain = _Leg(g1, p1, g2, p2, S.mul(g2, s3), p3)
    b1, b2, b3 = _bent_locals(pelvis, chain, k_new, a_new, s3_rot)
    return S.add(root, S.sub(s3_pos, a_new)), (S.normalize(b1), S.normalize(b2), S.normalize(b3))


def spine_chain(pelvis: S.Quat, s1: S.Quat, s2: S.Quat, s3: S.Quat) -> tuple[S.Vec, S.Quat]:
    """Forward kinematics pelvis -> spine3 on floats (``core.fk`` costs ~0.1 ms per call
    on one pose): the root -> spine3 vector and spine3's global rotation."""
    g1 = S.mul(pelvis, s1)
    g2 = S.mul(g1, s2)
    v = S.add(S.add(S.rotate(pelvis, _OFF[J["spine1"]]), S.rotate(g1, _OFF[J["spine2"]])),
              S.rotate(g2, _OFF[J["spine3"]]))
    return v, S.mul(g2, s3)


def spine3_world(root: S.Vec, pelvis: S.Quat, s1: S.Quat, s2: S.Quat, s3: S.Quat) -> tuple[S.Vec, S.Quat]:
    """World position and rotation of spine3 for a root position and the torso rotations."""
    chain, rot = spine_chain(pelvis, s1, s2, s3)
    return S.add(root, chain), rot


def hips_to_spine3(pelvis: S.Quat, spine3: S.Quat) -> S.Vec:
    """World vector from the hip centre to spine3 for this pelvis (spine split in thirds)."""
    chain, _ = spine_chain(pelvis, *split_spine(pelvis, spine3))
    return S.sub(chain, S.rotate(pelvis, _HIP_MID))


def pelvis_toward(heading: S.Quat, spine3: S.Quat, up: S.Vec, iterations: int = 3) -> S.Quat:
    """Pelvis with ``heading``'s yaw whose hip → spine3 vector points along ``up``."""
    p = heading
    for _ in range(iterations):
        d = S.from_two_vectors(hips_to_spine3(p, spine3), up)
        q = S.mul(S.conj(heading), S.mul(d, p))           # in the heading frame ...
        p = S.normalize(S.mul(heading, S.mul(q, S.conj(S.twist_y(q)))))  # ... swing only
    return p


def tilt_of(p: S.Quat, heading: S.Quat) -> float:
    q = S.mul(S.conj(heading), p)
    return 2.0 * math.acos(min(1.0, abs(q[3])))


_REACH = S.norm(hips_to_spine3(S.IDENTITY, S.IDENTITY))   # hip centre -> spine3 at rest (m)


TORSO_HISTORY = 96     # torso poses kept to meet a camera capture time: ~1 s at 90 Hz


@dataclass
class PelvisState:
    torso: deque[tuple[int, S.Vec, S.Quat]] = field(default_factory=lambda: deque(maxlen=TORSO_HISTORY))
    offset: S.Vec | None = None      # hip centre - spine3, in spine3's heading frame
    t_obs: int = 0                   # capture time of the last observation
    weight: float = 0.0              # 0 = upright pelvis, 1 = camera pelvis
    t: int | None = None             # sample time of the last ``pelvis`` call
    last: S.Quat | None = None       # the last camera pelvis (blended out from)
    used: S.Vec | None = None        # the observed offset the last ``pelvis`` call showed (None: none)
    handover: tuple[Step[S.Vec], ...] = ()   # new observations' steps still fading (``fusion.handover``)

    def copy(self) -> PelvisState:
        # everything but the deque is immutable (floats, tuples)
        return PelvisState(deque(self.torso, maxlen=self.torso.maxlen), self.offset, self.t_obs, self.weight,
                           self.t, self.last, self.used, self.handover)


class CameraPelvis:
    """Per published frame: ``remember`` the torso, ``pelvis`` to get the one to show;
    per camera estimate with a hip centre: ``observe``."""

    def __init__(self, blend_s: float = 0.5, max_age_s: float = 0.25, alpha: float = 0.5, native=None,
                 handover_s: float = handover.SPAN_S) -> None:
        """``native``: the compiled library (``virtooair.native.load``) for ``pelvis_toward``,
        None: this module's Python."""
        self.blend_s, self.max_age_s, self.alpha, self.handover_s = blend_s, max_age_s, alpha, handover_s
        self.state = PelvisState()
        self._toward = pelvis_toward if native is None else fusion_native.PelvisToward(native)

    @property
    def weight(self) -> float:
        """0 = upright pelvis, 1 = camera pelvis."""
        return self.state.weight

    def remember(self, t_ns: int, spine3_pos: S.Vec, heading: S.Quat) -> None:
        self.state.torso.append((t_ns, spine3_pos, heading))

    def _torso_at(self, t_ns: int) -> tuple[S.Vec, S.Quat] | None:
        best = None
        for t, p, h in reversed(self.state.torso):
            best = (t, p, h)
            if t <= t_ns:
                break
        if best is None or abs(best[0] - t_ns) > 50_000_000:
            return None
        return best[1], best[2]

    def observe(self, t_ns: int, hip_world: S.Vec) -> None:
        """A hip centre seen by the camera at capture time ``t_ns``."""
        torso = self._torso_at(t_ns)
        if torso is None or not all(math.isfinite(v) for v in hip_world):
            return
        s3, h = torso
        st = self.state
        off = S.rotate(S.conj(h), S.sub(hip_world, s3))
        if st.offset is None or t_ns - st.t_obs > self.max_age_s * 1e9:
            st.offset = off
        else:
            a = self.alpha
            st.offset = S.add(S.scale(st.offset, 1 - a), S.scale(off, a))
        st.t_obs = t_ns

    def _shown_offset(self, t_ns: int) -> S.Vec:
        """The hip offset to use at ``t_ns``: a new observation's step from the last one is
        handed over (``fusion.handover``, ``handover_s``), as the learned legs hand over a new
        camera estimate, so the pelvis does not tilt in the camera's 30 Hz steps."""
        st = self.state
        assert st.offset is not None
        if st.offset is not st.used:
            if st.used is not None and self.handover_s > 0:
                st.handover = (*st.handover, Step(t_ns, S.sub(st.used, st.offset)))
            st.used = st.offset
        off = st.offset
        if st.handover:
            st.handover, shown = handover.live(st.handover, t_ns, self.handover_s)
            for k, d in shown:
                off = S.add(off, S.scale(d, k))
        return off

    def pelvis(self, t_ns: int, heading: S.Quat, spine3: S.Quat) -> tuple[S.Quat, bool]:
        """(pelvis to show, from the camera?) at sample time ``t_ns``."""
        st = self.state
        dt = 0.0 if st.t is None else max(0.0, (t_ns - st.t) * 1e-9)
        st.t = t_ns
        step = dt / self.blend_s if self.blend_s > 0 else 1.0
        target = None
        if st.offset is None or t_ns - st.t_obs > self.max_age_s * 1e9:
            st.used, st.handover = None, ()          # nothing shown to hand over from
        else:
            up = S.scale(S.rotate(heading, self._shown_offset(t_ns)), -1.0)
            if 0.7 * _REACH <= S.norm(up) <= 1.4 * _REACH:          # a plausible torso length
                cand = self._toward(heading, spine3, up)
                if tilt_of(cand, heading) <= MAX_TILT:
                    target = cand
        st.weight = w = min(1.0, st.weight + step) if target is not None else max(0.0, st.weight - step)
        if target is None:
            if w <= 0 or st.last is None:
                return heading, False
            return S.slerp_q(heading, st.last, w), False
        st.last = target
        return (S.slerp_q(heading, target, w) if w < 1 else target), w >= 0.5
