"""One tracker sample → the learned SMPL upper body (paper §3.2–3.3) as a POSE record.

Steps: check the inputs; network inputs (``ik.features``) → ONNX model (``ik.onnx_model``)
→ assembly and CCD (``ik.assemble``: spine3 from the network, placed under the headset
through the head/neck offsets, its lean taken back where the body hung below it would
leave the floor (``assemble.limit_spine3``, given the solver's ``floor_y``); head from the
headset; wrists from the controllers with the grip offset; CCD so the head and wrists meet
the devices).

The solve runs on the user's skeleton (``assemble.skeleton``): the sample's calibration
(arm span, head height: ``core.body_scale``) scales the arm chains CCD bends and the
head/neck offsets spine3 hangs from, so the hands reach the controllers with the user's own
arm lengths and the rotations are those of that body.  An uncalibrated sample (the default
body's span, or 0, and no head height) or a bad span solves on the default skeleton, exactly
as before.  The record is a complete, self-consistent pose: FK of it on that skeleton
(``UpperBodySolver.skeleton_of``) puts the head and wrists on the devices (on the default
skeleton only for a user of the default size).  Below spine3 it is a rigid stand-in on the
default torso (pelvis rotation = spine3's world rotation, spine1..3 identity, ``root`` the
pelvis that implies); fusion re-parents spine3 onto the real lower body.  ``valid`` marks
the joints this stage estimated (spine3 and its subtree); ``src`` says how each was obtained.

Bad input never raises: a lost or broken headset holds the whole last good pose, a lost
or broken controller holds that hand where it last was relative to the headset, and a
bad arm span falls back to the training skeleton's — all flagged, with held joints'
confidence decaying as exp(−t / hold_decay_s) (``core.hold``, the fusion's hold too).

Given the compiled library (``native=``), the common case — headset and both controllers
usable, span usable — runs in C around the ONNX call (``native.upper.UpperBodyKernel``):
the Python arithmetic cost ~10× the whole budget of a 90 Hz frame's share.  Every other
case, and the held-pose state, stays on the Python code below, which is also the
reference the compiled path is tested against.
"""
from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..calibration import ARM_SPAN_RANGE
from ..core import body_scale, quat, rig, smpl
from ..core import scalar as sc
from ..core.hold import HELD_FLAGS, held_confidence, hold_record
from ..native import upper as native_upper
from ..protocol.v1 import Flag
from ..protocol.v1 import JointSource as S
from ..shm import layouts
from ..shm.ring import Record
from . import assemble, features
from .chest import TAU_S, Chest
from .onnx_model import IKModel

J = smpl.J
SIDES = ("left", "right")
SLOT = {"left": layouts.LEFT, "right": layouts.RIGHT}
ESTIMATED = (J["spine3"], J["neck"], J["head"], J["left_collar"], J["right_collar"], J["left_shoulder"],
             J["right_shoulder"], J["left_elbow"], J["right_elbow"], J["left_wrist"], J["right_wrist"],
             J["left_hand"], J["right_hand"])
ARM_JOINTS = {s: (J[f"{s}_collar"], J[f"{s}_shoulder"], J[f"{s}_elbow"], J[f"{s}_wrist"], J[f"{s}_hand"])
              for s in SIDES}
OUT_OF_REACH = {"left": Flag.LEFT_OUT_OF_REACH, "right": Flag.RIGHT_OUT_OF_REACH}
_LIFT = smpl.DEFAULT_OFFSETS[J["spine1"]] + smpl.DEFAULT_OFFSETS[J["spine2"]] + smpl.DEFAULT_OFFSETS[J["spine3"]]
_MAX_ABS_POS = 100.0          # m: anything farther from the play-area origin is garbage
_UNIT_TOL = 0.1               # |q| within 1 ± this is renormalised; beyond it the pose is rejected
CCD_CHANGED_RAD = 1e-3        # a joint CCD moved more than this is reported as CCD, else LEARNED_IK
_COS_HALF_CHANGED = math.cos(CCD_CHANGED_RAD / 2)
_CCD_JOINTS = np.array([J["neck"], *ARM_JOINTS["left"][:3], *ARM_JOINTS["right"][:3]])
_LIFT_T = tuple(_LIFT.tolist())


def _templates() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    src = np.full(smpl.NUM_JOINTS, S.FALLBACK, np.uint8)
    src[J["spine3"]] = S.LEARNED_IK
    src[J["head"]] = S.HEADSET
    for side in SIDES:
        src[[J[f"{side}_wrist"], J[f"{side}_hand"]]] = S.CONTROLLER
    valid = np.zeros(smpl.NUM_JOINTS, np.uint8)
    valid[list(ESTIMATED)] = 1
    return src, valid, valid.astype(np.float32)


_SRC_TEMPLATE, _VALID_TEMPLATE, _CONF_TEMPLATE = _templates()


def _rest_hand_in_hmd() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Controller pose relative to the headset with the arms hanging (never-seen controller)."""
    from ..core import fk
    local = quat.identity((smpl.NUM_JOINTS,))
    local[J["left_shoulder"]] = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), -1.35)
    local[J["right_shoulder"]] = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), 1.35)
    gpos, grot = fk.forward_kinematics(np.zeros(3), local)
    hp, hr = rig.attach(gpos[J["head"]], grot[J["head"]], rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT)
    out = {}
    for s in SIDES:
        cp, cr = rig.attach(gpos[J[f"{s}_wrist"]], grot[J[f"{s}_wrist"]], rig.WRIST_TO_CONTROLLER_POS[s],
                            rig.WRIST_TO_CONTROLLER_ROT[s])
        out[s] = (quat.rotate(quat.conj(hr), cp - hp), quat.mul(quat.conj(hr), cr))
    return out


REST_HAND_IN_HMD = _rest_hand_in_hmd()


def check_device(pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(pos, unit rot) if the device pose is usable, else None (NaN/inf, absurd, zero/non-unit q)."""
    p, q = pos.tolist(), rot.tolist()           # plain floats: this runs 3x per frame
    if not all(math.isfinite(v) and abs(v) <= _MAX_ABS_POS for v in p):
        return None
    if not all(math.isfinite(v) for v in q):
        return None
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if abs(n - 1.0) > _UNIT_TOL:
        return None
    return np.array(p), np.array(q) / n


def _bound_run(model: IKModel, x: np.ndarray, y: np.ndarray) -> Callable[[], None]:
    """The model from ``x`` into ``y`` in place; a model whose ``run`` is not IKModel's
    (a test double, a wrapper) keeps its own ``run``."""
    if type(model).run is IKModel.run:
        return model.bound(x, y)

    def run() -> None:
        np.copyto(y, model.run(x)[0])
    return run


@dataclass
class SolveInfo:
    """What happened to one sample (for counters and tests)."""
    held: bool = False
    held_hands: tuple[str, ...] = ()
    bad_span: bool = False
    unreachable: tuple[str, ...] = ()
    not_converged: tuple[str, ...] = ()
    lowered: bool = False           # spine3's lean taken back: the body hung below it would float
    errors: list[str] = field(default_factory=list)


class UpperBodySolver:
    def __init__(self, model: IKModel, ccd_tol_m: float = 5e-4, ccd_max_iter: int = 40,
                 hold_decay_s: float = 0.5, native: ctypes.CDLL | None = None, floor_y: float | None = None,
                 chest_tau_s: float = TAU_S, arm_swivel: float = 1.0) -> None:
        """``native``: the compiled library (``native.load``) for the common case, or None
        for the Python reference throughout.  ``floor_y``: the floor the legs stand on —
        spine3 is kept within what they allow (``assemble.limit_spine3``); None: no limit
        (the network's spine3 as it is, as the evaluation of the network alone wants).
        ``chest_tau_s``: the chest's smoothing (``upper_body.chest``; 0 = the network's
        spine3 as it is, frame by frame); ``arm_swivel``: the share of the learned swivel the arms
        are turned by (``upper_body.swivel``: the weights fitted with the network,
        ``model.swivel``, else the hand vote; 0 = CCD's arms as they are, 1 = all of it)."""
        if not (0.0 <= arm_swivel <= 1.0):
            raise ValueError(f"arm swivel must be within 0..1, got {arm_swivel!r}")
        self.arm_swivel = arm_swivel
        self.model = model
        self.tol, self.max_iter, self.decay = ccd_tol_m, ccd_max_iter, hold_decay_s
        self.floor_y = floor_y
        self.default_span = features.default_arm_span()
        self._last: np.ndarray | None = None            # last good POSE record
        self._last_t = 0
        # Last good controller pose with the headset pose of the same sample, per side.
        self._last_hand: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int] | None] = \
            {s: None for s in SIDES}
        self._kernel = native_upper.UpperBodyKernel(native, model.input_frame == "heading", floor_y, chest_tau_s,
                                                    arm_swivel, model.swivel, model.hands) \
            if native is not None else None
        # One filter state for both paths: in the kernel's work struct when there is one.
        self.chest = Chest(chest_tau_s, self._kernel.work if self._kernel is not None else None)
        self._run_bound: Callable[[], None] | None = None   # the model bound to the kernel's buffers
        # A compiled frame leaves its hands in the kernel's work struct; they are copied
        # into _last_hand only when the Python path next needs them.
        self._hands_in_kernel = False
        self._skeleton: tuple[tuple[float, float], assemble.Skeleton] = ((0.0, 0.0), assemble.DEFAULT_SKELETON)

    # ---- helpers --------------------------------------------------------------------
    def _hold(self, out: np.ndarray, t_sample: int, flags: int) -> None:
        if self._last is None:
            out["valid"][:] = 0
            out["t_sample"] = t_sample
            out["flags"] = flags | HELD_FLAGS
            return
        hold_record(out, self._last, t_sample, flags & ~int(Flag.LEFT_OUT_OF_REACH | Flag.RIGHT_OUT_OF_REACH),
                    self._last_t, self.decay)

    def _hand_in_hmd(self, side: str) -> tuple[np.ndarray, np.ndarray, int] | None:
        """Last good controller pose relative to the headset (position, rotation, time)."""
        last = self._last_hand[side]
        if last is None:
            return None
        cp, cr, hp, hr, t = last
        inv = quat.conj(hr)
        return quat.rotate(inv, cp - hp), quat.mul(inv, cr), t

    def skeleton_of(self, arm_span: float, head_height: float) -> assemble.Skeleton:
        """The skeleton a sample with this calibration is solved on: the default one for an
        unusable span (flagged by the solve) or an uncalibrated sample, else the user's
        (``core.body_scale.from_calibration``; span 0 = unknown: the head height alone).
        Cached for the last calibration: it changes rarely."""
        key = (arm_span, head_height)
        if self._skeleton[0] == key:
            return self._skeleton[1]
        bad = arm_span != 0.0 and not body_scale.usable(arm_span, ARM_SPAN_RANGE)
        sk = assemble.DEFAULT_SKELETON if bad else \
            assemble.skeleton(body_scale.from_calibration(arm_span, head_height))
        self._skeleton = (key, sk)
        return sk

    def reset(self) -> None:
        """Forget held state (after the warm-up)."""
        self._last = None
        self._last_t = 0
        self._last_hand = {s: None for s in SIDES}
        self._hands_in_kernel = False
        self.chest.reset()

    def hold_into(self, sample: Record, out: np.ndarray) -> None:
        """Write the held pose for ``sample`` (when solving it failed)."""
        out["t_sample"] = int(sample["t_sample"])
        self._hold(out, int(sample["t_sample"]), int(sample["flags"]) & ~int(Flag.GROUND_TRUTH))

    # ---- the step -------------------------------------------------------------------
    def solve(self, sample: Record, out: np.ndarray) -> SolveInfo:
        """Fill ``out`` (a 0-d POSE record) from ``sample`` (a TRACKER_SAMPLE record)."""
        if self._kernel is not None:
            info = self._solve_compiled(self._kernel, sample, out)
            if info is not None:
                return info
            if self._hands_in_kernel:
                self._take_kernel_hands(self._kernel)
        return self._solve_python(sample, out)

    def _take_kernel_hands(self, k: native_upper.UpperBodyKernel) -> None:
        """The last compiled frame's controller and headset poses become ``_last_hand``
        (what the Python path would have stored for that frame)."""
        w = k.work
        hp, hr, t = w["hmd_pos"].copy(), w["hmd_rot"].copy(), int(w["t"])
        for i, s in enumerate(SIDES):
            self._last_hand[s] = (w["ctrl_pos"][i].copy(), w["ctrl_rot"][i].copy(), hp, hr, t)
        self._hands_in_kernel = False

    def _solve_compiled(self, k: native_upper.UpperBodyKernel, sample: Record, out: np.ndarray) -> SolveInfo | None:
        """The common case in C; None: the sample (or ``out``) is for the Python path."""
        if type(out) is not np.ndarray or out.dtype is not layouts.POSE and out.dtype != layouts.POSE \
                or not out.flags.c_contiguous:
            return None
        if type(sample) is np.ndarray and sample.flags.c_contiguous and sample.dtype is layouts.TRACKER_SAMPLE:
            addr: int | None = sample.ctypes.data
        elif sample.dtype is layouts.TRACKER_SAMPLE or sample.dtype == layouts.TRACKER_SAMPLE:
            k.sample[...] = sample
            addr = None
        else:
            return None
        status = k.prepare(addr)
        if status == native_upper.RESCALE:        # another calibration: its skeleton, once
            span, hh = np.float32(sample["arm_span"]), np.float32(sample["head_height"])
            k.set_skeleton(self.skeleton_of(float(span), float(hh)), span, hh)
            status = k.prepare(addr)
        if status:
            return None
        self._hands_in_kernel = True
        # Inputs are finite by construction (devices and span checked): the raw call,
        # bound to the kernel's buffers.
        if self._run_bound is None:
            self._run_bound = _bound_run(self.model, k.x, k.y)
        self._run_bound()
        status = k.finish(self.tol, self.max_iter, out.ctypes.data)
        info = SolveInfo()
        t = int(k.work["t"])
        if status & native_upper.NONFINITE:
            info.errors.append("solver produced non-finite values")
            info.held = True
            out["t_sample"] = t
            self._hold(out, t, int(k.work["flags"]))
            return info
        if status:
            info.unreachable = tuple(s for s in SIDES if status & native_upper.UNREACHABLE[s])
            info.not_converged = tuple(s for s in SIDES if status & native_upper.NOT_CONVERGED[s])
            info.lowered = bool(status & native_upper.LOWERED)
        self._last = k.last                  # finish copied the record there
        self._last_t = t
        return info

    def _solve_python(self, sample: Record, out: np.ndarray) -> SolveInfo:
        """The reference: every case."""
        info = SolveInfo()
        t = int(sample["t_sample"])
        flags = int(sample["flags"]) & ~int(Flag.GROUND_TRUTH)
        out["t_sample"] = t
        valid = sample["dev_valid"].tolist()
        dev_pos, dev_rot = sample["dev_pos"], sample["dev_rot"]
        hmd = check_device(dev_pos[layouts.HMD], dev_rot[layouts.HMD]) if valid[layouts.HMD] else None
        if hmd is None:
            if valid[layouts.HMD]:
                info.errors.append("headset pose is not finite / not a unit quaternion")
            info.held = True
            self._hold(out, t, flags & ~Flag.HMD_TRACKED)
            return info
        hmd_pos, hmd_rot = hmd
        span = float(sample["arm_span"])
        sk = self.skeleton_of(span, float(sample["head_height"]))
        if span == 0.0:
            span = self.default_span
        elif not (math.isfinite(span) and ARM_SPAN_RANGE[0] <= span <= ARM_SPAN_RANGE[1]):
            info.bad_span = True
            info.errors.append(f"arm span {span!r} m outside {ARM_SPAN_RANGE[0]}–{ARM_SPAN_RANGE[1]} m")
            span = self.default_span
            flags = (flags | Flag.DEGRADED) & ~Flag.CALIBRATED
        ctrl_pos = np.empty((2, 3))
        ctrl_rot = np.empty((2, 4))
        held_hands = []
        for k, s in enumerate(SIDES):
            slot = SLOT[s]
            dev = check_device(dev_pos[slot], dev_rot[slot]) if valid[slot] else None
            if dev is None and valid[slot]:
                info.errors.append(f"{s} controller pose is not finite / not a unit quaternion")
            if dev is not None:
                ctrl_pos[k], ctrl_rot[k] = dev
                self._last_hand[s] = (dev[0], dev[1], hmd_pos, hmd_rot, t)
            else:
                held_hands.append(s)
                rel = self._hand_in_hmd(s)
                rp, rr = (rel[0], rel[1]) if rel is not None else REST_HAND_IN_HMD[s]
                ctrl_pos[k] = hmd_pos + quat.rotate(hmd_rot, rp)
                ctrl_rot[k] = quat.normalize(quat.mul(hmd_rot, rr))
        info.held_hands = tuple(held_hands)

        x, heading = features.build_inputs(hmd_pos, hmd_rot, ctrl_pos[0], ctrl_pos[1], span, self.model.input_frame,
                                           ctrl_rot if self.model.hands else None)
        # Inputs are finite by construction (devices and span checked above): the raw call
        # skips predict()'s re-checks.  The graph normalises the quaternions.
        q = self.model.run(x.reshape(1, -1))[0].reshape(-1, 4)
        targets = assemble.device_targets(hmd_pos, hmd_rot, ctrl_pos, ctrl_rot)
        s3 = sc.normalize(sc.mul(sc.quat(heading), sc.quat(q[0])))       # spine3_to_world on floats
        s3, neck = self.chest.smooth(s3, sc.quat(q[1]), sc.quat(hmd_rot), layouts.sample_clock(sample))
        q = q.astype(np.float64)                           # not the session's output buffer
        q[1] = neck
        ub = assemble.from_network(q, heading, targets, spine3_rot=np.array(s3), sk=sk)
        if self.floor_y is not None:
            info.lowered = assemble.limit_spine3(ub, targets,
                                                 assemble.pelvis_max_y(self.floor_y, float(sample["head_height"])), sk)
        net_local = ub.local.copy()
        assemble.refine(ub, targets, self.tol, self.max_iter, sk=sk, arm_swivel=self.arm_swivel,
                        swivel_weights=self.model.swivel)
        if not math.isfinite(float(ub.local.sum()) + float(ub.spine3_pos.sum())):     # NaN/inf anywhere
            info.errors.append("solver produced non-finite values")
            info.held = True
            self._hold(out, t, flags)
            return info

        out["root"] = sc.sub(sc.vec(ub.spine3_pos), sc.rotate(sc.quat(ub.spine3_rot), _LIFT_T))
        quats = ub.local                                  # identity wherever the IK set nothing
        quats[0] = ub.spine3_rot
        quats[J["spine3"]] = (0.0, 0.0, 0.0, 1.0)
        out["quats"] = np.where(quats[:, 3:4] < 0.0, -quats, quats)    # canonical (w >= 0)
        src = _SRC_TEMPLATE.copy()
        # |q1·q2| = cos(angle / 2): moved by more than CCD_CHANGED_RAD → reported as CCD.
        moved = np.abs(np.sum(quats[_CCD_JOINTS] * net_local[_CCD_JOINTS], axis=-1)) < _COS_HALF_CHANGED
        src[_CCD_JOINTS] = np.where(moved, S.CCD, S.LEARNED_IK)
        conf = _CONF_TEMPLATE.copy()
        out["valid"] = _VALID_TEMPLATE
        for s in SIDES:
            if ub.flags.get(f"{s}_unreachable"):
                flags |= OUT_OF_REACH[s]
                info.unreachable += (s,)
            if ub.flags.get(f"{s}_not_converged"):
                info.not_converged += (s,)
        if held_hands:
            flags |= Flag.DEGRADED
        out["flags"] = flags
        for s in held_hands:
            last = self._last_hand[s]
            arm = list(ARM_JOINTS[s])
            src[arm] = S.HELD if last is not None else S.FALLBACK
            conf[arm] = held_confidence(t - last[4], self.decay) if last is not None else 0.0
        out["src"] = src
        out["conf"] = conf
        # Held joints keep decaying from here (conf_then · exp(−Δt/τ) = exp(−t_total/τ)).
        self._last = out.copy()
        self._last_t = t
        return info
