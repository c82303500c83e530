"""The model inputs for one tracker sample, on Python floats.

The same numbers as ``features`` (which the trainer uses on whole motions), written per
sample without numpy's per-call overhead: on the publish path a few dozen small numpy
calls would cost ~1 ms a frame, these cost tens of µs.  ``tests/learned_legs`` checks that
both agree.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..core import rig, smpl
from ..core import scalar as S
from ..upper_body.features import heading_scalar as heading
from . import features as F

_OFF = [S.vec(o) for o in np.asarray(smpl.DEFAULT_OFFSETS, np.float64)]
_HEAD, _LW, _RW, _S3 = smpl.J["head"], smpl.J["left_wrist"], smpl.J["right_wrist"], smpl.J["spine3"]
_NEEDED = sorted({j for end in (_HEAD, _LW, _RW) for j in smpl.chain_to_root(end)})
_HMD_POS, _HMD_ROT = S.vec(rig.HEAD_TO_HMD_POS), S.quat(rig.HEAD_TO_HMD_ROT)
_CTRL = [(S.vec(rig.WRIST_TO_CONTROLLER_POS[s]), S.quat(rig.WRIST_TO_CONTROLLER_ROT[s])) for s in ("left", "right")]


def matrix(q: S.Quat) -> tuple[float, ...]:
    """Row-major 3 × 3 rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))


def six_d(q: S.Quat) -> tuple[float, ...]:
    """First two matrix columns (``features._six_d``)."""
    m = matrix(q)
    return (m[0], m[3], m[6], m[1], m[4], m[7])


def devices(root, local) -> tuple[S.Vec, S.Quat, S.Vec, S.Vec, S.Quat]:
    """(headset position, rotation, left and right controller positions, spine3 world
    rotation) of a pose (root (3,), local (24, 4)), as ``dataset.virtual_vive`` makes them."""
    q = local.tolist() if isinstance(local, np.ndarray) else local
    gp: dict[int, S.Vec] = {0: S.vec(root)}
    gr: dict[int, S.Quat] = {0: S.normalize(tuple(q[0]))}
    for j in _NEEDED[1:]:
        p = smpl.PARENTS[j]
        gp[j] = S.add(gp[p], S.rotate(gr[p], _OFF[j]))
        gr[j] = S.mul(gr[p], S.normalize(tuple(q[j])))
    hp = S.add(gp[_HEAD], S.rotate(gr[_HEAD], _HMD_POS))
    hr = S.normalize(S.mul(gr[_HEAD], _HMD_ROT))
    lp = S.add(gp[_LW], S.rotate(gr[_LW], _CTRL[0][0]))
    rp = S.add(gp[_RW], S.rotate(gr[_RW], _CTRL[1][0]))
    return hp, hr, lp, rp, gr[_S3]


@dataclass
class WindowState:
    """The device samples a ``Window`` holds (times, device poses); copied whole for pre-warm."""
    t: deque[int] = field(default_factory=deque)
    v: deque[tuple] = field(default_factory=deque)

    def copy(self) -> WindowState:
        return WindowState(deque(self.t), deque(self.v))   # the items are immutable tuples


class Window:
    """The causal device window (``features.device_window``, ``features.window_frames``) on floats:
    each window frame is the sample nearest its target time (the oldest one while the
    history is shorter than the window, as training pads at a motion's start)."""

    def __init__(self, window: int = F.WINDOW, step_s: float = F.STEP_S, floor_y: float = 0.0) -> None:
        self.window, self.step_ns, self.floor_y = window, int(round(step_s * 1e9)), floor_y
        self.state = WindowState()

    def reset(self) -> None:
        self.state = WindowState()

    def push(self, t_ns: int, hp: S.Vec, hr: S.Quat, lp: S.Vec, rp: S.Vec) -> tuple[list[float], S.Quat]:
        """Add one sample; (device features (WINDOW·15), the current heading)."""
        if self.state.t and t_ns <= self.state.t[-1]:
            self.reset()
        st = self.state
        st.t.append(int(t_ns))
        st.v.append((hp, hr, lp, rp))
        horizon = (self.window - 1) * self.step_ns + self.step_ns // 2
        while len(st.t) > 2 and st.t[1] <= t_ns - horizon:
            st.t.popleft()
            st.v.popleft()
        h = heading(hr)
        hc = S.conj(h)
        o = (hp[0], F.window_floor(self.floor_y, hp[1]), hp[2])
        times = st.t
        out: list[float] = []
        k = len(times) - 1
        for w in range(self.window):
            want = t_ns - w * self.step_ns
            while k > 0 and abs(times[k - 1] - want) <= abs(times[k] - want):
                k -= 1                              # the sample nearest the target time
            p, r, a, b = st.v[k]
            out += S.rotate(hc, S.sub(p, o))
            out += six_d(S.mul(hc, r))
            out += S.rotate(hc, S.sub(a, o))
            out += S.rotate(hc, S.sub(b, o))
        return out, h


class Camera:
    """The newest camera legs estimate, prepared once: world thighs, the 6D and the bases
    of the other joints; per sample only the thighs turn into the heading frame."""

    def __init__(self, t_ns: int, legs: np.ndarray, conf: np.ndarray, pelvis: S.Quat) -> None:
        self.t_ns = int(t_ns)
        q = [S.normalize(tuple(r)) for r in np.asarray(legs, np.float64).tolist()]
        self.conf = [min(max(float(c), 0.0), 1.0) for c in conf]
        self.thighs = [S.mul(pelvis, q[0]), S.mul(pelvis, q[1])]
        self.rest = q[2:]
        self.rest6 = [v for r in self.rest for v in six_d(r)]

    def features(self, t_ns: int, h: S.Quat) -> list[float]:
        """Camera + base features (``features.camera_features``) at ``t_ns`` in heading ``h``."""
        age = (t_ns - self.t_ns) * 1e-9
        if not (0.0 <= age <= F.MAX_AGE_S):
            return absent()
        hc = S.conj(h)
        th = [S.mul(hc, q) for q in self.thighs]
        x = [1.0, age, *self.conf, *six_d(th[0]), *six_d(th[1]), *self.rest6]
        for q, c in zip(th + self.rest, self.conf, strict=True):
            x += S.canonical(q) if c >= F.BASE_MIN_CONFIDENCE else (0.0, 0.0, 0.0, 1.0)
        return x


def absent() -> list[float]:
    return [0.0] * F.CAMERA_FEATURES + [0.0, 0.0, 0.0, 1.0] * F.N_LEG
