"""Learned lower body: a tiny training run, ONNX = numpy, the fusion hook (model missing
→ today's path flagged DEGRADED, bad camera input ignored), and CMU-built samples."""
import numpy as np
import pytest

from virtooair.config import FusionConfig, LowerBodyConfig
from virtooair.core import quat, smpl
from virtooair.fusion.compose import ComposedPose
from virtooair.fusion.learned_legs import LearnedLegs, from_config
from virtooair.fusion.lower_body import LEG, LowerBodyFuser
from virtooair.learned_legs import features as F
from virtooair.learned_legs.model import LowerBodyModel, LowerBodyModelError
from virtooair.protocol.v1 import Flag, JointSource
from virtooair.training import dataset, learned_legs as L, mlp

from conftest import SHARED_CMU
from .motions import walk, walks


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A small model trained on procedural walks, exported to ONNX."""
    s = L.build_samples(walks(), seed=0)
    v = L.Variant("tiny", (32,), epochs=4, lr=3e-3, batch=64)
    net, hist = L.train(v, s, s, seed=0, progress=False)
    path = L.save(net, tmp_path_factory.mktemp("lb") / "lower_body.onnx", {"variant": "tiny"})
    return s, net, hist, path


def test_samples_follow_the_camera_protocol():
    s = L.build_samples(walks(), seed=3)
    assert s.x.shape[1] == F.N_INPUTS and s.q.shape[1:] == (F.N_QUATS, 4) and np.isfinite(s.x).all()
    present = s.x[:, F.CAMERA_OFFSET] > 0
    assert 0.2 < present.mean() < 0.95                       # camera gaps and masked samples both occur
    age = s.x[present, F.CAMERA_OFFSET + 1]
    assert age.min() >= L.Protocol().latency_s[0] - 1e-6     # never newer than the latency allows
    assert np.allclose(np.linalg.norm(s.q, axis=-1), 1.0)


def test_the_camera_is_masked_in_stretches_for_a_recurrent_model():
    """A recurrent model must see the camera lost for seconds on end (Protocol.masked_stretch_s), a
    window MLP's protocol (sample by sample) stays as it was."""
    proto = L.Protocol(masked_stretch_s=10.0)
    rng = np.random.default_rng(5)
    seqs = [L.masked_stretches(9000, 1 / 90, proto, rng) for _ in range(20)]
    assert abs(np.concatenate(seqs).mean() - proto.masked) < 0.08   # the same share as sample by sample
    runs = np.concatenate([np.diff(np.flatnonzero(np.diff(m.astype(np.int8)) != 0)) for m in seqs])
    assert runs.min() >= 90 - 1 and np.median(runs) > 2 * 90        # stretches of 1 s or more, not flicker
    root, local = walk(n=2700)
    x1, *_ = L.motion_samples(root, local, np.random.default_rng(2), proto, every=1)
    masked = x1[:, F.CAMERA_OFFSET] == 0
    x0, *_ = L.motion_samples(root, local, np.random.default_rng(2), L.Protocol(), every=1)
    flips = lambda m: int(np.count_nonzero(np.diff(m.astype(np.int8))))   # noqa: E731
    assert flips(masked) < flips(x0[:, F.CAMERA_OFFSET] == 0) / 4   # few long gaps, not per-sample holes


def test_tiny_training_decreases_the_loss(tiny):
    _, _, hist, _ = tiny
    assert hist.train_loss[-1] < hist.train_loss[0]
    assert hist.best_val_deg < hist.val_deg[0] or hist.best_epoch == 1


def test_onnx_equals_numpy_forward(tiny):
    s, net, _, path = tiny
    assert L.max_difference(net, path, s.x[:512]) < 1e-5
    y = LowerBodyModel(path).run(s.x[:4])
    assert y.shape == (4, F.N_OUTPUTS)
    assert np.all((y[:, F.CONTACT_COLUMN:] > 0) & (y[:, F.CONTACT_COLUMN:] < 1))    # sigmoid probabilities
    assert np.allclose(np.linalg.norm(y[:, :4 * F.N_QUATS].reshape(4, -1, 4), axis=-1), 1.0, atol=1e-5)


def test_direct_model_onnx_equals_numpy_too(tmp_path):
    s = L.build_samples(walks(1, 200), seed=1)
    net, _ = L.train(L.Variant("d", (16,), epochs=1, batch=64, residual=False), s, s, progress=False)
    path = L.save(net, tmp_path / "d.onnx")
    assert L.max_difference(net, path, s.x[:256]) < 1e-5


def test_residual_output_is_the_camera_rotation_times_the_network_output(tiny):
    s, net, _, _ = tiny
    y = L.predict(net, s.x[:64])
    out = mlp.forward(net, s.x[:64])[:, :4 * F.N_QUATS].astype(np.float64).reshape(64, -1, 4)
    raw = out / np.linalg.norm(out, axis=-1, keepdims=True)
    b = F.bases(s.x[:64])
    np.testing.assert_allclose(y[:, :4 * F.N_QUATS].reshape(64, -1, 4), quat.mul(b, raw), atol=2e-6)


def test_model_of_another_layout_is_refused(tmp_path):
    from virtooair.training import export
    from virtooair.training import models
    from virtooair.training.jaxenv import jax
    net = mlp.MLP.from_params(models.mlp_init(jax.random.PRNGKey(0), (10, 8, 32), quat_outputs=8))
    path = export.save(net, tmp_path / "ik.onnx")
    with pytest.raises(LowerBodyModelError, match="expected"):
        LowerBodyModel(path)
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(LowerBodyModelError, match="cannot be loaded"):
        LowerBodyModel(tmp_path / "junk.onnx")


def _pose(t_ns: int, root, local) -> ComposedPose:
    src = np.full(24, JointSource.LEARNED_IK, np.uint8)
    src[LEG] = JointSource.FALLBACK
    return ComposedPose(t_sample=t_ns, root=np.array(root), quats=local.astype(np.float32), src=src,
                        conf=np.ones(24), flags=int(Flag.HMD_TRACKED))


def _run(fuser: LowerBodyFuser, root, local, camera=None) -> list[ComposedPose]:
    out = []
    for i in range(len(root)):
        t = 10**9 + int(round(i * 1e9 / 90))
        if camera is not None and i % 3 == 0:
            fuser.push_legs(t - 40_000_000, *camera(i))
        out.append(fuser(_pose(t, root[i], local[i])))
    return out


def test_missing_model_keeps_todays_path_flagged_degraded(caplog):
    root, local = walk(60)
    cfg = FusionConfig()
    with caplog.at_level("WARNING"):
        ll = from_config(LowerBodyConfig(enabled=True, model="/nonexistent/lower_body.onnx"), 0.0)
    assert ll is not None and ll.degraded and "unavailable" in caplog.text
    assert from_config(LowerBodyConfig(enabled=False), 0.0) is None
    plain = _run(LowerBodyFuser(cfg, None, always=True), root, local)
    degraded = _run(LowerBodyFuser(cfg, None, always=True, learned=ll), root, local)
    for a, b in zip(plain, degraded):
        np.testing.assert_array_equal(a.quats, b.quats)
        assert b.flags & Flag.DEGRADED and not a.flags & Flag.DEGRADED
    assert caplog.text.count("unavailable") == 1


def test_learned_legs_drive_the_published_legs(tiny):
    _, _, _, path = tiny
    root, local = walk(90)
    ll = LearnedLegs(path, 0.0)
    out = _run(LowerBodyFuser(FusionConfig(), None, always=True, learned=ll), root, local)
    last = out[-1]
    assert np.all(last.src[LEG] == JointSource.LEARNED_IK) and not last.flags & Flag.DEGRADED
    assert np.isfinite(last.quats).all() and np.allclose(np.linalg.norm(last.quats, axis=-1), 1.0, atol=1e-5)


@pytest.mark.parametrize("with_camera", [True, False])
def test_nan_and_non_unit_camera_input_is_ignored(tiny, with_camera):
    _, _, _, path = tiny
    root, local = walk(45)
    legs = local[:, list(smpl.LOWER_BODY)]
    flags = int(Flag.CAMERA_OK | Flag.PERSON_VISIBLE)
    conf = np.full(F.N_LEG, 0.9)

    def bad(i):
        q = legs[i].copy()
        q[0] = np.nan if i % 2 else q[0] * 3.0
        return q, conf, flags

    ref = LearnedLegs(path, 0.0, with_camera=with_camera)
    got = LearnedLegs(path, 0.0, with_camera=with_camera)
    a = _run(LowerBodyFuser(FusionConfig(), None, always=True, learned=ref), root, local)
    b = _run(LowerBodyFuser(FusionConfig(), None, always=True, learned=got), root, local, camera=bad)
    assert got.ignored == 15 and got.state.cam is None
    # the learned legs are as without a camera (the camera stage's filter ignored it too)
    for pa, pb in zip(a, b):
        assert np.isfinite(pb.quats).all()
        np.testing.assert_allclose(pa.quats[LEG], pb.quats[LEG], atol=1e-6)


def test_prewarm_leaves_no_trace(tiny):
    _, _, _, path = tiny
    root, local = walk(30)
    a = LowerBodyFuser(FusionConfig(), None, always=True, learned=LearnedLegs(path, 0.0))
    b = LowerBodyFuser(FusionConfig(), None, always=True, learned=LearnedLegs(path, 0.0))
    for i in range(30):
        p = _pose(10**9 + i * 11_111_111, root[i], local[i])
        if i > 0:
            b.prewarm(p)
        np.testing.assert_array_equal(a(p).quats, b(p).quats)


@pytest.mark.skipif(not SHARED_CMU.is_dir(), reason=f"CMU data not at {SHARED_CMU}")
def test_cmu_training_motion_makes_finite_samples():
    from virtooair.mocap.loader import load_all
    m = next(iter(load_all(SHARED_CMU, subjects=set(dataset.TRAIN_SUBJECTS), target_fps=L.FPS, limit=1)))
    x, q, h, c = L.motion_samples(m.data.root, m.data.local, np.random.default_rng(0), L.Protocol())
    assert np.isfinite(x).all() and np.isfinite(q).all() and len(x) == len(h) == len(c) > 0
    assert set(np.unique(c)) <= {0.0, 1.0}
    assert np.all((h < 0) & (h > -1.5))                      # the root hangs below the headset


def test_config_section(tmp_path):
    from virtooair import config
    assert config.load(None).lower_body == LowerBodyConfig()
    f = tmp_path / "c.toml"
    f.write_text('[lower_body]\nenabled = true\nmodel = "mine.onnx"\n')
    c = config.load(f)
    assert c.lower_body.enabled and c.lower_body.model == "mine.onnx"
    f.write_text('[lower_body]\nenabled = "yes"\n')
    with pytest.raises(config.ConfigError, match="lower_body.enabled"):
        config.load(f)


def test_scaled_tilt_keeps_the_yaw_and_scales_the_swing():
    from virtooair.core import scalar as S
    from virtooair.fusion.learned_legs import scaled_tilt
    yaw = S.from_axis_angle((0.0, 1.0, 0.0), 0.7)
    q = S.mul(yaw, S.from_axis_angle((1.0, 0.0, 0.0), 0.4))
    h = scaled_tilt(q, 0.5)
    assert np.allclose(S.twist_y(h), S.twist_y(q), atol=1e-9)
    swing = S.mul(S.conj(S.twist_y(h)), h)
    assert np.isclose(2 * np.arccos(min(1.0, abs(swing[3]))), 0.2, atol=1e-9)
    assert scaled_tilt(q, 1.0) == q


def test_fresh_camera_joints_take_the_camera_weight(tiny):
    _, _, _, path = tiny
    root, local = walk(3)
    ll = LearnedLegs(path, 0.0, smooth_s=0.0, camera_weight=1.0)
    d = ll.step(10**9, root[0], local[0].astype(np.float64))
    cam = quat.normalize(np.random.default_rng(2).normal(size=(F.N_LEG, 4)))
    ok = np.ones(F.N_LEG, bool)
    ok[3] = False                                     # one joint the camera does not see
    _, legs = ll.attach(d, None, 10**9, cam, ok)
    assert np.allclose(np.abs(np.sum(legs[ok] * cam[ok], axis=-1)), 1.0, atol=1e-6)
    assert np.isclose(abs(np.dot(legs[3], d.legs[3])), 1.0, atol=1e-6)
    ll.camera_weight = 0.0
    _, legs0 = ll.attach(d, None, 10**9 + 1, cam, ok)
    assert np.allclose(np.abs(np.sum(legs0 * d.legs, axis=-1)), 1.0, atol=1e-6)


def test_time_warp_replays_a_motion_faster_or_slower():
    data = walks(1, 91)
    same = L.time_warp(data, 1.0)
    assert len(same) == 90 and np.allclose(same.root, data.root[:90])
    fast = L.time_warp(data, 2.0)
    assert len(fast) == 45 and np.allclose(fast.root, data.root[:90:2])
    slow = L.time_warp(data, 0.5)
    assert len(slow) == 180 and np.allclose(slow.root[1], 0.5 * (data.root[0] + data.root[1]))
    assert np.allclose(np.linalg.norm(slow.local, axis=-1), 1.0)


def test_contact_labels_mark_a_still_foot_on_the_floor():
    n = 90
    gpos = np.zeros((n, 24, 3))
    left, right = smpl.J["left_foot"], smpl.J["right_foot"]
    gpos[:, left] = [0.1, 0.02, 0.0]                                   # planted
    gpos[:, right, 2] = np.arange(n) * 1.0 / 90                       # sliding at 1 m/s on the floor
    gpos[:, right, 1] = 0.02
    gpos[60:, left, 1] = 0.15                                          # the left foot lifted
    gpos[:, left, 0] += np.random.default_rng(0).normal(0, 0.001, n)  # 1 mm mocap noise: still planted
    c = L.contact_labels(gpos, 90.0)
    assert c.dtype == np.float32 and c.shape == (n, 2)
    assert np.all(c[:60, 0] == 1) and np.all(c[60:, 0] == 0) and np.all(c[:, 1] == 0)


def test_training_data_keeps_each_motion_one_coherent_motion(tmp_path):
    """The lower body is trained on motions turned by one yaw each: a yaw per frame (the IK's
    augmentation) would make the device window and the contact labels jump between frames."""
    per_motion = dataset._random_yaw(*(lambda r, q: (q, r))(*walk(90)), np.random.default_rng(0), "motion")
    per_frame = dataset._random_yaw(*(lambda r, q: (q, r))(*walk(90)), np.random.default_rng(0), "frame")
    step = lambda root: np.abs(np.diff(root[1], axis=0)).max()       # noqa: E731
    assert step(per_motion) < 0.02 < step(per_frame)
    with pytest.raises(ValueError, match="yaw_per"):
        dataset._random_yaw(*(lambda r, q: (q, r))(*walk(9)), np.random.default_rng(0), "sample")


def test_motion_without_any_camera_frame_gives_masked_samples():
    root, local = walk(60)
    x, _, _, _ = L.motion_samples(root, local, np.random.default_rng(0), L.Protocol(gap_per_s=1.0))
    assert x.shape[1] == F.N_INPUTS and np.all(x[:, F.CAMERA_OFFSET] == 0)
    assert np.allclose(F.bases(x)[:, 1:], [0.0, 0.0, 0.0, 1.0])


def test_stage_first_shows_the_camera_stage_while_it_sees_and_the_model_when_lost(tiny):
    _, _, _, path = tiny
    root, local = walk(180)
    legs = local[:, list(smpl.LOWER_BODY)]
    flags = int(Flag.CAMERA_OK | Flag.PERSON_VISIBLE)
    conf = np.full(F.N_LEG, 0.9)

    def camera(i):
        return (legs[i], conf, flags) if i < 90 else (None, np.zeros(F.N_LEG), 0)

    # without grounding: its pins carry the (different) legs of the frames before the camera
    # blended in, which is not what this compares
    cfg = FusionConfig(ground_feet=False)
    today = _run(LowerBodyFuser(cfg, None, always=True), root, local, camera=camera)
    ll = LearnedLegs(path, 0.0, with_camera=False)
    mixed = _run(LowerBodyFuser(cfg, None, always=True, learned=ll), root, local, camera=camera)
    for a, b in zip(today[60:90], mixed[60:90]):          # camera fresh and blended in
        np.testing.assert_allclose(np.abs(np.sum(a.quats[LEG] * b.quats[LEG], axis=-1)), 1.0, atol=1e-5)
        np.testing.assert_allclose(np.abs(np.sum(a.quats[:1] * b.quats[:1], axis=-1)), 1.0, atol=1e-6)
        assert np.all(b.src[LEG] == JointSource.CAMERA)
    lost = mixed[-1]                                       # more than blend_s after the camera left
    assert np.all(lost.src[LEG] == JointSource.LEARNED_IK) and lost.flags & Flag.LEGS_FALLBACK
    assert not mixed[89].flags & Flag.LEGS_FALLBACK
    assert np.all(today[-1].src[LEG] == JointSource.FALLBACK)
    assert not np.allclose(np.abs(np.sum(lost.quats[LEG] * today[-1].quats[LEG], axis=-1)), 1.0, atol=1e-3)


def _steps(path, root, local, camera_at: dict[int, np.ndarray], frames: int) -> np.ndarray:
    """The model's leg rotations (frames, 8, 4) for a body held still, a camera estimate of the
    legs given at the frames of ``camera_at`` (frame -> (8, 4) legs)."""
    ll = LearnedLegs(path, 0.0, smooth_s=0.0, camera_weight=0.0, with_camera=True)
    out = []
    for i in range(frames):
        t = 10**9 + int(round(i * 1e9 / 90))
        if i in camera_at:
            assert ll.observe(t, camera_at[i], np.ones(F.N_LEG), int(Flag.PERSON_VISIBLE | Flag.CAMERA_OK))
        d = ll.step(t, root, local)
        assert d is not None
        ll.attach(d, None, t)
        out.append(d.legs)
    return np.array(out)


def test_a_new_camera_estimate_is_handed_over_not_stepped(tiny, monkeypatch):
    """The step a new camera estimate makes in the model's output is shown spread over
    HANDOVER_S (no jump), ends exactly where the bare output is, and nothing changes without
    a camera (what the devices drive is not delayed)."""
    import virtooair.fusion.learned_legs as LL
    _, _, _, path = tiny
    root, local = walk(1)
    root, local = root[0], local[0].astype(np.float64)
    legs = local[list(smpl.LOWER_BODY)]
    bent = legs.copy()
    for j in (2, 3):                                  # both knees bent 40° more
        bent[j] = quat.mul(legs[j], quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.deg2rad(40.0)))
    cams = {3: legs, 30: bent}
    n = 60
    spread = _steps(path, root, local, cams, n)
    alone = _steps(path, root, local, {}, n)
    frames = int(np.ceil(LL.HANDOVER_S * 90))
    monkeypatch.setattr(LL, "HANDOVER_S", 0.0)
    bare = _steps(path, root, local, cams, n)
    np.testing.assert_array_equal(_steps(path, root, local, {}, n), alone)   # no camera: no handover at all
    ang = lambda a, b: np.rad2deg(quat.geodesic_angle(a, b)).max()  # noqa: E731
    jump = ang(bare[30], bare[29])
    assert jump > 5.0                                 # the bare output steps at the new estimate
    steps = [ang(spread[i], spread[i - 1]) for i in range(30, 40)]
    assert max(steps) < 0.5 * jump                    # spread: no frame takes half the step
    assert ang(spread[30 + frames], bare[30 + frames]) < 1e-3   # handed over within HANDOVER_S
    assert ang(spread[29], bare[29]) < 1e-3           # before it, the same


def test_leg_positions_are_the_forward_kinematics_of_the_model_layout():
    """The position loss's JAX kinematics (pelvis in the heading frame, hips already in it, the
    rest local) put the joints where ``core.fk`` puts them for the same pose."""
    from virtooair.core import fk
    rng = np.random.default_rng(4)
    n = 16
    local = quat.normalize(rng.normal(size=(n, smpl.NUM_JOINTS, 4)))
    local[:, 0] = quat.normalize(local[:, 0] * [0.3, 1.0, 0.3, 1.0])
    hmd = quat.normalize(np.concatenate((np.zeros((n, 1)), rng.normal(size=(n, 1)), np.zeros((n, 1)),
                                         np.abs(rng.normal(size=(n, 1))) + 0.5), axis=1))
    gpos, _ = fk.forward_kinematics(np.zeros((n, 3)), local)
    q, _ = F.targets(local[:, 0], local[:, list(smpl.LOWER_BODY)], np.zeros(n), np.zeros((n, 3)), hmd)
    got = np.asarray(L.leg_positions(np.asarray(q, np.float32)))
    want = quat.rotate(quat.conj(F.heading(hmd))[:, None], gpos[:, list(smpl.LOWER_BODY)])
    assert got.shape == (n, 8, 3)
    assert np.abs(got - want).max() < 1e-5


def test_the_position_loss_puts_the_joints_nearer_than_the_angles_alone():
    s = L.build_samples(walks(), seed=0)
    truth = np.asarray(L.leg_positions(s.q.astype(np.float32)))
    err = {}
    for w in (0.0, L.POSITION_WEIGHT):
        v = L.Variant("tinypos", (32,), epochs=3, lr=3e-3, batch=64, position_weight=w)
        net, hist = L.train(v, s, s, seed=0, progress=False)
        assert hist.train_loss[-1] < hist.train_loss[0]
        pred = quat.normalize(L.predict(net, s.x)[:, :4 * F.N_QUATS].reshape(-1, F.N_QUATS, 4))
        err[w] = float(np.linalg.norm(np.asarray(L.leg_positions(pred.astype(np.float32))) - truth,
                                      axis=-1).mean())
    assert err[L.POSITION_WEIGHT] < err[0.0], err
