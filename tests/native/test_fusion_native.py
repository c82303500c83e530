"""The compiled fusion (native/csrc/fusion*.c) against the Python reference: compose_upper,
the lower-body fuser frame by frame (state carried), grounding, the learned inputs.

Every output within 1e-6 (root, quaternions, confidences), sources and flags exactly, on
synthetic devices-only motion, the recorded demo session, random upper-body records,
camera legs pushed on and off (fresh / lost / hip centre), Vive trackers, floors the feet
go through, a model that returns NaN, and with pre-warm runs on the compiled side (which
must not change what the next frame gives)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import committed

import virtooair
from virtooair import native
from virtooair.config import FusionConfig
from virtooair.core import quat, smpl
from virtooair.fusion import trackers as T
from virtooair.fusion.compose import ComposedPose, compose_upper
from virtooair.fusion.grounding import Grounding
from virtooair.fusion.learned_legs import LearnedLegs
from virtooair.fusion.lower_body import LEG, LowerBodyFuser
from virtooair.learned_legs import features as F
from virtooair.learned_legs.model import LowerBodyModel
from virtooair.model_files import model_path
from virtooair.native import fusion as native_fusion
from virtooair.protocol.v1 import Flag, JointSource
from virtooair.session.reader import load as load_session
from virtooair.shm import layouts
from virtooair.sources.driver_synthetic import SyntheticSource
from virtooair.upper_body.onnx_model import IKModel
from virtooair.upper_body.solver import UpperBodySolver

TOL = 1e-6
IK, LOWER = model_path("ik_upper.onnx"), model_path("lower_body.onnx")
DEMO = Path(virtooair.__file__).with_name("data") / "demo_session.vts"
WORST: dict[str, float] = {}


@pytest.fixture(autouse=True)
def _committed_model():
    """A missing committed model fails every test here (tests/committed.py)."""
    committed.model("ik_upper.onnx")
    committed.model("lower_body.onnx")


@pytest.fixture(scope="module", autouse=True)
def _worst():
    """The largest differences the tests met, printed at the end (pytest -s)."""
    yield
    fields = (".root", ".quats", ".conf", ".x")
    worst = {f: max((v for k, v in WORST.items() if k.endswith(f)), default=0.0) for f in fields}
    print(f"\nworst compiled - Python difference over {len(WORST)} checks:", {k: f"{v:.1e}" for k, v in worst.items()})


@pytest.fixture(scope="module")
def lib():
    return native.load("on")


@pytest.fixture(scope="module")
def solver():
    return UpperBodySolver(IKModel(IK, threads=1))


@pytest.fixture(scope="module")
def model():
    return LowerBodyModel(LOWER, threads=1)


def _solve(solver, samples) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for r in samples:
        up = np.zeros((), layouts.POSE)
        solver.solve(r, up)
        out.append((r, up))
    return out


def _synthetic(n: int, seed: int = 0, trackers: list[str] | None = None, gt: bool = False) -> list[np.ndarray]:
    src = SyntheticSource(seed, ground_truth=gt, trackers=trackers)
    out = []
    for i in range(n):
        r = np.zeros((), layouts.TRACKER_SAMPLE)
        src.read(r, 0)
        src.idle()
        r["t_sample"] = 10**9 + int(i * 11.1e6)
        out.append(r)
    return out


@pytest.fixture(scope="module")
def devices_only(solver):
    return _solve(solver, _synthetic(1500, seed=0))


def _diff(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    assert a.shape == b.shape
    both_nan = np.isnan(a) & np.isnan(b)
    return float(np.max(np.where(both_nan, 0.0, np.abs(a - b)), initial=0.0))


def same(ref: ComposedPose, got: ComposedPose, what: str) -> None:
    assert got.t_sample == ref.t_sample
    for name in ("root", "quats", "conf"):
        d = _diff(getattr(ref, name), getattr(got, name))
        WORST[f"{what}.{name}"] = max(WORST.get(f"{what}.{name}", 0.0), d)
        assert d <= TOL, f"{what}: {name} differs by {d}"
    np.testing.assert_array_equal(got.src, ref.src, err_msg=what)
    assert int(got.flags) == int(ref.flags), what
    assert got.quats.dtype == ref.quats.dtype and got.src.dtype == ref.src.dtype
    assert sorted(got.trackers) == sorted(ref.trackers)


def _pair(lib, model, cfg: FusionConfig | None = None, trackers: bool = True, with_camera: bool = False,
          always: bool = False, contacts: str = "estimated"):
    cfg = cfg or FusionConfig()
    made = []
    for nat in (None, lib):
        ll = LearnedLegs(None, cfg.floor_y, model=model, with_camera=with_camera, native=nat, contacts=contacts)
        made.append(LowerBodyFuser(cfg, None, always=always, learned=ll,
                                   trackers=T.TrackerFusion() if trackers else None, native=nat))
    return made


def _run(lib, pairs, ref: LowerBodyFuser, got: LowerBodyFuser, what: str, camera=None, prewarm: bool = True):
    """Both fusers over the (sample, upper) pairs; ``camera(i, pose)`` gives push_legs args."""
    outs = []
    for i, (r, up) in enumerate(pairs):
        pr, pg = compose_upper(r, up), compose_upper(r, up, native=lib)
        same(pr, pg, f"{what}: compose")
        if camera is not None:
            args = camera(i, pr)
            if args is not None:
                ref.push_legs(*args)
                got.push_legs(*args)
        if prewarm and i % 2:
            got.prewarm(pg)
        a, b = ref(pr), got(pg)
        same(a, b, what)
        outs.append(a)
    return outs


def test_devices_only_frames_match_with_prewarm(lib, model, devices_only):
    ref, got = _pair(lib, model)
    outs = _run(lib, devices_only, ref, got, "devices-only")
    assert got.native_frames == len(devices_only) + len(devices_only) // 2 and ref.native_frames == 0  # + pre-warm
    assert got._frame is not None and got.ground.native is not None and got.learned.native is not None
    # a foot is planted on (nearly) every frame of a walk; the no-plant branch runs in
    # test_floor_penetration_and_a_raised_floor (floor below the feet)
    assert any(o.flags & Flag.FEET_GROUNDED for o in outs)
    assert all((o.src[LEG] == JointSource.LEARNED_IK).all() for o in outs[100:])


def test_state_copy_and_restore_give_the_same_continuation(lib, model, devices_only):
    _, got = _pair(lib, model)
    for r, up in devices_only[:200]:
        got(compose_upper(r, up, native=lib))
    saved = got.state.copy()
    later = [got(compose_upper(r, up, native=lib)) for r, up in devices_only[200:260]]
    got.state = saved
    again = [got(compose_upper(r, up, native=lib)) for r, up in devices_only[200:260]]
    for a, b in zip(later, again, strict=True):
        same(a, b, "restored state")


def test_floor_penetration_and_a_raised_floor(lib, model, devices_only):
    # feet through the floor (planted) / far above it (free) / the whole body below it (a wrong
    # floor: grounded on a floor sunk with the body, flagged DEGRADED)
    for floor in (0.08, -0.25, 2.5):
        ref, got = _pair(lib, model, FusionConfig(floor_y=floor))
        outs = _run(lib, devices_only[:600], ref, got, f"floor {floor}")
        assert any(o.flags & Flag.FEET_GROUNDED for o in outs) == (floor > 0)
        assert all(bool(o.flags & Flag.DEGRADED) == (floor > 2) for o in outs)


def test_with_camera_model_and_no_grounding(lib, model, devices_only):
    ref, got = _pair(lib, model, FusionConfig(ground_feet=False, pelvis_from_camera=False), with_camera=True)
    _run(lib, devices_only[:500], ref, got, "with_camera, no grounding")


def _camera(seed: int, gap: tuple[int, int] = (150, 260)):
    """push_legs arguments every 3rd frame, none in ``gap`` (the camera loses the person),
    person-less and low-confidence estimates in between, a hip centre near the hips."""
    rng = np.random.default_rng(seed)

    def cam(i: int, pose: ComposedPose):
        if i % 3 or gap[0] <= i < gap[1]:
            return None
        legs = quat.normalize(pose.quats[list(LEG)].astype(np.float64) + rng.normal(0, 0.05, (F.N_LEG, 4)))
        conf = rng.uniform(0.0, 1.0, F.N_LEG) if i % 9 else np.full(F.N_LEG, 0.9)
        flags = int(Flag.CAMERA_OK | Flag.PERSON_VISIBLE) if i % 27 else int(Flag.CAMERA_OK)
        hip = np.asarray(pose.root) + rng.normal(0, 0.03, 3)
        return pose.t_sample - 40_000_000, legs, conf, flags, hip, float(rng.uniform(0.2, 1.0))
    return cam


@pytest.mark.parametrize("with_camera", [False, True])
def test_camera_legs_on_and_off(lib, model, devices_only, with_camera):
    ref, got = _pair(lib, model, with_camera=with_camera, always=True)
    outs = _run(lib, devices_only[:700], ref, got, f"camera with_camera={with_camera}", camera=_camera(1))
    assert any(o.flags & Flag.PERSON_VISIBLE for o in outs)
    assert got.native_frames == 700 + 350        # every frame and pre-warm compiled, fresh camera or not
    assert any((o.src[LEG] == JointSource.CAMERA).any() for o in outs)   # the joints the camera drives, either mode
    assert any(o.src[0] == JointSource.CAMERA for o in outs)                             # its hips tilt the pelvis


@pytest.mark.parametrize("with_camera", [False, True])
def test_learned_contacts_drive_the_grounding_in_both(lib, model, devices_only, with_camera):
    """``[lower_body] contacts = "learned"``: the model's contact head, not the estimate, plants
    the feet — in Python and in C alike."""
    ref, got = _pair(lib, model, with_camera=with_camera, always=True, contacts="learned")
    outs = _run(lib, devices_only[:400], ref, got, f"learned contacts with_camera={with_camera}", camera=_camera(3))
    assert got.native_frames == 400 + 200
    y = got._frame.y                                        # the last frame's model output
    head = tuple(min(1.0, max(0.0, float(v))) for v in y[F.CONTACT_COLUMN:])
    assert got.ground.contacts() == pytest.approx(ref.ground.contacts(), abs=1e-6)
    # the head's probabilities, gated by the shown ankle's height (1 for a foot near the floor)
    assert all(c <= w + 1e-9 for c, w in zip(ref.ground.contacts(), head, strict=True))
    assert any(c == pytest.approx(w, abs=1e-6) and c > 0 for c, w in zip(ref.ground.contacts(), head, strict=True))
    assert any(o.flags & Flag.FEET_GROUNDED for o in outs)


@pytest.mark.parametrize("with_camera", [False, True])
def test_a_recurrent_model_in_python_and_compiled(lib, devices_only, tmp_path, with_camera):
    """A stateful lower body (``training.learned_legs_gru``): the compiled frame binds its state too,
    steps it once per sample and keeps it where Python keeps it (pre-warm included)."""
    from learned_legs import tiny_gru
    _, _, path = tiny_gru.make(tmp_path)
    gru = LowerBodyModel(path)
    ref, got = _pair(lib, gru, with_camera=with_camera, always=True)
    _run(lib, devices_only[:300], ref, got, f"recurrent with_camera={with_camera}", camera=_camera(5))
    assert got.native_frames == 300 + 150
    a, b = ref.learned.state.recurrent, got.learned.state.recurrent
    assert a is not None and b is not None and a[0] == b[0]
    np.testing.assert_allclose(a[1], b[1], atol=1e-6)


def test_trackers_blend_in_and_out(lib, model, solver):
    pairs = _solve(solver, _synthetic(500, seed=2, trackers=["hip", "left_foot", "right_foot"]))
    # trackers present in the first half only: they blend out, the compiled path takes over
    for r, _ in pairs[250:]:
        r["dev_valid"][3:] = 0
    ref, got = _pair(lib, model)
    _run(lib, pairs, ref, got, "trackers", prewarm=False)
    assert 200 <= got.native_frames < 250       # once the trackers have blended out


def test_recorded_demo_session(lib, model, solver):
    samples = load_session(DEMO).samples[:900]
    recs = []
    for i, s in enumerate(samples):
        r = np.array(s)
        if i < 600:                       # devices only, as a real headset; then ground truth
            r["has_gt"] = 0
        recs.append(r)
    ref, got = _pair(lib, model)
    _run(lib, _solve(solver, recs), ref, got, "demo session")


def test_non_finite_model_output(lib, model, devices_only):
    class Flaky:
        def __init__(self):
            self.n = 0

        def run(self, x):
            self.n += 1
            y = model.run(x)
            return np.full_like(y, np.nan) if self.n % 7 == 0 else y

    ref, got = _pair(lib, model)
    ref.learned.model, got.learned.model = Flaky(), Flaky()
    _run(lib, devices_only[:200], ref, got, "non-finite model", prewarm=False)


def _random_poses(n: int, seed: int, bad: bool = False) -> list[ComposedPose]:
    """A random walk of the body (root, all rotations), sample times with jitter, gaps
    longer than the smoothing and now and then a step back; ``bad``: NaN rotations and
    zero quaternions on some frames."""
    rng = np.random.default_rng(seed)
    q = quat.identity((24,))
    root = np.array([0.0, smpl.PELVIS_HEIGHT, 0.0])
    t = 10**9
    out = []
    for i in range(n):
        q = quat.normalize(q + rng.normal(0, 0.04, (24, 4)))
        root = root + rng.normal(0, 0.01, 3)
        root[1] = float(np.clip(root[1], smpl.PELVIS_HEIGHT - 0.3, smpl.PELVIS_HEIGHT + 0.1))
        t += int(rng.normal(11.1e6, 1e6)) if i % 150 else (-30_000_000 if i % 300 else 400_000_000)
        pq = q.astype(np.float32)
        if bad and i % 37 == 5:
            pq[rng.integers(0, 24)] = np.nan
        if bad and i % 41 == 7:
            pq[rng.integers(0, 24)] = 0.0
        src = np.full(24, JointSource.LEARNED_IK, np.uint8)
        src[list(LEG)] = JointSource.GROUND_TRUTH if i % 200 < 20 else JointSource.FALLBACK
        out.append(ComposedPose(t_sample=t, root=root.copy(), quats=pq, src=src, conf=rng.random(24),
                                flags=int(rng.integers(0, 2**16))))
    return out


@pytest.mark.parametrize("bad", [False, True])
def test_random_poses_through_the_fuser(lib, model, bad):
    ref, got = _pair(lib, model, always=bool(bad))
    for i, p in enumerate(_random_poses(2000, seed=11 + bad, bad=bad)):
        if i % 3 == 0:
            got.prewarm(p)
        same(ref(p), got(p), f"random poses bad={bad}")
    assert got.native_frames > 1000


def test_no_learned_lower_body(lib, devices_only):
    """[lower_body] disabled: only the grounding is compiled; the camera filter + stance path."""
    ref = LowerBodyFuser(FusionConfig(floor_y=0.05), None, always=True)
    got = LowerBodyFuser(FusionConfig(floor_y=0.05), None, always=True, native=lib)
    _run(lib, devices_only[:400], ref, got, "no learned", camera=_camera(3))
    assert got.native_frames == 0 and got.ground.native is not None


def test_random_upper_records(lib):
    rng = np.random.default_rng(5)
    base = _synthetic(60, seed=3, gt=True)
    for k in range(3000):
        up = np.zeros((), layouts.POSE)
        up["t_sample"] = 10**9 + k
        up["flags"] = int(rng.integers(0, 2**16))
        up["root"] = rng.normal(0, 1, 3)
        up["quats"] = rng.normal(0, 1, (24, 4)) * (rng.random((24, 1)) > 0.05)   # some zero quaternions
        up["src"] = rng.integers(0, 8, 24)
        up["conf"] = rng.random(24)
        up["valid"] = rng.random(24) > 0.3
        if k % 5 == 0:
            up["valid"][smpl.J["spine3"]] = 0
        sample = None if k % 4 == 0 else np.array(base[k % len(base)])
        if sample is not None:
            sample["has_gt"] = k % 3 == 0
            sample["dev_valid"][3:] = rng.random(layouts.MAX_DEVICES - 3) > 0.7
            sample["dev_role"][3:] = rng.integers(0, len(layouts.TRACKER_ROLES) + 1, layouts.MAX_DEVICES - 3)
        if k % 2:                                   # a ring hands out numpy voids too
            up = np.array([up])[0]
            sample = None if sample is None else np.array([sample])[0]
        same(compose_upper(sample, up), compose_upper(sample, up, native=lib), "random compose")


def test_grounding_on_random_poses(lib):
    rng = np.random.default_rng(7)
    ref, got = Grounding(0.02), Grounding(0.02, native=lib)
    local = quat.identity((24,))
    root = np.array([0.0, smpl.PELVIS_HEIGHT, 0.0])
    planted_seen = set()
    for i in range(3000):
        if i % 200 == 0:
            ref.reset()
            got.reset()
        local = quat.normalize(local + rng.normal(0, 0.03, (24, 4)))
        root = root + rng.normal(0, 0.01, 3)
        root[1] = np.clip(root[1], smpl.PELVIS_HEIGHT - 0.15, smpl.PELVIS_HEIGHT + 0.1)
        t = i / 90.0 if i % 50 else (i - 3) / 90.0              # now and then time goes back
        # blocks of frames with contact probabilities from elsewhere (a learned head; NaN, out of range)
        contact = None if (i // 200) % 2 == 0 else tuple(rng.choice([rng.uniform(-0.2, 1.2), np.nan, 1.0, 0.0], 2))
        a, pa = ref(root, local, t, contact)
        b, pb = got(root, local, t, contact)
        assert pa == pb
        d = _diff(a, b)
        WORST["grounding.quats"] = max(WORST.get("grounding.quats", 0.0), d)
        assert d <= TOL
        planted_seen.add(tuple(pa.values()))
        fa, fb = ref.state.feet, got.state.feet
        for s in fa:
            assert fa[s].planted == fb[s].planted and abs(fa[s].w - fb[s].w) <= TOL
            assert abs(fa[s].p - fb[s].p) <= TOL and abs(fa[s].speed - fb[s].speed) <= 1e-6 * max(1.0, fa[s].speed)
            assert (fa[s].sole is None) == (fb[s].sole is None)
            np.testing.assert_allclose(fa[s].lock, fb[s].lock, atol=TOL)
    assert len(planted_seen) >= 3


def test_learned_inputs_match(lib, model, devices_only):
    ref = LearnedLegs(None, model=model)
    got = LearnedLegs(None, model=model, native=lib)
    rng = np.random.default_rng(9)
    for i, (r, up) in enumerate(devices_only[:800]):
        p = compose_upper(r, up)
        t = p.t_sample if i % 97 else p.t_sample - 5 * 11_100_000     # a clock step back resets the window
        if i % 3 == 0:
            legs = quat.normalize(p.quats[list(LEG)].astype(np.float64) + rng.normal(0, 0.05, (F.N_LEG, 4)))
            conf = rng.uniform(0, 1, F.N_LEG)
            for ll in (ref, got):
                ll.state.published.append((t, (0.0, 0.0, 0.0, 1.0)))
                ll.observe(t - 30_000_000, legs, conf, int(Flag.PERSON_VISIBLE))
        xa, ha = ref.inputs(t, p.root, p.quats.astype(np.float64))
        xb, hb = got.inputs(t, p.root, p.quats.astype(np.float64))
        d = _diff(xa, xb)
        WORST["inputs.x"] = max(WORST.get("inputs.x", 0.0), d)
        assert d <= TOL and _diff(ha, hb) <= TOL


def test_pelvis_toward_and_the_camera_filter_prediction(lib):
    from virtooair.core import scalar as S
    from virtooair.fusion import pelvis as P
    from virtooair.fusion.predict import RotationPredictor
    rng = np.random.default_rng(13)
    toward = native_fusion.PelvisToward(lib)
    for _ in range(2000):
        h = S.canonical(S.twist_y(S.normalize(S.quat(rng.normal(size=4)))))
        s3 = S.normalize(S.quat(rng.normal(size=4)))
        up = S.vec(rng.normal(size=3) + (0.0, 2.0, 0.0))
        d = _diff(P.pelvis_toward(h, s3, up), toward(h, s3, up))
        WORST["pelvis_toward.quats"] = max(WORST.get("pelvis_toward.quats", 0.0), d)
        assert d <= TOL
    ref, got = RotationPredictor(), RotationPredictor(native=lib)
    q = quat.normalize(rng.normal(size=(F.N_LEG, 4)))
    t = 10**9
    for i in range(2000):
        q = q + rng.normal(0, 0.05, (F.N_LEG, 4)) * (3.0 if i % 50 == 0 else 1.0)   # not unit: add normalises
        t += 33_000_000 if i % 100 else (-10_000_000 if i % 200 else 500_000_000)  # older / after a gap
        ref.add(t, q)
        got.add(t, q)
        for a, b in ((ref.state.q, got.state.q), (ref.state.w, got.state.w), (ref.at(t + 40_000_000),
                                                                               got.at(t + 40_000_000))):
            d = _diff(a, b)
            WORST["predict.quats"] = max(WORST.get("predict.quats", 0.0), d)
            assert d <= TOL


def test_switching_a_running_learned_lower_body_to_native(lib, model, devices_only):
    """``use_native`` on a LearnedLegs that has a window already: it moves into arrays as it is."""
    ref = LearnedLegs(None, model=model)
    got = LearnedLegs(None, model=model)
    for i, (r, up) in enumerate(devices_only[:300]):
        if i == 150:
            got.use_native(lib)
        p = compose_upper(r, up)
        xa, _ = ref.inputs(p.t_sample, p.root, p.quats.astype(np.float64))
        xb, _ = got.inputs(p.t_sample, p.root, p.quats.astype(np.float64))
        assert _diff(xa, xb) <= TOL
    assert got.native is not None


def test_two_camera_views(lib, model, devices_only):
    """Several views stay on the Python path; its compiled parts (filter, pelvis, grounding) match."""
    made = []
    for nat in (None, lib):
        ll = LearnedLegs(None, model=model, native=nat)
        made.append(LowerBodyFuser(FusionConfig(), None, always=True, learned=ll, views=2, native=nat))
    ref, got = made
    cam = _camera(4, gap=(200, 300))
    rng = np.random.default_rng(4)
    for i, (r, up) in enumerate(devices_only[:400]):
        pr, pg = compose_upper(r, up), compose_upper(r, up, native=lib)
        args = cam(i, pr)
        if args is not None:
            t, legs, conf, flags, hip, hip_conf = args
            trust = float(rng.uniform(0.5, 1.0))
            for f in (ref, got):
                f.push_view(i % 2, t, legs, conf, flags, hip, hip_conf, trust)
        same(ref(pr), got(pg), "two views")
    assert got.native_frames == 0
