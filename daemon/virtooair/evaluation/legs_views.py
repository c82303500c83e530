"""`virtooair eval legs`, several virtual cameras: the stage (legs stages + fusion) with
one camera in front and with a second one beside it, no calibration.

Per 10 s window (as in ``evaluation.legs``) a front camera is drawn within ±15° of the
user's facing direction, plus one at 90° (side) and one at 45° to either side (±10°),
each 2.5–4 m away, 0.8–2 m high.  Every view has its own landmarks with the occlusion
of its own line of sight (``NoiseModel.view_occlusion``: a leg behind the torso or the
other leg from that camera is noisier or lost; out-of-frame landmarks guessed ~10 cm
off), its own extrinsics learned online from the upper body, its own 30 fps clock (the
second camera's frames fall a fusion frame after the first's), each estimate 40 ms
after its capture.  The fusion combines the views (``fusion.views``).

Rows (``VIEW_ROWS``, and with a lower-body model each again "+ learned": the learned legs
in place of the stance, as the daemon runs by default): the front camera alone, front +
side, front + 45°, all scored on the same frames — every 90 Hz fusion frame with the pelvis in the *front* camera's
view — so the second camera's gain is the difference between rows.
"""
from __future__ import annotations

import numpy as np

from ..camera_legs import extrinsics, solver
from ..camera_legs import synthetic as syn
from ..core import fk, quat
from . import legs as L

VIEW_ROWS: dict[str, tuple[str, ...]] = {
    "1 camera (front)": ("front",),
    "2 cameras (front + side 90°)": ("front", "side"),
    "2 cameras (front + 45°)": ("front", "45"),
}
VIEW_YAW_DEG = {"front": 0.0, "side": 90.0, "45": 45.0}
TARGET_MM = {"knee": 55.0, "foot": 80.0}
"""Two cameras, through the stage (the issue's targets)."""
VIEW_NOISE = syn.NoiseModel(view_occlusion=True, outside_sigma=0.10)
LEARNED = " + learned"
"""Row suffix: the same cameras with the learned legs in place of the stance (the default)."""


def view_camera(rng: np.random.Generator, target: np.ndarray, facing_yaw: float, offset_deg: float) -> syn.Camera:
    """A camera ``offset_deg`` from the facing direction (to a random side), jittered."""
    if offset_deg == 0.0:
        return syn.random_camera(rng, target, max_yaw_deg=15.0, facing_yaw=facing_yaw)
    side = rng.choice((-1.0, 1.0))
    yaw = facing_yaw + side * np.deg2rad(offset_deg + rng.uniform(-10.0, 10.0))
    return syn.random_camera(rng, target, max_yaw_deg=0.0, facing_yaw=yaw)


class _ViewsStage(L._StageFusion):
    """``_StageFusion`` with several cameras: each view its own extrinsics and clock."""

    def __init__(self, fps: float, n_views: int, floor_y: float = 0.0, learned=None) -> None:
        """``learned``: a loaded lower-body model in place of the stance (the daemon's default,
        ``lower_body.with_camera = false``)."""
        from ..config import FusionConfig
        from ..fusion.learned_legs import LearnedLegs
        from ..fusion.lower_body import LowerBodyFuser
        super().__init__(fps, floor_y=floor_y)
        ll = LearnedLegs(None, floor_y, model=learned, with_camera=False) if learned is not None else None
        self.fuser = LowerBodyFuser(FusionConfig(floor_y=floor_y), None, always=True, views=n_views, learned=ll)

    def run_views(self, root: np.ndarray, local: np.ndarray, gpos: np.ndarray,
                  views: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
        """Fused joint positions and local rotations of every frame of a window; ``views``:
        per camera (world landmarks (F, 33, 3), visibility (F, 33), frame indices (F,))."""
        from ..fusion.compose import ComposedPose
        from ..protocol.v1 import Flag, JointSource
        exts = [extrinsics.CameraExtrinsics() for _ in views]
        pending = [0] * len(views)
        out = np.empty(root.shape[:-1] + (24, 3))
        out_q = np.empty(root.shape[:-1] + (24, 4))
        shown_pelvis = np.empty((len(root), 4))
        src = np.full(24, JointSource.LEARNED_IK, np.uint8)
        for i in range(len(root)):
            t = self.t0 + (self.frame + i) * self.dt_ns
            ready = []                                   # (capture frame, view) due by now, in time order
            for k, (_, _, idx) in enumerate(views):
                while pending[k] < len(idx) and (self.frame + idx[pending[k]]) * self.dt_ns + self.t0 \
                        + self.LATENCY_NS <= t:
                    ready.append((int(idx[pending[k]]), k, pending[k]))
                    pending[k] += 1
            for c, k, n in sorted(ready):
                world, vis, _ = views[k]
                ext = exts[k]
                body = gpos[c]
                ext.update(world[n], body, vis[n])
                shown = min(c, i - 1)
                pc = ext.pelvis_in_camera(shown_pelvis[shown]) if ext.converged and shown >= 0 else None
                sol = solver.solve(world[n], vis[n], pelvis_camera=pc, per_leg_hips=len(views) > 1)
                hip = ext.mid_hip_world(world[n], body, vis[n])
                visible = float(sol.confidence.min()) > 0.0
                self.fuser.push_view(k, self.t0 + (self.frame + c) * self.dt_ns, sol.local if visible else None,
                                     sol.confidence, int(Flag.CAMERA_OK | (Flag.PERSON_VISIBLE if visible else 0)),
                                     None if hip is None else hip[0], 0.0 if hip is None else hip[1], ext.trust)
            p = ComposedPose(t_sample=t, root=root[i], quats=local[i].astype(np.float32), src=src.copy(),
                             conf=np.ones(24), flags=0, trackers={})
            f = self.fuser(p)
            shown_pelvis[i] = f.quats[0]
            out_q[i] = f.quats
            out[i], _ = fk.forward_kinematics(f.root, f.quats)
        self.frame += len(root)
        return out, out_q


def evaluate_motion(root: np.ndarray, local: np.ndarray, rng: np.random.Generator, acc: dict[str, L.SystemAcc],
                    fps: float = 90.0, noise: syn.NoiseModel | None = VIEW_NOISE, camera_fps: float = 30.0,
                    mtype: str = "other", rows: dict[str, tuple[str, ...]] = VIEW_ROWS, learned=None) -> None:
    """Add one motion to ``acc`` (row name -> its SystemAcc); ``learned``: a loaded lower-body
    model, adding each row again with the learned legs in place of the stance (+ learned)."""
    root = np.asarray(root, float)
    local = quat.normalize(local)
    pts, gpos, grot = syn.body_points(root, local)
    step = max(1, int(round(fps / camera_fps)))
    win = max(step, int(round(L.WINDOW_S * fps)))
    floor = L._floor_of(gpos)
    stages = {name: _ViewsStage(fps, len(names), floor_y=floor) for name, names in rows.items()}
    if learned is not None:
        stages |= {name + LEARNED: _ViewsStage(fps, len(names), floor_y=floor, learned=learned)
                   for name, names in rows.items()}
        rows = rows | {name + LEARNED: names for name, names in rows.items()}
    needed = sorted({v for names in rows.values() for v in names}, key=list(VIEW_YAW_DEG).index)
    for s in range(0, len(root), win):
        sl = slice(s, min(len(root), s + win))
        fwd = quat.rotate(grot[s, 0], np.array([0.0, 0.0, 1.0]))
        facing = float(np.arctan2(fwd[0], fwd[2]))
        cams = {v: view_camera(rng, gpos[s, 0], facing, VIEW_YAW_DEG[v]) for v in needed}
        obs = {}
        for v in needed:
            phase = 0 if v == "front" else 1           # the second camera's clock: one fusion frame later
            idx = np.arange(sl.start + phase, sl.stop, step)
            world, vis = syn.observe(pts[idx], cams[v], rng, noise)
            obs[v] = (world, vis, idx - s)
        scored = L._in_view(cams["front"], gpos[sl, 0])
        for name, names in rows.items():
            p, q = stages[name].run_views(root[sl], local[sl], gpos[sl], [obs[v] for v in names])
            L._score(acc.setdefault(name, L.SystemAcc()), p, q, gpos[sl], grot[sl, 0], local[sl], scored, fps, mtype)


def summarize(acc: dict[str, L.SystemAcc]) -> dict:
    return {name: L.summarize_row(a) for name, a in acc.items()}


def format_rows(rows: dict) -> str:
    nw = max([16] + [len(n) for n in rows])
    lines = ["", "cameras, through the stage at 90 Hz (frames with the pelvis in the front camera's view; "
             "mm mean / p95):",
             f"{'cameras':{nw}} {'hip':>11} {'knee':>11} {'ankle':>11} {'foot':>11} {'rot °':>6} {'pelv °':>7} "
             f"{'jitter×':>8}"]
    for name, r in rows.items():
        cells = [f"{r[k]['mean']:5.1f}/{r[k]['p95']:<5.0f}" if r[k] else f"{'—':>11}" for k in L.JOINT_TYPES]
        lines.append(f"{name:{nw}} {' '.join(cells)} {L._nan(r['rot_deg']):>6.1f} {L._nan(r['pelvis_deg']):>7.1f} "
                     f"{L._nan(r['jitter_ratio']):>8.2f}")
    two = [r for n, r in rows.items() if n.startswith("2 ")]     # with and without the learned legs
    if two:
        verdict = []
        for kind, lim in TARGET_MM.items():
            best = min(r[kind]["mean"] for r in two if r[kind])
            verdict.append(f"{kind} ≤ {lim:.0f} mm: {'met' if best <= lim else 'missed'} (best {best:.1f})")
        lines.append("targets with 2 cameras: " + ", ".join(verdict))
    lines.append("every view: its own occlusion (legs behind the torso / the other leg from it: noisier, 30 % lost), "
                 "out-of-frame landmarks ~10 cm off, its own extrinsics learnt from the upper body, 30 fps, "
                 "40 ms latency; no calibration between the cameras.")
    return "\n".join(lines)
