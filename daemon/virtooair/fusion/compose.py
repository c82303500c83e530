"""Compose the published SMPL pose from what the pipeline has for one tracker sample.

Without the upper-body stage: the ground truth carried by synthetic/mocap samples
(flagged GROUND_TRUTH per joint).  With it (``compose_upper``): the learned upper body
from the "upper" ring, re-parented onto a lower body — the sample's ground truth when it
has one, else a fallback stance under the torso (LEGS_FALLBACK); the camera legs will
replace that fallback.  A sample with neither gives a flagged fallback T-pose standing
under the headset rather than nothing.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import quat, smpl
from ..core import scalar as S
from ..native import fusion as fusion_native
from ..protocol.v1 import Flag, JointSource
from ..shm import layouts
from ..shm.ring import Record
from .pelvis import spine3_world, spine_chain


@dataclass
class ComposedPose:
    t_sample: int
    root: np.ndarray
    quats: np.ndarray  # (24, 4) float32
    src: np.ndarray  # (24,) uint8
    conf: np.ndarray  # (24,) float in [0, 1]
    flags: int
    trackers: dict[str, np.ndarray] = field(default_factory=dict)
    t_clock: int | None = None
    """The sample's time on its recorded clock (``layouts.sample_clock``); None: ``t_sample``."""

    @property
    def clock(self) -> int:
        """What the time-dependent filters run on: the recorded sample clock (a replay's
        recorded times), which is ``t_sample`` live."""
        return self.t_sample if self.t_clock is None else self.t_clock


def trackers_of(sample: Record) -> dict[str, np.ndarray]:
    out = {}
    for slot in range(3, layouts.MAX_DEVICES):
        role = int(sample["dev_role"][slot])
        if sample["dev_valid"][slot] and 0 < role < len(layouts.TRACKER_ROLES):
            out[layouts.TRACKER_ROLES[role]] = np.concatenate((sample["dev_pos"][slot], sample["dev_rot"][slot]))
    return out


def compose(sample: Record) -> ComposedPose:
    flags = int(sample["flags"])
    if sample["has_gt"]:
        return ComposedPose(
            t_sample=int(sample["t_sample"]), root=np.array(sample["gt_root"], dtype=np.float64),
            quats=quat.canonical(sample["gt_quats"]).astype(np.float32),
            src=np.full(24, JointSource.GROUND_TRUTH, np.uint8), conf=np.ones(24),
            flags=flags | Flag.GROUND_TRUTH, trackers=trackers_of(sample), t_clock=layouts.sample_clock(sample))
    # No body estimate: stand a rest pose under the headset, clearly flagged.
    q = quat.identity((24,)).astype(np.float32)
    root = np.array([0.0, smpl.PELVIS_HEIGHT, 0.0])
    if sample["dev_valid"][layouts.HMD]:
        hp = sample["dev_pos"][layouts.HMD]
        root = np.array([hp[0], smpl.PELVIS_HEIGHT, hp[2]])
    return ComposedPose(t_sample=int(sample["t_sample"]), root=root, quats=q,
                        src=np.full(24, JointSource.FALLBACK, np.uint8), conf=np.zeros(24),
                        flags=flags | Flag.DEGRADED, trackers=trackers_of(sample), t_clock=layouts.sample_clock(sample))


_J = smpl.J
_TORSO_PARENTS = (0, _J["spine1"], _J["spine2"])  # the joints whose rotations carry spine1..3


def compose_upper(sample: Record | None, upper: Record, native=None) -> ComposedPose:
    """Learned upper body (a POSE record of the upper stage) on the best lower body we have.

    The upper record's spine3 world pose is kept exactly (so head and hands stay on the
    devices); the pelvis is placed so that the lower body's torso reaches it.  Single
    quaternions are handled on floats (``core.scalar``): this runs on every published frame.
    ``native``: the compiled library (``virtooair.native.load``), None: this Python.
    """
    if native is not None:
        c = fusion_native.composer(native)
        if c(sample, upper):
            return ComposedPose(t_sample=int(upper["t_sample"]), root=c.root.copy(), quats=c.quats.copy(),
                                src=c.src.copy(), conf=c.conf.copy(), flags=int(c.ints[0]),
                                trackers=trackers_of(sample) if sample is not None and c.ints[1] else {},
                                t_clock=_clock(sample, upper))
    if not upper["valid"][_J["spine3"]]:          # the stage has no estimate (yet)
        if sample is None:
            sample = np.zeros((), layouts.TRACKER_SAMPLE)
            sample["t_sample"] = upper["t_sample"]
        pose = compose(sample)
        pose.flags |= int(upper["flags"]) | Flag.DEGRADED
        return pose
    # the upper stage's torso below spine3 is a rigid stand-in (pelvis = spine3's world
    # rotation, spine1..3 identity: ``upper_body.solver``)
    g = S.quat(upper["quats"][0])
    s3_pos, s3_rot = spine3_world(S.vec(upper["root"]), g, S.IDENTITY, S.IDENTITY, S.IDENTITY)
    flags = int(upper["flags"]) | (int(sample["flags"]) if sample is not None else 0)
    quats = quat.identity((smpl.NUM_JOINTS,))
    src = np.full(smpl.NUM_JOINTS, JointSource.FALLBACK, np.uint8)
    conf = np.zeros(smpl.NUM_JOINTS)
    if sample is not None and sample["has_gt"]:
        quats[:] = sample["gt_quats"]
        src[:] = JointSource.GROUND_TRUTH
        conf[:] = 1.0
        flags |= Flag.GROUND_TRUTH
        q0, q1, q2 = (S.normalize(S.quat(quats[j])) for j in _TORSO_PARENTS)
    else:
        # Stand upright under the torso, facing where the chest faces (the heading the
        # lower-body fusion gives the pelvis too).
        q0, q1, q2 = S.canonical(S.twist_y(s3_rot)), S.IDENTITY, S.IDENTITY
        quats[0] = q0
        flags |= Flag.LEGS_FALLBACK
    reach, g = spine_chain(q0, q1, q2, S.IDENTITY)   # g: spine2's world rotation
    root = np.subtract(s3_pos, reach)
    quats[_J["spine3"]] = S.mul(S.conj(g), s3_rot)
    v = upper["valid"].astype(bool)
    v[_J["spine3"]] = False
    quats[v] = upper["quats"][v]
    src[v] = upper["src"][v]
    conf[v] = upper["conf"][v]
    src[_J["spine3"]] = upper["src"][_J["spine3"]]
    conf[_J["spine3"]] = upper["conf"][_J["spine3"]]
    return ComposedPose(t_sample=int(upper["t_sample"]), root=root,
                        quats=quat.canonical(quat.normalize(quats)).astype(np.float32), src=src, conf=conf,
                        flags=flags, trackers=trackers_of(sample) if sample is not None else {},
                        t_clock=_clock(sample, upper))


def _clock(sample: Record | None, upper: Record) -> int | None:
    """The recorded sample clock of the sample ``upper`` was solved from (None: none, its
    ``t_sample`` then)."""
    if sample is None or int(sample["t_sample"]) != int(upper["t_sample"]):
        return None
    return layouts.sample_clock(sample)
