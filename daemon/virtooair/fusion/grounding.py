"""Contacts drive the feet: a contact probability per foot (estimated from the pose, or
given by a learned contact head), hysteresis, a planted foot pinned to its floor point and
blended in / out within 100 ms, two-bone leg IK (hip-knee-ankle) to reach it, and no foot
through the floor (``Grounding``).  The compiled twin is ``native/csrc/fusion_ground.c``.

Works on a full SMPL pose: forward kinematics gives global joints, the legs' global
rotations are changed in place (thigh and shin swing in the knee's current bend
plane, so the knee never flips), and local rotations are recomputed.  The floor is
the plane y = ``floor_y`` of the standing universe.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..core import fk, quat, smpl
from ..core import scalar as S
from ..native import fusion as fusion_native

J = smpl.J
_REST = fk.rest_positions()
ANKLE_REST_HEIGHT = float(_REST[J["left_ankle"], 1] + smpl.PELVIS_HEIGHT)
TOE_REST_HEIGHT = float(_REST[J["left_foot"], 1] + smpl.PELVIS_HEIGHT)
SIDES = ("left", "right")
FOOT_STATES = ("pinned", "touching down", "let go by the leash", "lifting off", "free")
"""What the grounding does with a foot (``Grounding.foot_states``): fully on its pin; planted, the
height and sole still blending in; released because the estimate ran past the leash; released
on a low contact probability; not pinned at all.  `eval legs` splits the skating by them."""


@dataclass
class ContactParams:
    """Contacts estimated from the pose the fusion has (``ContactEstimate``) and how a
    planted foot is pinned.  A foot's contact probability is high when its ankle is near its
    standing height and its (smoothed) horizontal speed is low; hysteresis between
    ``enter_p`` and ``exit_p`` makes the contact state."""
    speed_tau_s: float = 0.05    # the ankle's horizontal position is smoothed this much before its speed
    speed_lo: float = 0.60       # m/s: at or below, speed says "planted" ...
    speed_hi: float = 1.20       # ... at or above, "in the air" (linear between)
    exit_speed_lo: float = 1.20  # the speed ramp for a foot already planted: the estimate's ankle slides
    exit_speed_hi: float = 2.40  # while the real foot is down, so lifting off takes more speed than landing
    height_lo: float = 0.08      # m above the ankle's standing height: at or below, height says "planted" ...
    height_hi: float = 0.16      # ... at or above, "in the air"
    enter_p: float = 0.5         # contact probability at which a foot is planted ...
    exit_p: float = 0.2          # ... and below which it lifts off
    leash: float = 0.30          # the free ankle this far (m, horizontal) from the pinned point: a step the
    #                              estimate took while pinned -> lift off (blended, never a jump)
    leash_camera: float = 0.20   # the leash while a fresh camera estimate drives the legs: nearer the real
    #                              foot than the devices-only estimate, so a step it takes is believed sooner
    drift_leash: float = 2.0     # × the leash while the estimate itself looks planted (its ankle below height_lo,
    #                              slower than speed_lo): it drifted, it did not step (estimated contacts only)
    replant_w: float = 0.7       # a foot its leash let go is planted again only once its lift-off phase is down
    #                              to this (a step: the foot moves toward the estimate first); 1: at once, so
    #                              the pin was dragged at leash length
    blend_s: float = 0.1         # touch-down blends the height and sole in, lift-off releases the foot, within this
    snap_height: float = 0.05    # a foot planted within this of the floor is pinned on it; higher: where it is (a step)
    pivot_deg: float = 30.0      # the pinned sole turns with the leg once the leg's heading is this far from it


@dataclass
class _Foot:
    planted: bool = False
    w: float = 0.0                   # pin weight: 0 = the incoming (free) ankle, 1 = the pinned point
    lock: S.Vec = (0.0, 0.0, 0.0)    # the pinned ankle position
    sole: S.Quat | None = None       # the pinned global ankle rotation (flat, heading locked)
    smooth_xz: tuple[float, float] | None = None   # the incoming ankle's smoothed horizontal position
    speed: float = 0.0               # its speed (m/s)
    p: float = 0.0                   # the last contact probability
    last_t: float | None = None
    stepping: bool = False           # let go by the leash, not yet planted again (``ContactParams.replant_w``)


def _two_bone(hip: S.Vec, knee: S.Vec, ankle: S.Vec, target: S.Vec, forward: S.Vec,
              pole: S.Vec | None = None) -> tuple[S.Vec, S.Vec, bool]:
    """``pole``: bend the knee toward this direction instead of keeping its current side."""
    a = S.dist(knee, hip)
    b = S.dist(ankle, knee)
    d_vec = S.sub(target, hip)
    d = S.norm(d_vec)
    u = S.scale(d_vec, 1.0 / d) if d > 1e-9 else (0.0, -1.0, 0.0)
    reached = abs(a - b) + 1e-6 <= d <= a + b - 1e-6
    d = min(max(d, abs(a - b) + 1e-6), a + b - 1e-6)
    thigh = S.sub(knee, hip) if pole is None else pole
    side = S.sub(thigh, S.scale(u, S.dot(thigh, u)))
    if S.norm(side) < 1e-4:  # straight leg: bend toward the front
        side = S.sub(forward, S.scale(u, S.dot(forward, u)))
    v = S.scale(side, 1.0 / max(S.norm(side), 1e-12))
    cos_a = min(max((a * a + d * d - b * b) / (2 * a * d), -1.0), 1.0)
    sin_a = math.sqrt(1.0 - cos_a * cos_a)
    knee_new = S.add(hip, S.scale(S.add(S.scale(u, cos_a), S.scale(v, sin_a)), a))
    return knee_new, S.add(hip, S.scale(u, d)), reached


def two_bone(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray,
             forward: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """New knee and ankle positions with the ankle on ``target`` if reachable, the knee
    staying on its side of the hip-target line (``forward`` when the leg is straight).
    Returns (knee', ankle', reached)."""
    k, a, ok = _two_bone(S.vec(hip), S.vec(knee), S.vec(ankle), S.vec(target), S.vec(forward))
    return np.array(k), np.array(a), ok


class _Leg(NamedTuple):
    """One leg's global rotations and positions of hip, knee and ankle."""
    g_hip: S.Quat
    p_hip: S.Vec
    g_knee: S.Quat
    p_knee: S.Vec
    g_ankle: S.Quat
    p_ankle: S.Vec


def _leg(q: list[S.Quat], root: S.Vec, off: list[S.Vec], hip: int, knee: int, ankle: int) -> _Leg:
    """Forward kinematics of one leg from the local rotations ``q`` (``q[0]`` the pelvis),
    the root position and the bone offsets."""
    pelvis = q[0]
    g_hip = S.mul(pelvis, q[hip])
    p_hip = S.add(root, S.rotate(pelvis, off[hip]))
    g_knee = S.mul(g_hip, q[knee])
    p_knee = S.add(p_hip, S.rotate(g_hip, off[knee]))
    g_ankle = S.mul(g_knee, q[ankle])
    p_ankle = S.add(p_knee, S.rotate(g_knee, off[ankle]))
    return _Leg(g_hip, p_hip, g_knee, p_knee, g_ankle, p_ankle)


def _bent_locals(pelvis: S.Quat, leg: _Leg, knee_new: S.Vec, ankle_new: S.Vec,
                 g_ankle: S.Quat) -> tuple[S.Quat, S.Quat, S.Quat]:
    """Local rotations of hip, knee and ankle once the two-bone IK has moved the knee to
    ``knee_new`` and the ankle to ``ankle_new``: thigh and shin swing by the shortest
    rotation onto their new directions (so the knee stays in its bend plane), and the ankle
    takes the global rotation ``g_ankle``."""
    d_hip = S.from_two_vectors(S.sub(leg.p_knee, leg.p_hip), S.sub(knee_new, leg.p_hip))
    g_hip2 = S.mul(d_hip, leg.g_hip)
    shin_old = S.rotate(d_hip, S.sub(leg.p_ankle, leg.p_knee))
    d_knee = S.from_two_vectors(shin_old, S.sub(ankle_new, knee_new))
    g_knee2 = S.mul(S.mul(d_knee, d_hip), leg.g_knee)
    return S.mul(S.conj(pelvis), g_hip2), S.mul(S.conj(g_hip2), g_knee2), S.mul(S.conj(g_knee2), g_ankle)


@dataclass
class GroundingState:
    feet: dict[str, _Foot] = dataclasses.field(default_factory=lambda: {s: _Foot() for s in SIDES})

    def copy(self) -> GroundingState:
        return GroundingState({k: dataclasses.replace(f) for k, f in self.feet.items()})


def _ramp(x: float, lo: float, hi: float) -> float:
    """1 at or below ``lo``, 0 at or above ``hi``, linear between."""
    return 1.0 if x <= lo else 0.0 if x >= hi else (hi - x) / (hi - lo)


def contact_probability(p: ContactParams, height: float, speed: float, planted: bool = False) -> float:
    """A foot's contact probability from its ankle's height above its standing height (m)
    and its smoothed horizontal speed (m/s): the product of two ramps; a foot already
    ``planted`` has its speed on the exit ramp (``exit_speed_lo`` .. ``exit_speed_hi``)."""
    lo, hi = (p.exit_speed_lo, p.exit_speed_hi) if planted else (p.speed_lo, p.speed_hi)
    return _ramp(height, p.height_lo, p.height_hi) * _ramp(speed, lo, hi)


class Grounding:
    """Contacts drive the feet.  Per frame and foot: a contact probability (given, e.g. by a
    learned contact head, or estimated causally from the incoming pose: ankle height above
    the floor and smoothed horizontal speed), with hysteresis a contact state; a planted foot
    is pinned to its floor point (it stops horizontally where it touched down at once; its height
    and sole blend in within ``blend_s``, and at lift-off the pin weight falls to 0 within
    ``blend_s``, so nothing pops) and the leg reaches it by
    two-bone IK in the knee's bend plane; a pinned sole lies flat with its heading kept
    (turning with the leg past ``pivot_deg``, never snapping).  No ankle or toe goes below
    the floor.  Foot trackers are applied after this (``fusion.trackers``) and win."""

    def __init__(self, floor_y: float = 0.0, params: ContactParams | None = None,
                 offsets: np.ndarray = smpl.DEFAULT_OFFSETS, native=None) -> None:
        """``native``: the compiled library (``virtooair.native.load``) to run on, None: this
        module's Python (the reference)."""
        self.floor_y = floor_y
        self.p = params or ContactParams()
        self.offsets = offsets
        self._off = [S.vec(o) for o in np.asarray(offsets, dtype=np.float64)]
        self.ankle_h = floor_y + ANKLE_REST_HEIGHT
        self.toe_h = floor_y + TOE_REST_HEIGHT
        self.native: fusion_native.Ground | None = None
        self.state: GroundingState | fusion_native.NativeGroundingState = GroundingState()
        if native is not None:
            self.native = fusion_native.Ground(native, fusion_native.ground_params(offsets, self.ankle_h, self.toe_h,
                                                                                   self.p))
            self.state = fusion_native.NativeGroundingState()

    def reset(self) -> None:
        if isinstance(self.state, fusion_native.NativeGroundingState):
            self.state.buf[:] = 0.0
        else:
            self.state.feet = GroundingState().feet

    def foot_states(self) -> tuple[int, int]:
        """(left, right) indices into ``FOOT_STATES`` after the last frame."""
        out = []
        for s in SIDES:
            f = self.state.feet[s]
            out.append((0 if f.w >= 1.0 else 1) if f.planted else (2 if f.stepping else 3) if f.w > 0.0 else 4)
        return out[0], out[1]

    def contacts(self) -> tuple[float, float]:
        """(left, right) contact probabilities of the last frame."""
        feet = self.state.feet
        return feet["left"].p, feet["right"].p

    def __call__(self, root: np.ndarray, local: np.ndarray, t: float,
                 contact: tuple[float, float] | None = None,
                 camera: bool = False) -> tuple[np.ndarray, dict[str, bool]]:
        """Grounded local rotations (24, 4) and which feet are planted.  ``t``: the sample
        clock (s); ``contact``: (left, right) contact probabilities from elsewhere (a learned
        contact head; gated by the ankle's height, ``_given``), None: estimated here from the pose;
        ``camera``: a fresh camera estimate drives the legs this frame (the shorter ``leash_camera``).

        Per leg on Python floats (one pose, a few dozen quaternion products: numpy's
        per-call overhead would cost ~0.5 ms a frame on the publish path)."""
        if self.native is not None:
            assert isinstance(self.state, fusion_native.NativeGroundingState)
            bits = self.native(root, local, t, self.state, contact, camera)
            return self.native.local.copy(), {s: bool(bits >> i & 1) for i, s in enumerate(SIDES)}
        assert isinstance(self.state, GroundingState)
        out = quat.normalize(np.array(local, dtype=np.float64, copy=True))
        q = [tuple(r) for r in out.tolist()]
        off = self._off
        r0 = S.vec(root)
        pelvis = q[0]
        forward = S.rotate(pelvis, (0.0, 0.0, 1.0))
        planted = {}
        feet = self.state.feet
        legs = [_leg(q, r0, off, *(J[f"{s}_{n}"] for n in ("hip", "knee", "ankle"))) for s in SIDES]
        probs = self._estimate(legs[0].p_ankle, legs[1].p_ankle, t) if contact is None else \
            self._given(contact, legs[0].p_ankle, legs[1].p_ankle)
        leash = self.p.leash_camera if camera else self.p.leash
        for k, s in enumerate(SIDES):
            hip, knee, ankle, toe = (J[f"{s}_{n}"] for n in ("hip", "knee", "ankle", "foot"))
            leg, f = legs[k], feet[s]
            # an estimate that itself looks planted has drifted from the pin rather than stepped: on
            # the validation people the leash's releases were 41 % / 57 % of the skating (round 13)
            drift = contact is None and leg.p_ankle[1] - self.ankle_h < self.p.height_lo and f.speed < self.p.speed_lo
            target, g_ankle = self._pin(f, probs[k], leg.p_ankle, leg.g_ankle, t,
                                        leash * self.p.drift_leash if drift else leash)
            planted[s] = f.planted
            # no foot below the floor: the ankle at least at its standing height, and raised
            # further where the toe would go through
            toe_y = target[1] + S.rotate(g_ankle, off[toe])[1]
            lift = max(self.ankle_h - target[1], self.toe_h - toe_y, 0.0)
            if lift > 0.0:
                target = (target[0], target[1] + lift, target[2])
            if f.w <= 0.0 and lift <= 0.0:
                continue                 # free, above the floor: as it came
            k_new, a_new, _ = _two_bone(leg.p_hip, leg.p_knee, leg.p_ankle, target, forward)
            # the toe joint keeps its local rotation; the legs' locals are re-derived
            out[hip], out[knee], out[ankle] = _bent_locals(pelvis, leg, k_new, a_new, g_ankle)
        return quat.canonical(out), planted

    def _given(self, contact: tuple[float, float], left: S.Vec, right: S.Vec) -> tuple[float, float]:
        """Contact probabilities from elsewhere (a learned contact head), clamped to [0, 1] (NaN: 0)
        and gated by the shown ankle's height: a foot the incoming legs hold in the air (the
        camera sees it lifted, ``height_hi`` above its standing height) is never planted, so a
        contact head and the camera that disagree cannot pin a lifted foot to the floor (a pop)."""
        p = self.p
        return (_unit(contact[0]) * _ramp(left[1] - self.ankle_h, p.height_lo, p.height_hi),
                _unit(contact[1]) * _ramp(right[1] - self.ankle_h, p.height_lo, p.height_hi))

    def _estimate(self, left: S.Vec, right: S.Vec, t: float) -> tuple[float, float]:
        """(left, right) contact probabilities estimated from the incoming ankles (causal:
        this frame and the smoothed past): each foot's height and speed
        (``contact_probability``)."""
        feet = self.state.feet
        for f, ankle in ((feet["left"], left), (feet["right"], right)):
            xz = (ankle[0], ankle[2])
            if f.smooth_xz is None:
                f.smooth_xz, f.speed = xz, 0.0
            elif f.last_t is not None and t > f.last_t:
                dt = t - f.last_t
                a = 1.0 - math.exp(-dt / self.p.speed_tau_s)
                prev = f.smooth_xz
                f.smooth_xz = (prev[0] + a * (xz[0] - prev[0]), prev[1] + a * (xz[1] - prev[1]))
                f.speed = math.hypot(f.smooth_xz[0] - prev[0], f.smooth_xz[1] - prev[1]) / dt
        out = [contact_probability(self.p, ankle[1] - self.ankle_h, f.speed, f.planted)
               for ankle, f in ((left, feet["left"]), (right, feet["right"]))]
        return out[0], out[1]

    def _pin(self, f: _Foot, p: float, free: S.Vec, free_rot: S.Quat, t: float,
             leash: float) -> tuple[S.Vec, S.Quat]:
        """The contact state and pin weight for this frame; (ankle target, ankle global rotation).
        A pinned point the leg cannot reach drags the foot (as far as the leg goes) rather
        than lifting it off: on the CMU test motions that slides less than letting go.  A foot
        the leash let go while its contact probability stays high is planted again only once its
        release is down to ``replant_w``: it steps toward the estimate instead of being re-pinned
        a frame later near the old point (dragged at leash length, ``models/lower_body.md`` round 10)."""
        dt = 0.0 if f.last_t is None or not t > f.last_t else t - f.last_t
        f.last_t = t
        f.p = p
        step = dt / self.p.blend_s if self.p.blend_s > 0 else 1.0
        if f.planted:
            low = p < self.p.exit_p
            if low or math.hypot(free[0] - f.lock[0], free[2] - f.lock[2]) > leash:
                f.planted = False
                if f.w < 1.0 and f.sole is not None:
                    # lifted in the middle of a touch-down: the foot already stood on the pin
                    # horizontally, its height and sole were still blending in; the release goes on
                    # from what was shown (no pop)
                    shown = _ease(f.w, True)
                    f.lock = (f.lock[0], free[1] + shown * (f.lock[1] - free[1]), f.lock[2])
                    f.sole = S.slerp_q(free_rot, f.sole, shown)
                f.w = 1.0
                f.stepping = not low
        elif p >= self.p.enter_p and not (f.stepping and f.w > self.p.replant_w):
            f.planted = True
            f.stepping = False
            if f.w > 0.0 and f.sole is not None:
                # touch-down while the last pin is still letting go: pin where the foot is shown
                shown = _ease(f.w, False)
                f.lock = S.lerp(free, f.lock, shown)
                f.sole = S.slerp_q(free_rot, f.sole, shown)
                f.w = 1.0
            else:
                y = self.ankle_h if free[1] - self.ankle_h < self.p.snap_height else free[1]
                f.lock, f.sole, f.w = (free[0], y, free[2]), S.twist_y(free_rot), 0.0
        f.w = min(1.0, f.w + step) if f.planted else max(0.0, f.w - step)
        if f.w <= 0.0 or f.sole is None:
            return free, free_rot
        if f.planted:
            f.sole = self._turn(f.sole, S.twist_y(free_rot))
        w = _ease(f.w, f.planted)
        rot = f.sole if w >= 1.0 else S.slerp_q(free_rot, f.sole, w)
        if f.planted:
            # touch-down stops the foot at once horizontally: the pin is where the foot was
            # shown, so nothing jumps; only the height snap and the flat sole blend in
            return (f.lock[0], free[1] + w * (f.lock[1] - free[1]), f.lock[2]), rot
        return S.lerp(free, f.lock, w), rot

    def _turn(self, sole: S.Quat, heading: S.Quat) -> S.Quat:
        """The pinned sole turned about the vertical just enough to stay within ``pivot_deg``
        of the leg's heading (a pivot turns it; a wobble of the estimate does not)."""
        rel = S.twist_y(S.mul(heading, S.conj(S.twist_y(sole))))   # heading relative to the sole's, about y
        ang = 2.0 * math.atan2(rel[1], rel[3])
        ang = math.atan2(math.sin(ang), math.cos(ang))
        lim = math.radians(self.p.pivot_deg)
        if abs(ang) <= lim:
            return sole
        turn = ang - math.copysign(lim, ang)
        return S.normalize(S.mul((0.0, math.sin(turn / 2), 0.0, math.cos(turn / 2)), sole))


def _ease(w: float, planted: bool) -> float:
    """How much of the pinned point is shown at pin phase ``w`` (0 free .. 1 pinned; the phase
    moves linearly, so either blend ends within ``blend_s``).  Touch-down (``planted``; the
    height and the sole, the foot stands on the pin horizontally at once): 1 - (1 - w)³, steep
    at first.  Lift-off: smoothstep 3w² - 2w³, so the release starts slowly (the real foot is
    often still down when the estimate lifts) and ends without a jerk.  Against a linear blend
    this took about a sixth off the skating (``models/lower_body.md``); the shown weight stays
    continuous."""
    if planted:
        return 1.0 - (1.0 - w) ** 3
    return w * w * (3.0 - 2.0 * w)


def _unit(x: float) -> float:
    """A contact probability from elsewhere, clamped to [0, 1]; NaN counts as 0 (no contact)."""
    return min(1.0, max(0.0, x)) if math.isfinite(x) else 0.0
