"""Legs, pelvis and spine of the published pose, and feet on the floor.

Runs after ``compose`` on every frame that is not pure ground truth:

1. Camera legs (the legs ring) are aligned to the pose's sample time — the camera
   frame is older than the tracker sample, so the last two leg estimates are
   extrapolated at constant angular velocity, at most one camera interval ahead — and
   smoothed with a One-Euro filter.  Legs older than ``legs_max_age_s``, without a
   person, or below ``legs_min_confidence`` count as lost: the legs blend to a standing
   pose within ``legs_blend_s`` (and back when the person returns).
2. The pelvis stands upright with spine3's heading, and spine1..3 share the bend; the
   root moves so spine3 — hence head and hands — stays exactly where the upper body
   put it.
3. Grounding: planted feet are locked (no sliding) and no foot goes below the floor.
"""
from __future__ import annotations

import numpy as np

from ..core import fk, quat, smpl
from ..protocol.v1 import Flag, JointSource
from ..shm.ring import Ring
from .compose import ComposedPose
from .grounding import Grounding
from .one_euro import QuatOneEuro
from .spine import heading_of, split_spine
from .stance import LossBlend

LEG = np.array(smpl.LOWER_BODY)
J = smpl.J
_SPINE3 = (J["spine3"],)


class LegsTimeline:
    """The last two camera leg estimates, queried at any (later) time."""

    def __init__(self) -> None:
        self._a: tuple[int, np.ndarray] | None = None
        self._b: tuple[int, np.ndarray] | None = None

    def add(self, t_ns: int, q: np.ndarray) -> None:
        if self._b is not None and t_ns <= self._b[0]:
            return
        self._a, self._b = self._b, (t_ns, quat.normalize(q))

    def at(self, t_ns: int) -> np.ndarray | None:
        if self._b is None:
            return None
        if self._a is None or t_ns <= self._b[0]:
            return self._b[1]
        (ta, qa), (tb, qb) = self._a, self._b
        k = min((t_ns - tb) / max(tb - ta, 1), 1.0)  # never more than one interval ahead
        return quat.slerp(qb, quat.mul(quat.mul(qb, quat.conj(qa)), qb), np.full(qb.shape[:-1], k)) if k > 0 else qb


class LowerBodyFuser:
    def __init__(self, fusion_cfg, legs: Ring | None, always: bool = False) -> None:
        self.cfg = fusion_cfg
        self.legs = legs
        self.always = always  # fuse even without a legs ring (evaluation feeds push_legs)
        self.timeline = LegsTimeline()
        self.smooth = QuatOneEuro(fusion_cfg.smoothing_min_cutoff_hz, fusion_cfg.smoothing_beta)
        self.blend = LossBlend(fusion_cfg.legs_blend_s)
        self.ground = Grounding(fusion_cfg.floor_y)
        self._legs_seq = 0
        self._legs_flags = 0
        self._legs_conf = np.zeros(len(LEG))
        self._legs_t = 0
        self.new_legs_t: int | None = None
        """Capture time of a camera estimate used for the first time by the last call."""
        self._used_t = 0

    def _poll_legs(self) -> None:
        if self.legs is None:
            return
        res = self.legs.latest()
        if res is None or res.seq == self._legs_seq:
            return
        self._legs_seq = res.seq
        r = res.record
        valid = bool(r["valid"][LEG].all())
        self.push_legs(int(r["t_sample"]), r["quats"][LEG] if valid else None, r["conf"][LEG], int(r["flags"]))

    def push_legs(self, t_ns: int, legs: np.ndarray | None, conf: np.ndarray, flags: int) -> None:
        """One camera estimate (what the legs ring carries); the evaluation calls it directly."""
        self._legs_flags = flags
        if legs is not None:
            self._legs_t = t_ns
            self._legs_conf = np.array(conf, dtype=np.float64)
            self.timeline.add(t_ns, np.array(legs, dtype=np.float64))

    def __call__(self, pose: ComposedPose) -> ComposedPose:
        gt_lower = bool(np.all(pose.src[LEG] == JointSource.GROUND_TRUTH))
        if gt_lower and self.legs is None and not self.always:
            return pose  # a ground-truth body (synthetic demo, mocap replay) is already complete
        self._poll_legs()
        t = pose.t_sample
        quats = pose.quats.astype(np.float64)
        gpos0, grot0 = fk.forward_kinematics(pose.root, quats, joints=_SPINE3)
        s3_pos, s3_rot = gpos0[J["spine3"]], grot0[J["spine3"]]

        fresh = ((self.legs is not None or self.always) and self._legs_t > 0
                 and (t - self._legs_t) <= self.cfg.legs_max_age_s * 1e9
                 and self._legs_flags & Flag.PERSON_VISIBLE
                 and float(self._legs_conf.min()) >= self.cfg.legs_min_confidence)
        legs = self.smooth(self.timeline.at(t), t * 1e-9) if fresh else None
        self.new_legs_t = None
        if fresh and self._legs_t != self._used_t:
            self.new_legs_t = self._used_t = self._legs_t
        if not fresh:
            self.smooth.reset()
        shown, w = self.blend(legs, t * 1e-9)
        quats[LEG] = shown
        src, conf, flags = pose.src.copy(), pose.conf.copy(), pose.flags
        src[LEG] = JointSource.CAMERA if w < 0.5 else JointSource.FALLBACK
        conf[LEG] = (1.0 - w) * (self._legs_conf if fresh else 0.0) + w * 0.3
        flags &= ~int(Flag.GROUND_TRUTH) if not gt_lower else ~0
        flags |= self._legs_flags & int(Flag.CAMERA_OK | Flag.PERSON_VISIBLE)
        if w > 0:
            flags |= int(Flag.LEGS_FALLBACK)
        else:
            flags &= ~int(Flag.LEGS_FALLBACK)

        # pelvis upright under spine3's heading (evaluation: 16 deg mean error on CMU test
        # subjects, against 25 deg for the pelvis the camera landmarks give); spine1..3
        # share the bend.  The legs stage solves the legs relative to this same pelvis.
        pelvis = heading_of(s3_rot)
        quats[0] = pelvis
        s1, s2, s3 = split_spine(pelvis, s3_rot)
        quats[J["spine1"]], quats[J["spine2"]], quats[J["spine3"]] = s1, s2, s3
        for j in (0, J["spine1"], J["spine2"]):
            if src[j] not in (JointSource.TRACKER,):
                src[j] = JointSource.LEARNED_IK if src[J["spine3"]] != JointSource.GROUND_TRUTH else src[j]
        gpos1, _ = fk.forward_kinematics(pose.root, quats, joints=_SPINE3)
        root = np.asarray(pose.root, dtype=np.float64) + (s3_pos - gpos1[J["spine3"]])

        if self.cfg.ground_feet:
            quats, planted = self.ground(root, quats, t * 1e-9)
            if any(planted.values()):
                flags |= int(Flag.FEET_GROUNDED)
        return ComposedPose(t_sample=t, root=root, quats=quat.canonical(quats).astype(np.float32), src=src,
                            conf=conf, flags=flags, trackers=pose.trackers)
