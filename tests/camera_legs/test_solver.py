import numpy as np
import pytest

from virtooair.core import fk, quat, smpl
from virtooair.camera_legs import extrinsics, solver
from virtooair.camera_legs import synthetic as syn


def _poses(n, seed=0):
    rng = np.random.default_rng(seed)
    local = syn.random_leg_pose(rng, n)
    local[:, 0] = quat.from_axis_angle([0, 1.0, 0], rng.uniform(-3, 3, n))
    root = np.tile([0.0, 0.95, 0.0], (n, 1))
    return rng, root, local


def _observe_each(rng, pts, gpos, noise, **cam_kw):
    w = np.zeros_like(pts)
    v = np.zeros(pts.shape[:-1])
    cams = []
    for i in range(len(pts)):
        cam = syn.random_camera(rng, gpos[i, 0], **cam_kw)
        w[i], v[i] = (a[0] for a in syn.observe(pts[i:i + 1], cam, rng, noise))
        cams.append(cam)
    return w, v, cams


def _posed(root, local, sol, cams):
    """Pose the solution with the true root position and the camera-derived pelvis."""
    est = local.copy()
    for i, j in enumerate(solver.LEG_JOINTS):
        est[:, j] = sol.local[:, i]
    est[:, 0] = [quat.from_matrix(c.rotation.T @ quat.to_matrix(q)) for c, q in zip(cams, sol.pelvis_camera)]
    return fk.forward_kinematics(root, est)[0], est


def test_exact_landmarks_recover_leg_poses():
    rng, root, local = _poses(400)
    pts, gpos, _ = syn.body_points(root, local)
    w, v, cams = _observe_each(rng, pts, gpos, None, distance=(4.0, 5.0))  # whole body in frame
    sol = solver.solve(w, v)
    p, est = _posed(root, local, sol, cams)
    for name in ("knee", "ankle"):
        ids = [smpl.J[f"left_{name}"], smpl.J[f"right_{name}"]]
        assert np.max(np.linalg.norm(p[:, ids] - gpos[:, ids], axis=-1)) < 1e-6, name
    # Bent knees: the knee plane fixes the hip twist exactly; hinge knees are exact.
    bent = sol.knee_bend[:, 0] > np.deg2rad(35)
    j = smpl.J["left_hip"]
    assert np.max(np.rad2deg(quat.geodesic_angle(est[bent, j], local[bent, j]))) < 0.01
    # Straighter legs take the twist from the foot, leaving the knee a small residual swing.
    j = smpl.J["left_knee"]
    knee_err = np.rad2deg(quat.geodesic_angle(est[:, j], local[:, j]))
    assert np.median(knee_err) < 0.05 and np.max(knee_err) < 1.0
    assert np.all(sol.confidence > 0.8)


def test_independent_of_camera_placement():
    rng, root, local = _poses(50, seed=3)
    pts, gpos, _ = syn.body_points(root, local)
    a = solver.solve(*_observe_each(rng, pts, gpos, None, distance=(4.0, 5.0))[:2])
    b = solver.solve(*_observe_each(rng, pts, gpos, None, distance=(4.0, 5.0))[:2])
    d = quat.geodesic_angle(a.local, b.local)
    assert np.max(d) < 1e-6


def test_degrades_gracefully_with_noise():
    errs = []
    for scale in (0.0, 0.5, 1.0, 2.0):
        rng, root, local = _poses(300, seed=5)
        pts, gpos, _ = syn.body_points(root, local)
        base = syn.NoiseModel()
        noise = syn.NoiseModel(base.sigma_xy * scale, base.sigma_z * scale, base.bias * scale, 0.0,
                               0.0, base.occluded_sigma * scale) if scale else None
        w, v, cams = _observe_each(rng, pts, gpos, noise, distance=(4.0, 5.0))
        sol = solver.solve(w, v)
        p, _ = _posed(root, local, sol, cams)
        ids = [smpl.J["left_knee"], smpl.J["right_knee"]]
        errs.append(float(np.median(np.linalg.norm(p[:, ids] - gpos[:, ids], axis=-1))))
        assert np.all(np.isfinite(sol.local)) and np.all(quat.is_unit(sol.local))
    assert errs[0] < 1e-6
    assert errs[1] < errs[2] < errs[3]
    assert errs[2] < 0.08        # realistic noise: knee within 8 cm (median)


def test_bad_inputs_give_zero_confidence_not_nan():
    w = np.full((3, 33, 3), np.nan)
    w[1] = 0.0                           # every landmark on one point
    w[2] = np.random.default_rng(0).normal(size=(33, 3))
    vis = np.ones((3, 33))
    vis[2] = 0.0                         # nothing visible
    sol = solver.solve(w, vis)
    assert np.all(np.isfinite(sol.local)) and np.all(quat.is_unit(sol.local))
    assert np.all(sol.confidence[0] == 0) and np.all(sol.confidence[2] == 0)
    assert np.all(sol.confidence[1] == 0)  # zero-length bones are implausible
    with pytest.raises(ValueError):
        solver.solve(np.zeros((17, 3)))


def test_partial_body_lowers_only_affected_joints():
    rng, root, local = _poses(1, seed=7)
    pts, gpos, _ = syn.body_points(root, local)
    w, v = syn.observe(pts, syn.look_at(np.array([0, 1.0, 4.0]), gpos[0, 0]), rng, None)
    v[0, [27, 29, 31]] = 0.05            # left ankle, heel, toe out of frame
    sol = solver.solve(w, v)
    c = dict(zip(solver.LEG_JOINTS, sol.confidence[0]))
    assert c[smpl.J["left_ankle"]] < 0.1 and c[smpl.J["left_knee"]] < 0.1
    assert c[smpl.J["left_hip"]] > 0.8 and c[smpl.J["right_ankle"]] > 0.8


def test_write_into_respects_confidence():
    rng, root, local = _poses(2, seed=8)
    pts, gpos, _ = syn.body_points(root, local)
    w, v = syn.observe(pts, syn.look_at(np.array([0, 1.0, 4.0]), gpos[0, 0]), rng, None)
    v[1] = 0.0
    sol = solver.solve(w, v)
    base = quat.identity((2, 24))
    out = sol.write_into(base, min_confidence=0.5)
    assert not np.allclose(out[0, list(solver.LEG_JOINTS)], base[0, list(solver.LEG_JOINTS)])
    np.testing.assert_array_equal(out[1], base[1])


def test_extrinsics_converge_from_noisy_upper_body_and_find_the_hips():
    rng, root, local = _poses(400, seed=1)
    pts, gpos, _ = syn.body_points(root, local)
    cam = syn.look_at(np.array([0.8, 1.6, 3.0]), gpos[0, 0])
    world, vis = syn.observe(pts, cam, rng, syn.NoiseModel())
    scaled = 0.9 * world                      # BlazePose guessed the user 10 % too small
    ext = extrinsics.CameraExtrinsics()
    assert ext.camera_to_world is None and not ext.converged and ext.mid_hip_world(scaled[0], gpos[0], vis[0]) is None
    for i in range(len(root)):
        ext.update(scaled[i], gpos[i], vis[i])
    ext.update(np.full((33, 3), np.nan), gpos[0], vis[0])   # ignored
    assert ext.converged
    truth = quat.from_matrix(cam.rotation.T)
    assert np.rad2deg(quat.geodesic_angle(ext.camera_to_world, truth)) < 2.0
    assert abs(ext.scale - 1 / 0.9) < 0.03
    mid = 0.5 * (gpos[:, smpl.J["left_hip"]] + gpos[:, smpl.J["right_hip"]])
    errs = [np.linalg.norm(ext.mid_hip_world(scaled[i], gpos[i], vis[i])[0] - mid[i]) for i in range(len(root))]
    assert np.median(errs) < 0.04
    # exact landmarks: exact answers, whatever the camera
    w0, v0 = syn.observe(pts, cam, rng, None)
    r, s, hip = extrinsics.batch_causal(w0, gpos, v0)
    assert np.max(np.rad2deg(quat.geodesic_angle(r, truth))) < 1e-6 and np.allclose(s, 1.0)
    assert np.max(np.linalg.norm(hip - mid, axis=-1)) < 1e-9


def test_extrinsics_ignore_the_pelvis():
    """Only upper-body points teach the camera: a wrong pelvis in the fused body changes nothing."""
    rng, root, local = _poses(50, seed=3)
    pts, gpos, _ = syn.body_points(root, local)
    cam = syn.look_at(np.array([1.0, 1.5, 3.0]), gpos[0, 0])
    w, v = syn.observe(pts, cam, rng, None)
    bad = gpos.copy()
    bad[:, [smpl.J["left_hip"], smpl.J["right_hip"], 0]] += 0.2
    a, b = extrinsics.batch_causal(w, gpos, v), extrinsics.batch_causal(w, bad, v)
    assert np.allclose(a[0], b[0]) and np.allclose(a[2], b[2])


def test_a_person_who_does_not_move_like_the_avatar_places_no_hips():
    """Landmarks of someone else (here: the avatar's own motion played backwards) fit the
    published upper body badly: the hip centre gets no confidence."""
    rng, root, local = _poses(200, seed=5)
    pts, gpos, _ = syn.body_points(root, local)
    cam = syn.look_at(np.array([0.5, 1.4, 3.0]), gpos[0, 0])
    w, v = syn.observe(pts, cam, rng, syn.NoiseModel())
    ext = extrinsics.CameraExtrinsics()
    for i in range(len(root)):
        ext.update(w[i], gpos[i], v[i])
    good = [ext.mid_hip_world(w[i], gpos[i], v[i])[1] for i in range(len(root))]
    other = [ext.mid_hip_world(w[-1 - i], gpos[i], v[-1 - i])[1] for i in range(len(root))]
    assert np.median(good) > 0.5 and np.median(other) < 0.5 * np.median(good)
