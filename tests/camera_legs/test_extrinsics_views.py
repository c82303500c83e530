"""A camera's trust in what it sees (camera_legs.extrinsics): the user fits the published upper
body, a bystander does not, a moved camera re-converges; and the per-view occlusion of
the synthetic landmarks (camera_legs.synthetic)."""
import numpy as np
import pytest

from virtooair.core import quat
from virtooair.core.smpl import J
from virtooair.camera_legs import landmarks as lm
from virtooair.camera_legs import synthetic as syn
from virtooair.camera_legs.extrinsics import CameraExtrinsics


def _moving(n: int, seed: int, fps: float = 30.0) -> np.ndarray:
    """(n, 24, 3) joint positions of a person waving their arms and turning a little."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    local = quat.identity((n, 24))
    for side in ("left", "right"):
        for j in ("shoulder", "elbow"):
            f, ph = rng.uniform(0.2, 0.6, 3), rng.uniform(0, 6, 3)
            ax = np.stack([0.8 * np.sin(2 * np.pi * f[i] * t + ph[i]) for i in range(3)], -1)
            ang = np.linalg.norm(ax, axis=-1)
            local[:, J[f"{side}_{j}"]] = quat.from_axis_angle(ax / np.maximum(ang, 1e-9)[:, None], ang)
    local[:, 0] = quat.from_axis_angle([0, 1.0, 0], 0.3 * np.sin(0.2 * t))
    root = np.stack((0.1 * np.sin(0.3 * t), np.full(n, 0.95), 0.1 * t), -1)
    return root, local


def _feed(ext: CameraExtrinsics, seen: np.ndarray, cam: syn.Camera, body: np.ndarray, rng) -> list[float]:
    world, vis = syn.observe(seen, cam, rng)
    out = []
    for i in range(len(world)):
        ext.update(world[i], body[i], vis[i])
        out.append(ext.trust)
    return out


@pytest.fixture(scope="module")
def scene():
    root, local = _moving(600, 0)
    pts, gpos, _ = syn.body_points(root, local)
    rb, lb = _moving(600, 5)
    other, _, _ = syn.body_points(rb + np.array([0.8, 0.0, 0.4]), lb)
    cam = syn.random_camera(np.random.default_rng(1), gpos[0, 0])
    return pts, gpos, other, cam


def test_the_user_is_trusted_a_bystander_is_not(scene):
    pts, gpos, other, cam = scene
    rng = np.random.default_rng(2)
    user = _feed(CameraExtrinsics(), pts, cam, gpos, rng)
    bystander = _feed(e := CameraExtrinsics(), other, cam, gpos, rng)
    assert np.mean(user[10:]) > 0.95
    assert np.mean(bystander[30:]) < 0.1 and e.moves == 0       # no rotation explains another person


def test_a_moved_camera_reconverges_and_is_distrusted_meanwhile(scene):
    pts, gpos, _, cam = scene
    moved = syn.random_camera(np.random.default_rng(7), gpos[300, 0])
    rng = np.random.default_rng(3)
    ext = CameraExtrinsics()
    before = _feed(ext, pts[:300], cam, gpos[:300], rng)
    r0 = ext.camera_to_world
    after = _feed(ext, pts[300:], moved, gpos[300:], rng)
    assert min(before[10:]) > 0.8
    assert min(after[:40]) < 0.7                                 # down-weighted while it re-learns
    assert ext.moves == 1 and np.mean(after[-100:]) > 0.9
    turn = np.rad2deg(quat.geodesic_angle(ext.camera_to_world, r0))
    truth = np.rad2deg(np.arccos(np.clip((np.trace(cam.rotation @ moved.rotation.T) - 1) / 2, -1, 1)))
    assert abs(turn - truth) < 5


def test_side_view_hides_the_far_leg():
    root = np.array([[0.0, 0.95, 0.0]])
    local = quat.identity((1, 24))
    pts, gpos, _ = syn.body_points(root, local)
    side = syn.look_at(np.array([3.0, 1.0, 0.0]), gpos[0, 0])       # from the user's left
    front = syn.look_at(np.array([0.0, 1.0, 3.0]), gpos[0, 0])
    hidden = {n: syn.hidden_behind_body(c.to_camera(pts) - 0.5 * (c.to_camera(pts)[:, lm.LEFT_HIP]
                                                                  + c.to_camera(pts)[:, lm.RIGHT_HIP])[:, None])[0]
              for n, c in (("side", side), ("front", front))}
    assert not hidden["front"].any()
    assert all(hidden["side"][lm.SIDES["right"][k]] for k in ("knee", "ankle"))
    assert not any(hidden["side"][lm.SIDES["left"][k]] for k in ("hip", "knee", "ankle"))
    noise = syn.NoiseModel(view_occlusion=True)
    _, vis = syn.observe(np.repeat(pts, 200, 0), side, np.random.default_rng(0), noise)
    assert vis[:, lm.RIGHT_KNEE].mean() < 0.35 < vis[:, lm.LEFT_KNEE].mean()
