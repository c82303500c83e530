"""Legs, pelvis and spine of the published pose, and feet on the floor.

Runs after ``compose`` on every frame that is not pure ground truth:

1. Camera legs (the legs ring) are smoothed and brought to the pose's sample time by
   an alpha-beta filter (``fusion.predict``): the camera frame is older than the
   tracker sample, so the filtered rotation is extrapolated at the filtered angular
   velocity.  Legs older than ``legs_max_age_s`` or without a person count as lost;
   a joint below ``legs_min_confidence`` counts as lost on its own: lost joints blend
   to a standing pose within ``legs_blend_s`` (and back when they return).
2. The pelvis stands upright with spine3's heading, tilted toward where the camera
   sees the hips (``fusion.pelvis``), and spine1..3 share the bend; the
   root moves so spine3 — hence head and hands — stays exactly where the upper body
   put it.
3. Contacts drive the feet (``fusion.grounding``): a planted foot is pinned to its floor
   point (blended in / out within 100 ms), no foot goes below the floor.

Vive trackers (``fusion.trackers``) override what they measure: a hip tracker the pelvis
(position and rotation; the spine then bends from it to spine3, which stays where the upper
body put it, so head and hands stay on the devices: ``pelvis.reach_spine3``) and foot trackers the
ankles and feet, after grounding (knees by two-bone IK); a tracker that stops tracking
blends its joints back to the path above within 0.3 s.

Several cameras (several legs rings): each camera's newest estimate is kept and the
views are combined per joint into the one estimate step 1 takes (``fusion.views``);
one camera is read exactly as before.

With ``[lower_body] enabled`` the learned lower body (``fusion.learned_legs``) gives the
legs of step 1 and the pelvis of step 2 where the camera does not place it; without its
model, frames keep today's path and are flagged DEGRADED.

With the compiled library (``native=``, ``[hot_path] compiled``) a frame with the learned
lower body and without driving trackers or several views runs in C from the model's inputs
to the grounded pose (``_native_frame``, ``native/csrc/fusion*.c``): the 90 Hz budget leaves
no room for this module's ~0.3 ms of Python and numpy, which stays the reference the C is
tested against; the other frames run it with their compiled parts (filter, pelvis, grounding).
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..camera_legs.record import read_legs
from ..core import quat, smpl
from ..core import scalar as S
from ..native import fusion as fusion_native
from ..protocol.v1 import Flag, JointSource
from ..shm.ring import Ring
from .compose import ComposedPose
from .grounding import Grounding, GroundingState
from .pelvis import CameraPelvis, PelvisState, reach_spine3, spine3_world, split_spine
from .predict import PredictorState, RotationPredictor
from .stance import BlendState, LossBlend
from .views import ViewCombiner, ViewEstimate, ViewsState

if TYPE_CHECKING:
    from .learned_legs import LearnedLegs, LearnedState
    from .trackers import TrackerFusion, TrackerState

LEG = np.array(smpl.LOWER_BODY)
J = smpl.J


_TORSO = (0, J["spine1"], J["spine2"], J["spine3"])
# plain ints: IntFlag / IntEnum arithmetic costs microseconds per operation on this path
_GT, _CAMERA, _FALLBACK = int(JointSource.GROUND_TRUTH), int(JointSource.CAMERA), int(JointSource.FALLBACK)
_TRACKER, _LEARNED = int(JointSource.TRACKER), int(JointSource.LEARNED_IK)
_GT_FLAG, _PERSON, _CAMERA_OK = int(Flag.GROUND_TRUTH), int(Flag.PERSON_VISIBLE), int(Flag.CAMERA_OK)
_LEGS_FALLBACK, _GROUNDED = int(Flag.LEGS_FALLBACK), int(Flag.FEET_GROUNDED)
_DEGRADED = int(Flag.DEGRADED)
LEARNED_CONFIDENCE = 0.5  # learned legs without a fresh camera: plausible, not observed


def _bound_run(model, x: np.ndarray, y: np.ndarray, state: np.ndarray,
               state_out: np.ndarray) -> Callable[[], None]:
    """The lower-body model from ``x`` (and a stateful one's ``state``) into ``y`` (and
    ``state_out``) in place; a model whose ``run`` is not LowerBodyModel's (a test double) keeps
    its own ``run``."""
    from ..learned_legs.model import LowerBodyModel
    if type(model).run is LowerBodyModel.run:
        return model.bound(x, y, state, state_out) if model.stateful else model.bound(x, y)

    def run() -> None:
        np.copyto(y, model.run(x)[0])
    return run


@dataclass
class LegsTrack:
    """The fuser's own record of the camera legs it has taken in."""
    seq: int = 0                     # legs ring seq last read
    flags: int = 0                   # the last estimate's camera flags
    conf: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(len(LEG)))
    t: int = 0                       # capture time of the last estimate with legs
    used_t: int = 0                  # capture time of the last estimate shown
    new_t: int | None = None         # capture time first shown by the last call, if any
    shown: np.ndarray | None = None  # (8, 4) the legs last published (the views' reference); replaced
    seqs: tuple[int, ...] = ()       # with several cameras: each legs ring's seq last read

    def copy(self) -> LegsTrack:
        return dataclasses.replace(self)   # conf is replaced, never changed in place


@dataclass
class FusionState:
    """Every mutable thing the lower-body fusion keeps between frames, in one object:
    pre-warm runs on a copy of it, so live state cannot be touched by a part that was
    forgotten.  Field names are the fuser's attributes holding each part (``legs`` is
    the fuser's own); a new part with state adds its field here."""
    legs: LegsTrack
    predict: PredictorState
    blend: BlendState
    ground: GroundingState | fusion_native.NativeGroundingState
    pelvis: PelvisState | None
    learned: LearnedState | None
    trackers: TrackerState | None = None
    views: ViewsState | None = None

    def copy(self) -> FusionState:
        """A copy sharing nothing mutable with this one (each part's ``copy``)."""
        return FusionState(self.legs.copy(), self.predict.copy(), self.blend.copy(), self.ground.copy(),
                           None if self.pelvis is None else self.pelvis.copy(),
                           None if self.learned is None else self.learned.copy(),
                           None if self.trackers is None else self.trackers.copy(),
                           None if self.views is None else self.views.copy())


class LowerBodyFuser:
    def __init__(self, fusion_cfg, legs: Ring | Sequence[Ring] | None, always: bool = False,
                 learned: LearnedLegs | None = None, trackers: TrackerFusion | None = None,
                 views: int | None = None, native=None) -> None:
        """``legs``: the legs ring, or one per camera; ``views``: how many cameras
        ``push_view`` combines (default: one per ring); ``native``: the compiled library
        (``virtooair.native.load``; it is given to ``learned`` too), None: the Python reference."""
        self.cfg = fusion_cfg
        rings = [] if legs is None else [legs] if isinstance(legs, Ring) else list(legs)
        self.legs = rings[0] if len(rings) == 1 else rings or None
        self._rings = rings
        n = views if views is not None else len(rings)
        self.views = ViewCombiner(n, fusion_cfg.legs_max_age_s, fusion_cfg.legs_min_confidence) if n > 1 else None
        self.always = always  # fuse even without a legs ring (evaluation feeds push_legs)
        self.predict = RotationPredictor(fusion_cfg.predict_alpha, fusion_cfg.predict_beta,
                                         fusion_cfg.predict_horizon_s, fusion_cfg.legs_max_age_s, native=native)
        self.blend = LossBlend(fusion_cfg.legs_blend_s)
        self.ground = Grounding(fusion_cfg.floor_y, native=native)
        self.pelvis = CameraPelvis(fusion_cfg.legs_blend_s, fusion_cfg.legs_max_age_s, native=native) \
            if fusion_cfg.pelvis_from_camera else None
        self._track = LegsTrack(seqs=(0,) * len(rings))
        self.learned = learned  # the learned lower body, or None (today's path)
        self.trackers = trackers  # Vive trackers driving joints (fusion.trackers), or None
        self._frame: fusion_native.Frame | None = None
        self._run_bound: Callable[[], None] | None = None    # the lower-body model bound to the frame's buffers
        self._bound_to: tuple = (None, None, None)
        self._state_in = self._state_out = np.zeros((1, 0), np.float32)   # a stateful model's bound state
        self._clock_offset = 0   # pose.clock - pose.t_sample of the last frame (0 live)
        self.native_frames = 0   # frames (pre-warm runs included) fused by the compiled path; the rest ran Python
        if native is not None and learned is not None:
            learned.use_native(native)
            params = fusion_native.fusion_params(
                floor_y=fusion_cfg.floor_y, pelvis_tilt=learned.pelvis_tilt, smooth_s=learned.smooth_s,
                camera_weight=learned.camera_weight,
                blend_s=fusion_cfg.legs_blend_s,
                learned_conf=LEARNED_CONFIDENCE, with_camera=learned.with_camera,
                learned_contact=learned.learned_contact)
            assert self.ground.native is not None and learned.native is not None
            self._frame = fusion_native.Frame(native, params, self.ground.native.params, learned.native)

    @property
    def new_legs_t(self) -> int | None:
        """Capture time of a camera estimate used for the first time by the last call."""
        return self._track.new_t

    @property
    def state(self) -> FusionState:
        """The live state (the parts' own state objects, not copies)."""
        return FusionState(legs=self._track, predict=self.predict.state, blend=self.blend.state,
                           ground=self.ground.state, pelvis=None if self.pelvis is None else self.pelvis.state,
                           learned=None if self.learned is None else self.learned.state,
                           trackers=None if self.trackers is None else self.trackers.state,
                           views=None if self.views is None else self.views.state)

    @state.setter
    def state(self, st: FusionState) -> None:
        self._track = st.legs
        self.predict.state, self.blend.state, self.ground.state = st.predict, st.blend, st.ground
        if self.pelvis is not None and st.pelvis is not None:
            self.pelvis.state = st.pelvis
        if self.learned is not None and st.learned is not None:
            self.learned.state = st.learned
        if self.trackers is not None and st.trackers is not None:
            self.trackers.state = st.trackers
        if self.views is not None and st.views is not None:
            self.views.state = st.views

    def _poll_legs(self) -> None:
        if len(self._rings) == 1:
            res = self._rings[0].latest()
            if res is None or res.seq == self._track.seq:
                return
            self._track.seq = res.seq
            o = read_legs(res.record)
            self.push_legs(o.t_capture, o.local, o.confidence, o.flags, o.hip_world, o.hip_confidence)
            return
        seqs = list(self._track.seqs)
        for k, ring in enumerate(self._rings):
            res = ring.latest()
            if res is None or res.seq == seqs[k]:
                continue
            seqs[k] = res.seq
            self._track.seqs = tuple(seqs)
            o = read_legs(res.record)
            self.push_view(k, o.t_capture, o.local, o.confidence, o.flags, o.hip_world, o.hip_confidence, o.trust)

    def push_view(self, view: int, t_ns: int, legs: np.ndarray | None, conf: np.ndarray, flags: int,
                  hip: np.ndarray | None = None, hip_conf: float = 0.0, trust: float = 1.0) -> None:
        """Camera ``view``'s new estimate: combined with the other cameras' latest
        (``fusion.views``) into the one estimate ``push_legs`` takes.  With one camera it
        is that camera's estimate, as it is."""
        if self.views is None:
            self.push_legs(t_ns, legs, conf, flags, hip, hip_conf)
            return
        est = ViewEstimate(t_ns, None if legs is None else np.asarray(legs, float), np.asarray(conf, float), flags,
                           None if hip is None else np.asarray(hip, float), hip_conf, trust)
        c = self.views.add(view, est, self._track.shown)
        self.push_legs(c.t, c.local, c.confidence, c.flags, c.hip, c.hip_confidence)

    def push_legs(self, t_ns: int, legs: np.ndarray | None, conf: np.ndarray, flags: int,
                  hip: np.ndarray | None = None, hip_conf: float = 0.0) -> None:
        """One camera estimate (what the legs ring carries: leg rotations, and the hip
        centre in the universe once the camera is calibrated); the evaluation calls it
        directly."""
        t_ns = int(t_ns) + self._clock_offset      # onto the sample clock the filters run on
        if self.learned is not None and not self.learned.observe(t_ns, legs, conf, flags):
            return                              # invalid: ignored by the camera stage's filter too
        track = self._track
        track.flags = flags
        if hip is not None and self.pelvis is not None and hip_conf >= self.cfg.legs_min_confidence:
            self.pelvis.observe(t_ns, S.vec(hip))
        if legs is not None:
            track.t = t_ns
            track.conf = np.array(conf, dtype=np.float64)
            self.predict.add(t_ns, np.array(legs, dtype=np.float64))

    def prewarm(self, pose: ComposedPose) -> None:
        """Run the whole fusion on ``pose`` (the last input) on a copy of the state and
        discard the result: warms caches just before the next input is due
        (``stages.prewarm``), so the real frame runs at warm speed."""
        live = self.state
        self.state = live.copy()
        try:
            self(pose, poll=False)
        finally:
            self.state = live

    def _trackers_on_complete(self, pose: ComposedPose) -> ComposedPose:
        """A complete body with trackers: only the joints they drive change."""
        assert self.trackers is not None
        self.trackers.update(pose.clock, pose.trackers)
        quats, root = pose.quats.astype(np.float64), np.asarray(pose.root, dtype=np.float64)
        src, conf = pose.src.copy(), pose.conf.copy()
        hip = self.trackers.hip()
        if hip is not None:
            w = hip[0]
            quats[0] = S.slerp_q(S.quat(quats[0]), hip[2], w)
            root = (1.0 - w) * root + w * np.asarray(hip[1])
            if w >= 0.5:
                src[0] = _TRACKER
        quats = self.trackers.place_feet(root, quats, src, conf, _TRACKER)
        flags = int(pose.flags) & ~_GT_FLAG if np.any(src == _TRACKER) else pose.flags
        return ComposedPose(t_sample=pose.t_sample, root=root, quats=quat.canonical(quats).astype(np.float32),
                            src=src, conf=conf, flags=flags, trackers=pose.trackers, t_clock=pose.t_clock)

    def _native_frame(self, pose: ComposedPose, gt_lower: bool, fresh: bool, legs: np.ndarray | None,
                      ok: np.ndarray) -> ComposedPose | None:
        """The rest of ``__call__`` with the learned lower body in C, for a frame without
        driving trackers or several views: the same result, in two C calls around the model and
        the camera pelvis (the LossBlend included).  None: the model output
        is not finite (only the window changed, as ``step`` returning None leaves it)."""
        learned, fr = self.learned, self._frame
        assert learned is not None and fr is not None and learned.model is not None
        t = pose.clock
        inp = learned.native
        assert inp is not None
        x = learned.native_inputs(t, pose.root, pose.quats)
        key = (learned.model, x, fr.y)
        stateful = bool(getattr(learned.model, "stateful", False))
        if self._run_bound is None or any(a is not b for a, b in zip(self._bound_to, key, strict=True)):
            size = learned.model.state_size if stateful else 0
            self._state_in, self._state_out = np.zeros((1, size), np.float32), np.zeros((1, size), np.float32)
            self._run_bound = _bound_run(learned.model, x, fr.y, self._state_in, self._state_out)
            self._bound_to = key
        if stateful:
            np.copyto(self._state_in, learned.state.state_before(t, learned.model.initial_state()))
        self._run_bound()
        if stateful and not learned.state.took_state(t, self._state_out.copy()):
            return None
        if not np.isfinite(fr.y).all():
            return None
        ls = learned.state
        if ls.cam is not ls.used or ls.handover:   # a camera step to hand over (as step does)
            model, before = learned.model, self._state_in.copy()
            run_old = (lambda xo: model.step(xo, before)[0][0]) if stateful else (lambda xo: model.run(xo)[0])
            fr.y[:] = learned.hand_over(t, x, S.quat(inp.aux[11:15].tolist()), fr.y.tolist(), run_old)
        a = inp.aux.tolist()
        s3_pos, s3_rot, heading = (a[0], a[1], a[2]), (a[3], a[4], a[5], a[6]), (a[7], a[8], a[9], a[10])
        from_camera, cam_pelvis = False, heading
        if self.pelvis is not None:
            cam_pelvis, from_camera = self.pelvis.pelvis(t, heading, s3_rot)
            self.pelvis.remember(t, s3_pos, heading)
        fr.cam_pelvis[:] = cam_pelvis
        bs = self.blend.state
        took = legs is not None and learned.took(self._track.t)
        if legs is not None:                    # the camera filter's legs (fresh)
            fr.camera_legs[:] = legs
            fr.ok[:] = ok
        if fresh:
            fr.track_conf[:] = self._track.conf
        fr.weights[:] = bs.weights
        args = fr.args
        args.blend_t = math.nan if bs.t is None else bs.t
        fr.last_good[:] = bs.last_good
        prev = ls.prev
        if prev is not None:
            fr.prev[:] = prev[1]
        fr.src[:] = pose.src
        fr.conf[:] = pose.conf
        args.flags = pose.flags
        args.ints[:] = (t, 0 if prev is None else prev[0], self._track.flags, gt_lower, from_camera, fresh, took,
                        legs is not None)
        ground = self.ground.native
        assert ground is not None and isinstance(self.ground.state, fusion_native.NativeGroundingState)
        feet = ground.state_address(self.ground.state) if self.cfg.ground_feet else None
        if not fr(prev is not None, feet):
            raise RuntimeError("native fusion frame: a non-finite model output passed the check")
        bs.weights, bs.t = fr.weights.copy(), t * 1e-9
        if legs is not None:
            bs.last_good[:] = fr.last_good      # LossBlend updates it in place
        shown = fr.prev_out.copy()
        ls.prev = (t, shown)
        ls.published.append((t, tuple(shown[0].tolist())))
        self.native_frames += 1
        return ComposedPose(t_sample=pose.t_sample, root=fr.root_out.copy(), quats=fr.quats_out.copy(),
                            src=fr.src.copy(), conf=fr.conf.copy(), flags=args.flags, trackers=pose.trackers,
                            t_clock=pose.t_clock)

    def __call__(self, pose: ComposedPose, poll: bool = True) -> ComposedPose:
        gt_lower = bool((pose.src[LEG] == _GT).all())
        trk = self.trackers is not None and self.trackers.engaged(pose.trackers)
        if gt_lower and self.legs is None and not self.always:
            # a ground-truth body (synthetic demo, mocap replay) is already complete
            return self._trackers_on_complete(pose) if trk else pose
        # Every filter runs on the recorded sample clock (``pose.clock``: a replay's recorded
        # times, t_sample live); camera capture times come on t_sample's clock and are moved
        # onto it by the offset between the two (0 live).
        t = pose.clock
        self._clock_offset = t - pose.t_sample
        if self.trackers is not None:
            self.trackers.update(t, pose.trackers)
        if poll:
            self._poll_legs()

        # Fresh = a recent estimate with the person in view; each joint is then shown from
        # the camera when its own confidence is high enough, else it alone blends to the
        # stance (an ankle out of frame leaves the well-seen hip and knee alone).
        track = self._track
        fresh = ((self.legs is not None or self.always) and track.t > 0
                 and (t - track.t) <= self.cfg.legs_max_age_s * 1e9
                 and bool(track.flags & _PERSON))
        ok = track.conf >= self.cfg.legs_min_confidence
        fresh = fresh and bool(ok.any())
        legs = self.predict.at(t) if fresh else None
        track.new_t = None
        if fresh and track.t != track.used_t:
            track.used_t = track.t
            track.new_t = track.t - self._clock_offset     # on t_sample's clock (latency)
        if not fresh:
            self.predict.reset()
        learned_done = False
        if (self._frame is not None and not trk and self.views is None and self.learned is not None
                and self.learned.model is not None):
            out = self._native_frame(pose, gt_lower, fresh, legs, ok)
            if out is not None:
                return out
            learned_done = True                 # the model output was not finite: step gave None
        quats = pose.quats.astype(np.float64)
        q = {j: S.normalize(S.quat(quats[j])) for j in _TORSO}
        s3_pos, s3_rot = spine3_world(S.vec(pose.root), *(q[j] for j in _TORSO))
        shown, w = self.blend(legs, t * 1e-9, ok)
        learned = self.learned.step(t, pose.root, quats) if self.learned is not None and not learned_done else None
        # stage_first: the camera stage's legs where it sees them, the learned legs in
        # place of the stance (blended by the stance weights w)
        stage_first = learned is not None and self.learned is not None and not self.learned.with_camera
        camera_w = w
        if learned is not None:
            shown, w = learned.legs, np.zeros(len(LEG))
        quats[LEG] = shown
        src, conf, flags = pose.src.copy(), pose.conf.copy(), pose.flags
        src[LEG] = np.where(w < 0.5, _CAMERA, _FALLBACK) if learned is None else _LEARNED
        conf[LEG] = (1.0 - w) * (track.conf if fresh else 0.0) + w * 0.3
        if learned is not None:
            # either mode: a joint the fresh, confident camera drives is CAMERA, one it has lost
            # (blending to the learned legs alone) LEARNED_IK and flagged LEGS_FALLBACK below
            src[LEG] = np.where(camera_w < 0.5, _CAMERA, _LEARNED)
            conf[LEG] = (1.0 - camera_w) * (track.conf if fresh else 0.0) + camera_w * LEARNED_CONFIDENCE
        flags = int(flags) & (~_GT_FLAG if not gt_lower else ~0)
        flags |= track.flags & (_CAMERA_OK | _PERSON)
        if w.max() > 0 or (learned is not None and camera_w.max() > 0):   # the learned legs stand in for the camera
            flags |= _LEGS_FALLBACK
        else:
            flags &= ~_LEGS_FALLBACK
        if self.learned is not None and self.learned.degraded:
            flags |= _DEGRADED

        # The pelvis: upright under spine3's heading, tilted so the hips hang where the
        # camera sees them when it can (fusion.pelvis); spine1..3 share the bend.  The
        # legs stage solves the legs relative to this same (published) pelvis.
        heading = S.canonical(S.twist_y(s3_rot))
        pelvis, from_camera = heading, False
        if self.pelvis is not None:
            pelvis, from_camera = self.pelvis.pelvis(t, heading, s3_rot)
            self.pelvis.remember(t, s3_pos, heading)
        if learned is not None and self.learned is not None:
            # the camera stage's prediction joins only from an estimate the model took (valid)
            cam_legs = legs if legs is not None and self.learned.took(track.t) else None
            if stage_first:
                # while the camera is fresh the pelvis is today's, unchanged
                pelvis, model_legs = self.learned.attach(learned, pelvis if from_camera or fresh else None, t,
                                                         smooth_pelvis=not (from_camera or fresh))
                if camera_w.min() >= 1.0:
                    quats[LEG] = model_legs
                elif not camera_w.any():
                    quats[LEG] = self.blend.state.last_good
                else:
                    quats[LEG] = quat.slerp(self.blend.state.last_good, model_legs, camera_w)
            else:
                pelvis, quats[LEG] = self.learned.attach(learned, pelvis if from_camera else None, t, cam_legs, ok)
        hip = self.trackers.hip() if self.trackers is not None else None
        if hip is not None:   # a hip tracker: the pelvis is where it says (blended in / out)
            pelvis = hip[2] if hip[0] >= 1.0 else S.slerp_q(pelvis, hip[2], hip[0])
        q[0] = pelvis = S.canonical(pelvis)
        q[_TORSO[1]], q[_TORSO[2]], q[_TORSO[3]] = split_spine(pelvis, s3_rot)
        for j in _TORSO:
            quats[j] = q[j]
        if src[_TORSO[3]] != _GT:
            for j in _TORSO[:3]:
                if src[j] != _TRACKER:
                    src[j] = _LEARNED
        if from_camera:
            src[0] = _CAMERA
        p1, _ = spine3_world(S.vec(pose.root), *(q[j] for j in _TORSO))
        root = np.asarray(pose.root, dtype=np.float64) + np.subtract(s3_pos, p1)
        if hip is not None:
            # the tracker's pelvis (blended in / out), the spine bending from it to spine3,
            # which stays where the upper body put it: head and hands on the devices
            goal = S.vec((1.0 - hip[0]) * root + hip[0] * np.asarray(hip[1]))
            placed, spine = reach_spine3(goal, pelvis, s3_pos, s3_rot)
            root = np.array(placed)
            for j, r in zip(_TORSO[1:], spine, strict=True):
                quats[j] = r
            conf[0] = max(float(conf[0]), hip[0])
            if hip[0] >= 0.5:
                src[0] = _TRACKER

        if s3_pos[1] < self.ground.floor_y:      # spine3 below the floor: a wrong floor, a headset through it
            flags |= _DEGRADED
        if self.cfg.ground_feet:
            contact = learned.contact if learned is not None and self.learned is not None \
                and self.learned.learned_contact else None
            quats, planted = self.ground(root, quats, t * 1e-9, contact, camera=fresh)
            if any(planted.values()):
                flags |= _GROUNDED
        if self.trackers is not None:   # foot trackers: measured, so they win over grounding
            quats = self.trackers.place_feet(root, quats, src, conf, _TRACKER)
        if self.views is not None:
            track.shown = quat.canonical(quats[LEG]).copy()
        return ComposedPose(t_sample=pose.t_sample, root=root, quats=quat.canonical(quats).astype(np.float32),
                            src=src, conf=conf, flags=flags, trackers=pose.trackers, t_clock=pose.t_clock)
