"""ctypes bindings of ``csrc/fusion*.c``: the fusion stage's per-sample arithmetic.

Why buffers are preallocated and copied: taking a numpy array's address costs about a
microsecond per array and call, copying a (24, 4) array into a buffer whose address is
known a fraction of that.  So each binding keeps its scratch buffers (addresses taken
once), the callers copy their inputs in and their results out, and the state the C code
changes between frames lives in arrays of its own (``NativeWindowState``,
``NativeGroundingState``: their ``copy`` copies them, so pre-warm on a copy of the fusion
state leaves the live state alone).

The constants the C code uses (bone and rig offsets, configuration, protocol values) are
filled from the Python modules here, so they are defined once.
"""
from __future__ import annotations

import ctypes
import math
from ctypes import c_double, c_int, c_int32, c_int64, c_void_p

import numpy as np

from ..core import rig, smpl
from ..learned_legs import features as F
from ..protocol.v1 import Flag, JointSource
from ..shm import layouts
from . import address

_NJ = smpl.NUM_JOINTS
_FOOT_FIELDS = 18   # csrc/fusion.h vt_foot: planted, w, lock[3], has_sole, sole[4], has_smooth, smooth_xz[2], speed,
#                     p, has_last, last_t, stepping
CAM_SIZE = 76       # csrc/fusion_learned.c: conf[8], thighs[2][4], rest[6][4], rest6[36]
AUX_SIZE = 16


class FusionParams(ctypes.Structure):
    """csrc/fusion.h ``vt_fusion_params``."""
    _fields_ = [("off", c_double * 3 * _NJ), ("hmd_pos", c_double * 3), ("hmd_rot", c_double * 4),
                ("ctrl_pos", c_double * 3 * 2), ("window_floor_y", c_double), ("max_age_s", c_double),
                ("base_min_conf", c_double), ("pelvis_tilt", c_double), ("smooth_s", c_double),
                ("camera_weight", c_double), ("blend_s", c_double), ("learned_conf", c_double), ("step_ns", c_int64),
                ("with_camera", c_int32), ("learned_contact", c_int32), ("src_gt", c_int32), ("src_camera", c_int32),
                ("src_fallback", c_int32), ("src_tracker", c_int32), ("src_learned", c_int32),
                ("flag_gt", c_int64), ("flag_person", c_int64), ("flag_camera_ok", c_int64),
                ("flag_legs_fallback", c_int64), ("flag_grounded", c_int64), ("flag_degraded", c_int64),
                ("head_min_m", c_double)]


class GroundParams(ctypes.Structure):
    """csrc/fusion.h ``vt_ground_params``."""
    _fields_ = [("off", c_double * 3 * _NJ), ("ankle_h", c_double), ("toe_h", c_double),
                ("speed_tau_s", c_double), ("speed_lo", c_double), ("speed_hi", c_double), ("height_lo", c_double),
                ("height_hi", c_double), ("enter_p", c_double), ("exit_p", c_double), ("leash", c_double),
                ("blend_s", c_double), ("snap_height", c_double), ("pivot_rad", c_double),
                ("exit_speed_lo", c_double), ("exit_speed_hi", c_double), ("leash_camera", c_double),
                ("replant_w", c_double), ("drift_leash", c_double)]


def _fill(dst, values) -> None:
    for i, row in enumerate(np.asarray(values, np.float64).reshape(len(dst), -1).tolist()):
        for k, v in enumerate(row):
            dst[i][k] = v


def fusion_params(*, floor_y: float = 0.0, step_ns: int = 0, pelvis_tilt: float = 0.0, smooth_s: float = 0.0,
                  camera_weight: float = 0.0, blend_s: float = 0.0, learned_conf: float = 0.0,
                  with_camera: bool = False, learned_contact: bool = False) -> FusionParams:
    """The constants of one fuser / learned lower body: the module constants here, the
    configuration from the caller (the values of the Python objects it mirrors; a C function
    reads only the ones of its Python counterpart, so the others may stay zero)."""
    p = FusionParams()
    _fill(p.off, smpl.DEFAULT_OFFSETS)
    p.hmd_pos[:] = np.asarray(rig.HEAD_TO_HMD_POS, np.float64).tolist()
    p.hmd_rot[:] = np.asarray(rig.HEAD_TO_HMD_ROT, np.float64).tolist()
    _fill(p.ctrl_pos, [rig.WRIST_TO_CONTROLLER_POS[s] for s in ("left", "right")])
    p.window_floor_y, p.max_age_s, p.base_min_conf = floor_y, F.MAX_AGE_S, F.BASE_MIN_CONFIDENCE
    p.head_min_m = F.HEAD_MIN_M
    p.pelvis_tilt, p.smooth_s, p.camera_weight = pelvis_tilt, smooth_s, camera_weight
    p.blend_s, p.learned_conf = blend_s, learned_conf
    p.step_ns, p.with_camera, p.learned_contact = step_ns, int(with_camera), int(learned_contact)
    p.src_gt, p.src_camera, p.src_fallback = int(JointSource.GROUND_TRUTH), int(JointSource.CAMERA), \
        int(JointSource.FALLBACK)
    p.src_tracker, p.src_learned = int(JointSource.TRACKER), int(JointSource.LEARNED_IK)
    p.flag_gt, p.flag_person, p.flag_camera_ok = int(Flag.GROUND_TRUTH), int(Flag.PERSON_VISIBLE), int(Flag.CAMERA_OK)
    p.flag_legs_fallback, p.flag_grounded = int(Flag.LEGS_FALLBACK), int(Flag.FEET_GROUNDED)
    p.flag_degraded = int(Flag.DEGRADED)
    return p


def _sig(lib, name: str, *args):
    _check_layout(lib)
    f = getattr(lib, name)
    f.argtypes, f.restype = list(args), c_int
    return f


_checked: set[int] = set()


def _check_layout(lib) -> None:
    """The ctypes structs here against the C ones, and the C layout constants against the
    Python modules' (once per library): a drift is a clear error, not wrong numbers."""
    if id(lib) in _checked:
        return
    from ..learned_legs import live
    layout = np.zeros(50, np.int64)
    g = lib.vt_fusion_layout
    g.argtypes, g.restype = [_P], None
    g(address(layout))
    expect = [F.WINDOW, F.N_LEG, F.CAMERA_OFFSET, F.N_INPUTS, F.N_OUTPUTS, *smpl.LOWER_BODY, *smpl.PARENTS,
              *live._NEEDED[1:]]
    if layout.tolist() != expect:
        raise RuntimeError(f"native fusion: csrc/fusion_learned.c layout {layout.tolist()} "
                           f"!= the Python modules' {expect}")
    got = np.zeros(5, np.int64)
    f = lib.vt_fusion_sizes
    f.argtypes, f.restype = [_P], None
    f(address(got))
    want = [ctypes.sizeof(c) for c in (FusionParams, GroundParams)] + [8 * _FOOT_FIELDS] + \
        [ctypes.sizeof(c) for c in (InputsArgs, FrameArgs)]
    if got.tolist() != want:
        raise RuntimeError(f"native fusion: C struct sizes {got.tolist()} != the bindings' {want}")
    _checked.add(id(lib))


_P = c_void_p


# ---- compose_upper ----------------------------------------------------------------------
def _offsets() -> np.ndarray:
    p, s = layouts.POSE.fields, layouts.TRACKER_SAMPLE.fields
    assert p is not None and s is not None
    return np.array([p["t_sample"][1], p["flags"][1], p["root"][1], p["quats"][1], p["src"][1], p["conf"][1],
                     p["valid"][1], s["flags"][1], s["has_gt"][1], s["gt_quats"][1], s["dev_valid"][1],
                     s["dev_role"][1]], np.int64)


class Composer:
    """``fusion.compose.compose_upper``'s arithmetic for one process (the records are copied
    into buffers of their own dtype: a ring record may be a view or a numpy void)."""

    def __init__(self, lib) -> None:
        self._f = _sig(lib, "vt_fusion_compose_upper", _P, _P, _P, _P, c_int32, c_int32, _P, _P, _P, _P, _P, _P)
        self._params = fusion_params()
        self._ap = ctypes.addressof(self._params)
        self.upper = np.zeros((), layouts.POSE)
        self.sample = np.zeros((), layouts.TRACKER_SAMPLE)
        self.root, self.quats = np.zeros(3), np.zeros((_NJ, 4), np.float32)
        self.src, self.conf = np.zeros(_NJ, np.uint8), np.zeros(_NJ)
        self.ints = np.zeros(2, np.int64)          # flags, tracker slots
        self._rec_off = _offsets()
        self._a = [address(a) for a in (self._rec_off, self.root, self.quats, self.src, self.conf, self.ints)]
        self._a_upper, self._a_sample = address(self.upper), address(self.sample)
        self._a_flags, self._a_trk = self._a[5], self._a[5] + 8

    def __call__(self, sample, upper) -> bool:
        """Fill root, quats, src, conf and ints; False: the upper record has no spine3."""
        self.upper[()] = upper
        if sample is not None:
            self.sample[()] = sample
        a = self._a
        return self._f(self._ap, self._a_upper, None if sample is None else self._a_sample,
                       a[0], layouts.MAX_DEVICES, len(layouts.TRACKER_ROLES), a[1], a[2], a[3], a[4],
                       self._a_flags, self._a_trk) == 0


_composers: dict[int, Composer] = {}


def composer(lib) -> Composer:
    """The process's ``Composer`` for ``lib`` (compose_upper is a function: its buffers are shared)."""
    c = _composers.get(id(lib))
    if c is None:
        c = _composers[id(lib)] = Composer(lib)
    return c


# ---- state held in arrays ---------------------------------------------------------------------
class NativeWindowState:
    """``learned_legs.live.WindowState`` in arrays: ``ts`` (cap,) sample times, ``v`` (cap, 13)
    headset position + rotation and controller positions, ``n[0]`` how many are held."""

    def __init__(self, cap: int = 256) -> None:
        self.ts = np.zeros(cap, np.int64)
        self.v = np.zeros((cap, 13))
        self.n = np.zeros(1, np.int64)

    def copy(self) -> NativeWindowState:
        c = NativeWindowState.__new__(NativeWindowState)
        c.ts, c.v, c.n = self.ts.copy(), self.v.copy(), self.n.copy()
        return c

    def grow(self) -> bool:
        """Room for one more sample (a denser stream than 90 Hz holds more in the window);
        True when the arrays were replaced."""
        n = int(self.n[0])
        if n + 1 < len(self.ts):
            return False
        ts, v = np.zeros(2 * len(self.ts), np.int64), np.zeros((2 * len(self.ts), 13))
        ts[:n], v[:n] = self.ts[:n], self.v[:n]
        self.ts, self.v = ts, v
        return True

    @classmethod
    def of(cls, st) -> NativeWindowState:
        """From a Python ``WindowState`` (deques of times and device tuples)."""
        out = cls(max(256, 2 * len(st.t)))
        for i, (t, (hp, hr, lp, rp)) in enumerate(zip(st.t, st.v, strict=True)):
            out.ts[i] = t
            out.v[i] = (*hp, *hr, *lp, *rp)
        out.n[0] = len(st.t)
        return out


def pack_camera(cam) -> np.ndarray:
    """A ``learned_legs.live.Camera`` as ``csrc/fusion_learned.c`` reads it (made once per estimate)."""
    return np.array([*cam.conf, *cam.thighs[0], *cam.thighs[1], *(v for r in cam.rest for v in r), *cam.rest6],
                    np.float64)


class InputsArgs(ctypes.Structure):
    """csrc/fusion_learned.c ``vt_inputs_args``."""
    _fields_ = [("P", _P), ("root", _P), ("quats", _P), ("t_ns", c_int64), ("win_ts", _P), ("win_v", _P),
                ("win_n", _P), ("cam", _P), ("cam_t", c_int64), ("x_out", _P), ("aux", _P)]


class Inputs:
    """``LearnedLegs.inputs`` (devices, window, camera) and the fuser's torso, one C call."""

    def __init__(self, lib, params: FusionParams) -> None:
        self._f = _sig(lib, "vt_fusion_inputs_packed", _P)
        self.params = params
        self.root, self.quats = np.zeros(3), np.zeros((_NJ, 4))
        self.x = np.zeros((1, F.N_INPUTS), np.float32)
        self.aux = np.zeros(AUX_SIZE)
        self.cam = np.zeros(CAM_SIZE)
        self.a_root, self.a_quats, self.a_aux = address(self.root), address(self.quats), address(self.aux)
        self._args = InputsArgs(P=ctypes.addressof(params), root=self.a_root, quats=self.a_quats,
                                x_out=address(self.x), aux=self.a_aux)
        self._a_args = ctypes.addressof(self._args)
        self._a_cam = address(self.cam)
        self._win: NativeWindowState | None = None
        self._cam_obj = None

    def __call__(self, t_ns: int, win: NativeWindowState, cam) -> None:
        """Model input row in ``x`` and the torso in ``aux`` for root / quats already copied in;
        ``cam`` the held ``live.Camera`` or None."""
        args = self._args
        if win.grow() or win is not self._win:
            self._win = win
            args.win_ts, args.win_v, args.win_n = address(win.ts), address(win.v), address(win.n)
        if cam is not self._cam_obj:
            self._cam_obj = cam
            if cam is not None:
                self.cam[:] = pack_camera(cam)
            args.cam, args.cam_t = (None, 0) if cam is None else (self._a_cam, cam.t_ns)
        args.t_ns = t_ns
        got = self._f(self._a_args)
        if got != F.N_INPUTS:
            raise RuntimeError(f"native fusion inputs: {got} model inputs, the model takes {F.N_INPUTS}")


class NativeGroundingState:
    """``fusion.grounding.GroundingState`` in one array (left foot, right foot; csrc/fusion.h
    ``vt_foot``).  ``feet`` decodes it for reading."""

    def __init__(self) -> None:
        self.buf = np.zeros((2, _FOOT_FIELDS))

    def copy(self) -> NativeGroundingState:
        c = NativeGroundingState.__new__(NativeGroundingState)
        c.buf = self.buf.copy()
        return c

    @property
    def feet(self) -> dict:
        from ..fusion.grounding import SIDES, _Foot
        out = {}
        for s, b in zip(SIDES, self.buf.tolist(), strict=True):
            out[s] = _Foot(planted=bool(b[0]), w=b[1], lock=(b[2], b[3], b[4]),
                           sole=(b[6], b[7], b[8], b[9]) if b[5] else None,
                           smooth_xz=(b[11], b[12]) if b[10] else None, speed=b[13], p=b[14],
                           last_t=b[16] if b[15] else None, stepping=bool(b[17]))
        return out


def ground_params(offsets: np.ndarray, ankle_h: float, toe_h: float, p) -> GroundParams:
    """``p``: ``fusion.grounding.ContactParams``."""
    g = GroundParams()
    _fill(g.off, offsets)
    g.ankle_h, g.toe_h = ankle_h, toe_h
    g.speed_tau_s, g.speed_lo, g.speed_hi = p.speed_tau_s, p.speed_lo, p.speed_hi
    g.height_lo, g.height_hi, g.enter_p, g.exit_p = p.height_lo, p.height_hi, p.enter_p, p.exit_p
    g.leash, g.blend_s, g.snap_height, g.pivot_rad = p.leash, p.blend_s, p.snap_height, math.radians(p.pivot_deg)
    g.exit_speed_lo, g.exit_speed_hi, g.leash_camera = p.exit_speed_lo, p.exit_speed_hi, p.leash_camera
    g.replant_w, g.drift_leash = p.replant_w, p.drift_leash
    return g


class Ground:
    """``Grounding.__call__`` on a (24, 4) array."""

    def __init__(self, lib, params: GroundParams) -> None:
        self._f = _sig(lib, "vt_fusion_ground", _P, _P, _P, c_double, _P, _P, ctypes.c_int32)
        self.params = params
        self._ap = ctypes.addressof(params)
        self.root, self.local, self.contact = np.zeros(3), np.zeros((_NJ, 4)), np.zeros(2)
        self._a_root, self._a_local, self._a_contact = address(self.root), address(self.local), address(self.contact)
        self._buf: np.ndarray | None = None
        self._a_buf = 0

    def state_address(self, st: NativeGroundingState) -> int:
        if st.buf is not self._buf:
            self._buf, self._a_buf = st.buf, address(st.buf)
        return self._a_buf

    def __call__(self, root, local, t: float, st: NativeGroundingState,
                 contact: tuple[float, float] | None = None, camera: bool = False) -> int:
        """Grounds ``local`` (copied into ``self.local``, the result there); the planted bits.
        ``contact``: (left, right) contact probabilities, None: estimated from the pose; ``camera``:
        a fresh camera drives the legs (the shorter leash)."""
        self.root[:] = root
        self.local[:] = local
        c = None
        if contact is not None:
            self.contact[:] = contact
            c = self._a_contact
        return self._f(self._ap, self._a_root, self._a_local, t, self.state_address(st), c, int(camera))


class FrameArgs(ctypes.Structure):
    """csrc/fusion_learned.c ``vt_frame_args``."""
    _fields_ = [*((n, _P) for n in ("P", "G", "y", "aux", "cam_pelvis", "root", "quats_in", "last_good", "prev",
                                    "track_conf", "ok", "camera_legs", "src", "conf", "weights", "feet", "prev_out",
                                    "root_out", "quats_out")),
                ("ints", c_int64 * 8), ("flags", c_int64), ("blend_t", c_double)]


class PelvisToward:
    """``fusion.pelvis.pelvis_toward`` (the camera hips' pelvis tilt)."""

    def __init__(self, lib) -> None:
        self._f = _sig(lib, "vt_fusion_pelvis_toward", _P, _P, c_int)
        self._params = fusion_params()
        self._ap = ctypes.addressof(self._params)
        self.io = np.zeros(15)
        self._a_io = address(self.io)

    def __call__(self, heading, spine3, up, iterations: int = 3) -> tuple[float, float, float, float]:
        self.io[:11] = (*heading, *spine3, *up)
        self._f(self._ap, self._a_io, iterations)
        x, y, z, w = self.io[11:15].tolist()
        return (x, y, z, w)


class Predict:
    """``fusion.predict.RotationPredictor.at`` and ``add``'s filter update for (n, 4) rotations."""

    def __init__(self, lib, n: int = F.N_LEG) -> None:
        self._at = _sig(lib, "vt_fusion_predict_at", _P, _P, c_double, c_int, _P)
        self._update = _sig(lib, "vt_fusion_predict_update", _P, _P, _P, c_double, c_double, c_double, c_int, _P,
                            _P)
        self.n = n
        self.q, self.w, self.out = np.zeros((n, 4)), np.zeros((n, 3)), np.zeros((n, 4))
        self.q_new, self.w_out = np.zeros((n, 4)), np.zeros((n, 3))
        self._a = (address(self.q), address(self.w), address(self.out), address(self.q_new), address(self.w_out))

    def at(self, q: np.ndarray, w: np.ndarray, h: float) -> np.ndarray:
        self.q[:] = q
        self.w[:] = w
        self._at(self._a[0], self._a[1], h, self.n, self._a[2])
        return self.out.copy()

    def update(self, q_new, q: np.ndarray, w: np.ndarray, dt: float, alpha: float,
               beta: float) -> tuple[np.ndarray, np.ndarray]:
        """(corrected rotations, velocities), new arrays."""
        self.q_new[:] = q_new
        self.q[:] = q
        self.w[:] = w
        a = self._a
        self._update(a[3], a[0], a[1], dt, alpha, beta, self.n, a[2], a[4])
        return self.out.copy(), self.w_out.copy()


class Frame:
    """The learned-lower-body fusion frame after the model ran (``vt_fusion_learned_frame``):
    ``params`` / ``ground`` the fuser's constants, ``inputs`` the binding whose ``aux``,
    ``root`` and ``quats`` it reads."""

    def __init__(self, lib, params: FusionParams, ground: GroundParams, inputs: Inputs) -> None:
        self._f = _sig(lib, "vt_fusion_learned_frame_packed", _P)
        self._keep = (params, ground, inputs)        # the structs' memory must outlive the pointers
        self.y = np.zeros(F.N_OUTPUTS, np.float32)
        self.cam_pelvis = np.zeros(4)
        self.last_good = np.zeros((F.N_LEG, 4))
        self.prev = np.zeros((F.N_QUATS, 4))
        self.track_conf, self.ok = np.zeros(F.N_LEG), np.zeros(F.N_LEG, np.uint8)
        self.camera_legs = np.zeros((F.N_LEG, 4))
        self.src, self.conf = np.zeros(_NJ, np.uint8), np.zeros(_NJ)
        self.weights = np.zeros(F.N_LEG)
        self.prev_out = np.zeros((F.N_QUATS, 4))
        self.root_out, self.quats_out = np.zeros(3), np.zeros((_NJ, 4), np.float32)
        a = {k: address(getattr(self, k)) for k in (
            "y", "cam_pelvis", "last_good", "track_conf", "ok", "camera_legs", "src", "conf", "weights", "prev_out",
            "root_out", "quats_out")}
        self._a_prev = address(self.prev)
        self._args = FrameArgs(P=ctypes.addressof(params), G=ctypes.addressof(ground), aux=inputs.a_aux,
                               root=inputs.a_root, quats_in=inputs.a_quats, **a)
        self.args = self._args                  # ints (see csrc/fusion_learned.c), flags and blend_t: set per call
        self._a_args = ctypes.addressof(self._args)

    def __call__(self, has_prev: bool, feet: int | None) -> bool:
        """``feet``: the NativeGroundingState's address, None: no grounding.  False: the model
        output is not finite (nothing was changed)."""
        args = self._args
        args.prev = self._a_prev if has_prev else None
        args.feet = feet
        return self._f(self._a_args) == 0
