"""ctypes bindings of the compiled upper body (``csrc/ccd.c``, ``csrc/upper.c``).

Two entry points, both holding the Python reference's results to the last bit or so
(``tests/native/test_upper_native.py``):

- ``CompiledCCD.solve``: ``ik.ccd.solve`` (same arguments, same ``Result``), for the
  evaluation and the benchmarks;
- ``UpperBodyKernel``: the per-sample work of ``UpperBodySolver.solve`` in two calls
  around the ONNX run (``prepare``: checks + network inputs; ``finish``: assembly, CCD
  of neck and arms, the POSE record), used by the solver when it is given the library.

The C code takes every constant from here — chain offsets and limits from ``ik.chain`` /
``ik.ccd``, rig offsets, record field offsets from ``shm.layouts`` — so each is defined
once, in Python.  The structs' layouts are the numpy dtypes below (``align=True`` gives
C's layout); ``bind`` checks their sizes against the library's before anything runs.
"""
from __future__ import annotations

import ctypes
from typing import TYPE_CHECKING

import numpy as np

from ..calibration import ARM_SPAN_RANGE
from ..core import rig, smpl
from ..core import scalar as s
from ..ik import ccd
from ..ik import chain as ch
from ..protocol.v1 import Flag
from ..protocol.v1 import JointSource as S
from ..shm import layouts
from . import address

if TYPE_CHECKING:
    from ..upper_body import assemble

MAX_K = 3
CHAIN = np.dtype([
    ("k", "<i4"), ("hinge", "<i4"), ("joints", "<i4", (MAX_K,)), ("end", "<i4"),
    ("root_offset", "<f8", (3,)), ("offsets", "<f8", (MAX_K, 3)), ("axis", "<f8", (3,)),
    ("max_flex", "<f8"), ("collar_weight", "<f8"), ("collar_max_turn", "<f8"), ("reach_margin", "<f8"),
    ("exact", "<f8"),
], align=True)
PARAMS = np.dtype([
    ("neck", CHAIN), ("arm", CHAIN, (2,)),
    ("off_head", "<f8", (3,)), ("off_neck", "<f8", (3,)), ("hmd_pos", "<f8", (3,)), ("hmd_rot_inv", "<f8", (4,)),
    ("ctrl_pos", "<f8", (2, 3)), ("ctrl_rot_inv", "<f8", (2, 4)), ("hmd_off_inv", "<f8", (4,)), ("up", "<f8", (3,)),
    ("lift", "<f8", (3,)), ("cos_half_changed", "<f8"), ("max_abs_pos", "<f8"), ("unit_tol", "<f8"),
    ("span_lo", "<f8"), ("span_hi", "<f8"), ("default_span", "<f8"), ("max_reach", "<f8"),
    ("floor_y", "<f8"), ("pelvis_max_height", "<f8"), ("spine_length", "<f8"), ("default_head_height", "<f8"),
    ("off_spine", "<f8", (3, 3)),
    ("target_index", "<i4", (8,)), ("spine3", "<i4"), ("slot", "<i4", (3,)),
    ("smp_t", "<i4"), ("smp_flags", "<i4"), ("smp_dev_valid", "<i4"), ("smp_dev_pos", "<i4"), ("smp_dev_rot", "<i4"),
    ("smp_arm_span", "<i4"), ("smp_head_height", "<i4"), ("smp_t_clock", "<i4"), ("limit_spine3", "<i4"),
    ("skel_set", "<i4"), ("skel_span", "<u4"), ("skel_head_height", "<u4"),
    ("pose_t", "<i4"), ("pose_flags", "<i4"), ("pose_root", "<i4"), ("pose_quats", "<i4"), ("pose_src", "<i4"),
    ("pose_conf", "<i4"), ("pose_valid", "<i4"), ("pose_size", "<i4"),
    ("flag_ground_truth", "<u4"), ("flag_out_of_reach", "<u4", (2,)),
    ("conf_template", "<f4", (24,)), ("src_template", "u1", (24,)), ("valid_template", "u1", (24,)),
    ("src_ccd", "u1"), ("src_learned", "u1"), ("chest_tau_s", "<f8"), ("chest_gap_ns", "<i8"),
    ("swivel_prior", "<f8", (2, 4)), ("swivel_shrink", "<f8"), ("swivel_fade_cos", "<f8"),
    ("swivel_w", "<f8", (2, 136)), ("swivel_max_turn", "<f8"), ("hand_inputs", "<i4"),
], align=True)
WORK = np.dtype([
    ("t", "<i8"), ("hmd_pos", "<f8", (3,)), ("hmd_rot", "<f8", (4,)),
    ("ctrl_pos", "<f8", (2, 3)), ("ctrl_rot", "<f8", (2, 4)), ("heading", "<f8", (4,)), ("span", "<f8"),
    ("max_y", "<f8"),
    ("residual", "<f8", (3,)), ("ccd", "<i4", (3,)), ("flags", "<u4"), ("x", "<f4", (22,)), ("y", "<f4", (32,)),
    ("clock", "<i8"), ("chest", "<f8", (4,)), ("neck", "<f8", (4,)), ("chest_t", "<i8"), ("chest_set", "<i4"),
], align=True)

# vt_ccd_run's bits (csrc/vt_ccd.h) and vt_ub_finish's (csrc/upper.c).
CCD_ITER_MASK, CCD_REACHABLE, CCD_CONVERGED = 0xFFFF, 1 << 16, 1 << 17
UNREACHABLE = {"left": 1, "right": 2}
NOT_CONVERGED = {"left": 4, "right": 8}
NONFINITE = 16
LOWERED = 32
RESCALE = 2                  # vt_ub_prepare: set the skeleton for the sample's calibration, then again

_P = ctypes.c_void_p


_bound: list[ctypes.CDLL] = []


def bind(lib: ctypes.CDLL) -> ctypes.CDLL:
    """Declare the functions' types (once per library) and check the struct layouts."""
    if any(lib is b for b in _bound):
        return lib
    for name, args, res in (
            ("vt_ccd_chain_size", [], ctypes.c_int), ("vt_ub_params_size", [], ctypes.c_int),
            ("vt_ub_work_size", [], ctypes.c_int),
            ("vt_ccd_solve", [_P, _P, _P, _P, _P, ctypes.c_double, ctypes.c_int, _P, _P], ctypes.c_int),
            ("vt_ub_prepare", [_P, _P, _P, ctypes.c_int], ctypes.c_int),
            ("vt_ub_finish", [_P, _P, ctypes.c_double, ctypes.c_int, _P, _P], ctypes.c_int)):
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res
    for name, dt in (("vt_ccd_chain_size", CHAIN), ("vt_ub_params_size", PARAMS), ("vt_ub_work_size", WORK)):
        got = getattr(lib, name)()
        if got != dt.itemsize:
            raise OSError(f"compiled library: {name}() = {got}, numpy layout has {dt.itemsize} bytes")
    _check_layouts()
    _bound.append(lib)
    return lib


def chain_struct(c: ch.Chain) -> np.ndarray:
    """``c`` (and ccd's limits) as the C ``vt_chain``; refuses what the C code does not handle."""
    if len(c.joints) > MAX_K or len(c.hinge) > 1 or 0 in c.hinge:
        raise ValueError(f"compiled CCD handles chains of ≤ {MAX_K} joints with at most one hinge, "
                         f"not the first joint; got {len(c.joints)} joints, hinges at {sorted(c.hinge)}")
    sc = ch.scalar_chain(c)
    out = np.zeros((), CHAIN)
    k = len(c.joints)
    out["k"] = k
    out["hinge"] = next(iter(sc.hinge), -1)
    out["joints"][:k] = c.joints
    out["end"] = c.end
    out["root_offset"] = sc.root_offset
    out["offsets"][:k] = sc.offsets
    if sc.hinge:
        out["axis"] = next(iter(sc.hinge.values()))
    out["max_flex"] = ch.ELBOW_MAX_FLEX
    out["collar_weight"] = ccd.COLLAR_WEIGHT
    out["collar_max_turn"] = ccd.COLLAR_MAX_TURN
    out["reach_margin"] = ccd._REACH_MARGIN
    out["exact"] = ccd._EXACT
    return out


class CompiledCCD:
    """``ik.ccd.solve`` in C: same arguments and ``Result``."""

    def __init__(self, lib: ctypes.CDLL) -> None:
        self._fn = bind(lib).vt_ccd_solve
        self._chains: dict[int, tuple[ch.Chain, np.ndarray, int]] = {}
        # One buffer for every argument: base_pos, base_rot, local0, target, local_out, residual.
        self._at = (0, 3, 7, 7 + 4 * MAX_K, 10 + 4 * MAX_K, 10 + 8 * MAX_K)
        self._io = np.zeros(self._at[-1] + 1)
        base = address(self._io)
        self._a = [base + 8 * o for o in self._at]

    def _chain(self, c: ch.Chain) -> tuple[int, int]:
        hit = self._chains.get(id(c))
        if hit is None or hit[0] is not c:
            st = chain_struct(c)
            hit = (c, st, address(st))
            self._chains[id(c)] = hit                # holding c keeps its id from being reused
        return hit[2], len(c.joints)

    def solve(self, c: ch.Chain, base_pos: np.ndarray, base_rot: np.ndarray, local0: np.ndarray,
              target: np.ndarray, tol: float = ccd.DEFAULT_TOL, max_iter: int = ccd.DEFAULT_MAX_ITER) -> ccd.Result:
        addr, k = self._chain(c)
        io, at, a = self._io, self._at, self._a
        io[0:3] = base_pos
        io[3:7] = base_rot
        io[7:7 + 4 * k] = np.asarray(local0, dtype=np.float64).reshape(-1)
        io[at[3]:at[3] + 3] = target
        r = self._fn(addr, a[0], a[1], a[2], a[3], tol, max_iter, a[4], a[5])
        if r < 0:
            raise ValueError("CCD target is not finite")
        return ccd.Result(io[at[4]:at[4] + 4 * k].reshape(k, 4).copy(), float(io[at[5]]), r & CCD_ITER_MASK,
                          bool(r & CCD_REACHABLE), bool(r & CCD_CONVERGED))


def set_skeleton(p: np.ndarray, sk: assemble.Skeleton, arm_span: np.float32, head_height: np.float32) -> None:
    """Put skeleton ``sk`` into the params ``p``, for samples whose float32 arm span and head
    height are these (bit for bit)."""
    p["neck"] = chain_struct(sk.neck)
    for k, side in enumerate(("left", "right")):
        p["arm"][k] = chain_struct(sk.arms[side])
    p["off_head"], p["off_neck"] = sk.off_head, sk.off_neck
    p["skel_span"] = np.float32(arm_span).view(np.uint32)
    p["skel_head_height"] = np.float32(head_height).view(np.uint32)
    p["skel_set"] = 1


def solver_params(floor_y: float | None = None, chest_tau_s: float = 0.0, arm_swivel: float = 0.0,
                  swivel_weights: dict[str, tuple[float, ...]] | None = None, hands: bool = False) -> np.ndarray:
    """The ``vt_ub_params`` of ``UpperBodySolver``: its chains, rig, limits, templates and the
    record layouts; ``floor_y`` its floor (None: spine3 unlimited), ``chest_tau_s`` its chest
    smoothing (``upper_body.chest``; 0: off), ``arm_swivel`` its share of the arms' learned swivel
    (``upper_body.swivel``; 0: off) with ``swivel_weights`` (None: the hand vote), ``hands`` whether
    its network takes the controllers' rotations (``features.build_inputs``).  The skeleton is the
    default one, not yet bound to a calibration (``set_skeleton``)."""
    from ..upper_body import assemble, chest, features, swivel
    from ..upper_body import solver as sv
    p = np.zeros((), PARAMS)
    sk = assemble.DEFAULT_SKELETON
    p["neck"] = chain_struct(sk.neck)
    for k, side in enumerate(("left", "right")):
        p["arm"][k] = chain_struct(sk.arms[side])
        p["ctrl_pos"][k] = rig.WRIST_TO_CONTROLLER_POS[side]
        p["ctrl_rot_inv"][k] = s.conj(s.quat(rig.WRIST_TO_CONTROLLER_ROT[side]))
        p["flag_out_of_reach"][k] = int(sv.OUT_OF_REACH[side])
    p["off_head"], p["off_neck"] = sk.off_head, sk.off_neck
    p["hmd_pos"], p["hmd_rot_inv"] = rig.HEAD_TO_HMD_POS, s.conj(s.quat(rig.HEAD_TO_HMD_ROT))
    p["hmd_off_inv"], p["up"] = features._HMD_OFF_INV, features._UP
    p["lift"] = sv._LIFT
    p["cos_half_changed"] = sv._COS_HALF_CHANGED
    p["max_abs_pos"], p["unit_tol"] = sv._MAX_ABS_POS, sv._UNIT_TOL
    p["span_lo"], p["span_hi"] = ARM_SPAN_RANGE
    p["default_span"] = features.default_arm_span()
    p["max_reach"] = features.MAX_REACH
    p["limit_spine3"] = 0 if floor_y is None else 1
    p["floor_y"] = 0.0 if floor_y is None else floor_y
    p["pelvis_max_height"], p["spine_length"] = assemble.PELVIS_MAX_HEIGHT, assemble.SPINE_LENGTH
    p["default_head_height"] = assemble.DEFAULT_HEAD_HEIGHT
    p["off_spine"] = smpl.DEFAULT_OFFSETS[[smpl.J["spine1"], smpl.J["spine2"], smpl.J["spine3"]]]
    p["target_index"] = features.TARGET_INDICES
    p["spine3"] = smpl.J["spine3"]
    p["slot"] = (layouts.HMD, layouts.LEFT, layouts.RIGHT)
    for name in ("t", "flags", "dev_valid", "dev_pos", "dev_rot", "arm_span", "head_height", "t_clock"):
        p[f"smp_{name}"] = _field(layouts.TRACKER_SAMPLE, "t_sample" if name == "t" else name)[1]
    for name in ("t", "flags", "root", "quats", "src", "conf", "valid"):
        p[f"pose_{name}"] = _field(layouts.POSE, "t_sample" if name == "t" else name)[1]
    p["pose_size"] = layouts.POSE.itemsize
    p["flag_ground_truth"] = int(Flag.GROUND_TRUTH)
    p["conf_template"], p["src_template"], p["valid_template"] = sv._CONF_TEMPLATE, sv._SRC_TEMPLATE, \
        sv._VALID_TEMPLATE
    p["src_ccd"], p["src_learned"] = int(S.CCD), int(S.LEARNED_IK)
    p["chest_tau_s"] = chest_tau_s
    p["chest_gap_ns"] = int(round(chest.GAP_S * 1e9))
    p["swivel_prior"] = (swivel.PRIOR["left"], swivel.PRIOR["right"])
    p["swivel_shrink"] = arm_swivel
    p["swivel_fade_cos"] = swivel.FADE_COS
    if p["swivel_w"].shape[1] != swivel.N_WEIGHTS or swivel.N_FEATURES != 16:
        raise OSError(f"swivel has {swivel.N_FEATURES} features: the compiled upper body needs updating")
    w = swivel.HAND_VOTE if swivel_weights is None else swivel_weights
    p["swivel_w"] = (w["left"], w["right"])
    p["swivel_max_turn"] = swivel.MAX_TURN
    if WORK["x"].shape[0] != features.N_INPUTS + features.N_HAND_INPUTS:
        raise OSError("features.N_HAND_INPUTS changed: the compiled upper body needs updating")
    p["hand_inputs"] = int(hands)
    return p


def _field(dt: np.dtype, name: str) -> tuple[np.dtype, int]:
    """(dtype, byte offset) of a record field."""
    fields = dt.fields
    if fields is None or name not in fields:
        raise OSError(f"record layout has no field {name!r}: the compiled upper body needs updating")
    return fields[name][0], fields[name][1]


def _check_layouts() -> None:
    """The C code reads these fields with these types; a changed layout must fail here."""
    want = {"t_sample": "<i8", "flags": "<u4", "dev_valid": "|u1", "dev_pos": "<f8", "dev_rot": "<f8",
            "arm_span": "<f4", "head_height": "<f4", "t_clock": "<i8"}
    for name, code in want.items():
        if _field(layouts.TRACKER_SAMPLE, name)[0].base.str != code:
            raise OSError(f"TRACKER_SAMPLE.{name} is not {code}: the compiled upper body needs updating")
    want = {"t_sample": "<i8", "flags": "<u4", "root": "<f8", "quats": "<f4", "src": "|u1", "conf": "<f4",
            "valid": "|u1"}
    for name, code in want.items():
        if _field(layouts.POSE, name)[0].base.str != code:
            raise OSError(f"POSE.{name} is not {code}: the compiled upper body needs updating")
    if _field(layouts.TRACKER_SAMPLE, "dev_pos")[0].shape[1:] != (3,) or \
            _field(layouts.TRACKER_SAMPLE, "dev_rot")[0].shape[1:] != (4,):
        raise OSError("TRACKER_SAMPLE device arrays changed shape: the compiled upper body needs updating")


class UpperBodyKernel:
    """One solver's compiled state: its parameters, work struct and a copy of the sample."""

    def __init__(self, lib: ctypes.CDLL, heading_frame: bool, floor_y: float | None = None,
                 chest_tau_s: float = 0.0, arm_swivel: float = 0.0,
                 swivel_weights: dict[str, tuple[float, ...]] | None = None, hands: bool = False) -> None:
        bind(lib)
        self.params = solver_params(floor_y, chest_tau_s, arm_swivel, swivel_weights, hands)
        self.work = np.zeros((), WORK)
        self.sample = np.zeros((), layouts.TRACKER_SAMPLE)
        self.last = np.zeros((), layouts.POSE)     # the last good record, written by finish
        from ..upper_body import features
        n = features.N_INPUTS + features.N_HAND_INPUTS * hands
        self.x = self.work["x"][:n].reshape(1, n)  # views into work: the ONNX input / output
        self.y = self.work["y"]
        self.heading = 1 if heading_frame else 0
        self._prepare, self._finish = lib.vt_ub_prepare, lib.vt_ub_finish
        self._ap, self._aw = address(self.params), address(self.work)
        self._as, self._al = address(self.sample), address(self.last)

    def prepare(self, sample_addr: int | None) -> int:
        """Checks and network inputs of the sample at ``sample_addr`` (None: ``self.sample``);
        0: go on (``self.x`` is filled), ``RESCALE``: ``set_skeleton`` for the sample's
        calibration and call again, else leave the sample to the Python reference."""
        return self._prepare(self._ap, self._as if sample_addr is None else sample_addr, self._aw, self.heading)

    def set_skeleton(self, sk: assemble.Skeleton, arm_span: np.float32, head_height: np.float32) -> None:
        """Solve on ``sk`` the samples with this (float32) calibration (``set_skeleton``)."""
        set_skeleton(self.params, sk, arm_span, head_height)

    def finish(self, tol: float, max_iter: int, rec_addr: int) -> int:
        """Assembly, CCD and the record at ``rec_addr`` from ``self.y``; status bits."""
        return self._finish(self._ap, self._aw, tol, max_iter, rec_addr, self._al)

