"""Several cameras, no calibration: one leg estimate from every camera's latest view.

Each camera's legs stage solves the legs in the *pelvis* frame (its extrinsics, learned
from the upper body, relate its axes to the published pelvis), so the views' local
rotations are directly comparable and need no camera-to-camera calibration.  Per joint:

* a view counts when its estimate is fresh (``max_age_s`` before the newest view's),
  its person fits the published upper body (``trust`` ≥ ``min_trust``: a camera seeing
  a bystander, or one just moved, is left out — ``rejected``) and the joint is seen
  (confidence ≥ ``min_confidence``; with none seen, the best unseen ones stand in and the
  joint stays below that confidence);
* weight = joint confidence² × view trust × freshness (1 for the newest view, falling
  linearly to 0 at ``max_age_s`` older);
* agreement: a view further than ``agree_deg`` from most of the others *and* from the
  reference (the body as last published, which the devices drive) is dropped;
  without a reference only a lone dissenter among three or more views is;
* the kept views are averaged robustly: sign-aligned weighted chordal mean, then once
  more with each view down-weighted by its angle to that mean (Cauchy, ``ROBUST_DEG``).

The combined estimate carries the newest view's capture time (the other views are at
most a frame older and weigh less for it; a weighted mean time would step by a few ms
and make the predictor's velocity noisy), the best kept confidence per joint, and the
hip centre averaged over the trusted views that located it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import quat
from ..protocol.v1 import Flag

_CAMERA_OK, _PERSON = int(Flag.CAMERA_OK), int(Flag.PERSON_VISIBLE)
AGREE_DEG = 35.0     # views further apart than this disagree (landmark noise gives ~10-20°)
ROBUST_DEG = 15.0    # scale of the robust re-weighting
MIN_TRUST = 0.5      # = the legs stage's ``mismatch`` flag


@dataclass(frozen=True)
class ViewEstimate:
    """One camera's latest legs, as the legs ring carries them."""
    t: int                           # capture time (ns)
    local: np.ndarray | None         # (8, 4) SMPL local rotations of smpl.LOWER_BODY, or None
    confidence: np.ndarray           # (8,)
    flags: int                       # protocol Flag bits (CAMERA_OK, PERSON_VISIBLE)
    hip: np.ndarray | None = None    # (3,) hip centre in the universe
    hip_confidence: float = 0.0
    trust: float = 1.0               # upper-body fit of the view (camera_legs.extrinsics)


@dataclass
class Combined:
    """The views' joint estimate, and how each view took part in it."""
    t: int
    local: np.ndarray | None
    confidence: np.ndarray
    flags: int
    hip: np.ndarray | None
    hip_confidence: float
    weights: np.ndarray              # (V,) each view's share of the joints' weight (0..1)
    dropped: np.ndarray              # (V,) bool: the view was dropped at some joint for disagreeing
    rejected: np.ndarray             # (V,) bool: the view was fresh but left out for its misfit


@dataclass
class ViewsState:
    views: list[ViewEstimate | None]
    t: int = 0                       # time of the last combination
    counts: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    """(V, 2) dropped / rejected estimates per view since the counts were last taken."""

    def copy(self) -> ViewsState:
        return ViewsState(list(self.views), self.t, self.counts.copy())


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) between unit quaternions (any leading axes)."""
    return 2.0 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0))


def weighted_mean(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Chordal weighted mean of unit quaternions (K, 4) (signs aligned to the heaviest)."""
    q = np.asarray(q, float)
    ref = q[int(np.argmax(w))]
    q = np.where((q @ ref)[:, None] < 0, -q, q)
    m = (w[:, None] * q).sum(0)
    n = np.linalg.norm(m)
    return ref if n < 1e-12 else m / n


def robust_mean(q: np.ndarray, w: np.ndarray, scale_deg: float = ROBUST_DEG) -> np.ndarray:
    """Weighted mean, then once more with Cauchy weights on each rotation's angle to it."""
    m = weighted_mean(q, w)
    a = np.rad2deg(_angle(q, m[None]))
    return weighted_mean(q, w / (1.0 + (a / scale_deg) ** 2))


def agreeing(q: np.ndarray, w: np.ndarray, reference: np.ndarray | None,
             agree_deg: float = AGREE_DEG) -> np.ndarray:
    """(K,) bool: the rotations to keep.  One is dropped when it is further than
    ``agree_deg`` from more than half of the others and from ``reference``; without a
    reference only when there are three or more.  Never all: with every one dropped, the
    one nearest the reference (else the heaviest) stays."""
    k = len(q)
    keep = np.ones(k, bool)
    if k < 2:
        return keep
    lim = np.deg2rad(agree_deg)
    for i in range(k):
        others = np.arange(k) != i
        near = int(np.sum(_angle(q[others], q[i][None]) <= lim))
        far_others = 2 * near < k - 1            # agrees with fewer than half of the others
        far_ref = bool(_angle(q[i], reference) > lim) if reference is not None else k >= 3
        keep[i] = not (far_others and far_ref)
    if not keep.any():
        best = int(np.argmin(_angle(q, reference[None]))) if reference is not None else int(np.argmax(w))
        keep[best] = True
    return keep


class ViewCombiner:
    def __init__(self, n_views: int, max_age_s: float, min_confidence: float, agree_deg: float = AGREE_DEG,
                 min_trust: float = MIN_TRUST) -> None:
        self.n = n_views
        self.max_age_ns = int(max_age_s * 1e9)
        self.min_confidence = min_confidence
        self.agree_deg = agree_deg
        self.min_trust = min_trust
        self.state = ViewsState([None] * n_views, counts=np.zeros((n_views, 2), np.int64))
        self.last: Combined | None = None    # the last combination (for telemetry only)

    def take_counts(self) -> np.ndarray:
        """(V, 2) dropped / rejected estimates per view since the last call."""
        c = self.state.counts
        self.state.counts = np.zeros_like(c)
        return c

    def add(self, view: int, est: ViewEstimate, reference: np.ndarray | None = None) -> Combined:
        """Take camera ``view``'s new estimate and combine all views as of now;
        ``reference``: (8, 4) the legs as last published, or None."""
        st = self.state
        st.views = list(st.views)
        st.views[view] = est
        out = self.combine(reference)
        st.t = out.t
        counts = st.counts.copy()
        counts[view, 0] += int(out.dropped[view])
        counts[view, 1] += int(out.rejected[view])
        st.counts = counts
        self.last = out
        return out

    def combine(self, reference: np.ndarray | None = None) -> Combined:
        views = self.state.views
        nj = next((len(v.confidence) for v in views if v is not None), 8)
        newest = max((v.t for v in views if v is not None), default=0)
        fresh = [v is not None and newest - v.t <= self.max_age_ns for v in views]
        flags = 0
        for v, f in zip(views, fresh, strict=True):
            if f and v is not None:
                flags |= v.flags & _CAMERA_OK
        rejected = np.array([f and v is not None and v.local is not None and v.trust < self.min_trust
                             for v, f in zip(views, fresh, strict=True)])
        use = [k for k, (v, f) in enumerate(zip(views, fresh, strict=True))
               if f and v is not None and v.local is not None and v.flags & _PERSON and not rejected[k]]
        weights = np.zeros(self.n)
        dropped = np.zeros(self.n, bool)
        hip, hip_conf = self._hip(use, newest)
        if not use:
            return Combined(max(newest, self.state.t), None, np.zeros(nj), flags, hip, hip_conf,
                            weights, dropped, rejected)
        vs: list[ViewEstimate] = [v for k in use if (v := views[k]) is not None]
        age = np.array([1.0 - (newest - v.t) / max(self.max_age_ns, 1) for v in vs])
        trust = np.array([v.trust for v in vs])
        q_all = np.stack([np.asarray(v.local, float) for v in vs])
        c_all = np.stack([np.asarray(v.confidence, float) for v in vs])
        out_q = quat.identity((nj,))
        out_c = np.zeros(nj)
        t_w = np.zeros(len(use))
        for j in range(nj):
            c = c_all[:, j]
            cand = np.flatnonzero(c >= self.min_confidence)
            if not len(cand):
                cand = np.flatnonzero(c >= c.max() - 1e-9) if c.max() > 0 else np.arange(len(use))
            w = np.maximum(c[cand], 1e-3) ** 2 * trust[cand] * np.maximum(age[cand], 1e-3)
            q = quat.normalize(q_all[cand, j])
            keep = agreeing(q, w, None if reference is None else quat.normalize(reference[j]), self.agree_deg)
            for i in cand[~keep]:
                dropped[use[i]] = True
            out_q[j] = quat.canonical(robust_mean(q[keep], w[keep]))
            out_c[j] = float(c[cand[keep]].max())
            t_w[cand[keep]] += w[keep]
        total = t_w.sum()
        for i, k in enumerate(use):
            weights[k] = t_w[i] / total if total > 0 else 0.0
        return Combined(max(newest, self.state.t), out_q, out_c, flags | _PERSON, hip, hip_conf, weights, dropped,
                        rejected)

    def _hip(self, use: list[int], newest: int) -> tuple[np.ndarray | None, float]:
        """The hip centre: weighted mean over the trusted fresh views that located it."""
        hs, ws, cs = [], [], []
        for k in use:
            v = self.state.views[k]
            if v is None or v.hip is None or v.hip_confidence <= 0:
                continue
            age = 1.0 - (newest - v.t) / max(self.max_age_ns, 1)
            hs.append(np.asarray(v.hip, float))
            ws.append(v.hip_confidence * v.trust * max(age, 1e-3))
            cs.append(v.hip_confidence)
        if not hs:
            return None, 0.0
        w = np.array(ws)
        return (np.array(hs) * w[:, None]).sum(0) / w.sum(), float(max(cs))
