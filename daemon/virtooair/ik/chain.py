"""Arm (and neck) chains on the SMPL skeleton, shared by the Limb, CCD and FABRIK solvers.

A chain is a run of rotating joints ``joints`` ending at an end effector ``end``; it
hangs off a fixed base joint (spine3 for the arms) whose world pose is given.  Local
rotations are SMPL's.  The elbow is a hinge: flexion is a rotation about a fixed axis
of its own frame (−y on the left, +y on the right: in the T-pose with palms down the
forearm swings forward; checked on the retargeted CMU data, flexion 4°…137°).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from ..core import quat, smpl
from ..core import scalar as s

HINGE_AXIS: Final[dict[str, np.ndarray]] = {"left": np.array([0.0, -1.0, 0.0]),
                                            "right": np.array([0.0, 1.0, 0.0])}
ELBOW_MAX_FLEX: Final[float] = np.deg2rad(160.0)


@dataclass(frozen=True)
class Chain:
    joints: tuple[int, ...]          # rotating joints, root first
    end: int                         # end effector joint
    offsets: np.ndarray              # (k, 3): rest offsets of joints[1:] and end, in parent frames
    root_offset: np.ndarray          # offset of joints[0] from the base joint
    hinge: dict[int, np.ndarray]     # position in chain → local hinge axis

    @property
    def lengths(self) -> np.ndarray:
        return np.linalg.norm(self.offsets, axis=-1)


def arm(side: str, offsets: np.ndarray = smpl.DEFAULT_OFFSETS) -> Chain:
    """collar → shoulder → elbow, end effector = wrist; base = spine3."""
    js = tuple(smpl.J[f"{side}_{n}"] for n in ("collar", "shoulder", "elbow"))
    end = smpl.J[f"{side}_wrist"]
    offs = np.stack([offsets[j] for j in js[1:] + (end,)])
    return Chain(js, end, offs, offsets[js[0]].copy(), {2: HINGE_AXIS[side]})


def neck(offsets: np.ndarray = smpl.DEFAULT_OFFSETS) -> Chain:
    """neck, end effector = head; base = spine3."""
    return Chain((smpl.J["neck"],), smpl.J["head"], offsets[smpl.J["head"]][None].copy(),
                 offsets[smpl.J["neck"]].copy(), {})


def forward(chain: Chain, base_pos: np.ndarray, base_rot: np.ndarray,
            local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions (k+1, 3) (chain joints then end) and global rotations (k, 4)."""
    k = len(chain.joints)
    pos = np.empty((k + 1, 3))
    rot = np.empty((k, 4))
    pos[0] = base_pos + quat.rotate(base_rot, chain.root_offset)
    g = base_rot
    for i in range(k):
        g = quat.mul(g, local[i])
        rot[i] = g
        pos[i + 1] = pos[i] + quat.rotate(g, chain.offsets[i])
    return pos, rot


@dataclass(frozen=True)
class ScalarChain:
    """A chain's constants as float tuples, for the scalar solvers (``scalar_chain``)."""
    root_offset: s.Vec
    offsets: tuple[s.Vec, ...]
    hinge: dict[int, s.Vec]


_SCALAR: dict[int, tuple[Chain, ScalarChain]] = {}


def scalar_chain(c: Chain) -> ScalarChain:
    """``c`` as tuples, built once per Chain object."""
    hit = _SCALAR.get(id(c))
    if hit is not None and hit[0] is c:
        return hit[1]
    sc = ScalarChain(s.vec(c.root_offset), tuple(s.vec(o) for o in c.offsets),
                     {i: s.unit(s.vec(a)) for i, a in c.hinge.items()})
    if len(_SCALAR) > 256:              # module constants and the calibrated users' chains
        _SCALAR.clear()                 # (assemble.skeleton); this only bounds tests and evaluations
    _SCALAR[id(c)] = (c, sc)            # holding c keeps its id from being reused
    return sc


def forward_scalar(sc: ScalarChain, base_pos: s.Vec, base_rot: s.Quat,
                   local: list[s.Quat]) -> tuple[list[s.Vec], list[s.Quat]]:
    """``forward`` on tuples: joint positions (k+1) and global rotations (k)."""
    p = s.add(base_pos, s.rotate(base_rot, sc.root_offset))
    pos, rot = [p], []
    g = base_rot
    for q, off in zip(local, sc.offsets, strict=True):
        g = s.mul(g, q)
        rot.append(g)
        p = s.add(p, s.rotate(g, off))
        pos.append(p)
    return pos, rot


def parent_rot(base_rot: np.ndarray, rot: np.ndarray, i: int) -> np.ndarray:
    return base_rot if i == 0 else rot[i - 1]


def flexion(local_elbow: np.ndarray, axis: np.ndarray) -> float:
    """Signed rotation angle of the elbow about its hinge axis (twist part)."""
    _, tw = quat.swing_twist(local_elbow, axis)
    return float(2.0 * np.arctan2(tw[:3] @ axis, tw[3]))


def rest_bent(chain: Chain, flex: float = np.deg2rad(30.0)) -> np.ndarray:
    """Local rotations of a relaxed start pose: identity with the elbow flexed a little."""
    local = quat.identity((len(chain.joints),))
    for i, ax in chain.hinge.items():
        local[i] = quat.from_axis_angle(ax, flex)
    return local


def hinge_angles_for_distance(u: np.ndarray, w: np.ndarray, axis: np.ndarray,
                              dist: float) -> tuple[float, float] | None:
    """Both angles θ with |u + R(axis, θ)·w| = dist (u, w, axis in one frame), or None.

    |u + R w|² = |u|² + |w|² + 2(u∥w∥ + |u⊥||w⊥| cos(θ + θ0)): a closed form, which lets a
    hinge fix the chain's reach in one step.
    """
    au, aw = u @ axis, w @ axis
    pu, pw = u - au * axis, w - aw * axis
    r = float(np.linalg.norm(pu) * np.linalg.norm(pw))
    if r < 1e-12:
        return None
    c = (dist * dist - u @ u - w @ w - 2 * au * aw) / (2 * r)
    if c > 1.0 + 1e-12 or c < -1.0 - 1e-12:
        return None
    th0 = float(np.arctan2(np.cross(pu, pw) @ axis, pu @ pw))
    ac = float(np.arccos(np.clip(c, -1.0, 1.0)))
    return ac - th0, -ac - th0
