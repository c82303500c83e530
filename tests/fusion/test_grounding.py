import dataclasses
import math

import numpy as np
import pytest

from virtooair.core import fk, quat, smpl
from virtooair.fusion import grounding, stance

J = smpl.J


def _standing(root_y=smpl.PELVIS_HEIGHT):
    local = quat.identity((24,))
    local[0] = quat.from_axis_angle([0, 1, 0], np.pi)
    return np.array([0.0, root_y, 0.0]), local


def test_two_bone_reaches_and_keeps_knee_side():
    hip, knee, ankle = np.zeros(3), np.array([0, -0.4, 0.05]), np.array([0, -0.8, 0.0])
    for target in ([0, -0.6, 0.1], [0.1, -0.7, 0.0], [0.0, -0.5, -0.2]):
        k, a, ok = grounding.two_bone(hip, knee, ankle, np.array(target), np.array([0, 0, 1.0]))
        assert ok and np.allclose(a, target, atol=1e-6)
        assert np.isclose(np.linalg.norm(k - hip), np.linalg.norm(knee - hip))
        assert np.isclose(np.linalg.norm(a - k), np.linalg.norm(ankle - knee))
    k, a, ok = grounding.two_bone(hip, knee, ankle, np.array([0, -2.0, 0]), np.array([0, 0, 1.0]))
    assert not ok and np.linalg.norm(a - hip) < 0.81  # out of reach: as far as the leg goes


def test_low_pelvis_bends_knees_instead_of_penetrating_floor():
    g = grounding.Grounding()
    root, local = _standing(smpl.PELVIS_HEIGHT - 0.15)  # crouch: the root is 15 cm lower
    out, planted = g(root, local, 0.0)
    gpos, _ = fk.forward_kinematics(root, out)
    ankles = gpos[[J["left_ankle"], J["right_ankle"]], 1]
    assert np.allclose(ankles, grounding.ANKLE_REST_HEIGHT, atol=1e-4)
    knee_flex = [np.degrees(quat.geodesic_angle(out[J[f"{s}_knee"]], quat.identity())) for s in ("left", "right")]
    assert min(knee_flex) > 20  # the knees bend
    assert all(planted.values())
    # knees bend forward (toward the facing direction, -z for this pelvis)
    assert gpos[J["left_knee"], 2] < gpos[J["left_ankle"], 2]


FPS = 90.0
BLEND_FRAMES = int(np.ceil(grounding.ContactParams().blend_s * FPS))


def _joints(root, out, *names):
    gpos, _ = fk.forward_kinematics(root, out)
    return np.array([gpos[J[n]] for n in names])


def test_planted_foot_is_pinned_while_the_body_sways():
    g = grounding.Grounding()
    root, local = _standing()
    pinned = []
    for i in range(120):
        r = root + np.array([0.06 * np.sin(i / 10), -0.04 - 0.03 * abs(np.sin(i / 7)), 0.04 * np.cos(i / 13) - 0.04])
        out, planted = g(r, local, i / FPS)
        assert planted["left"] and planted["right"]
        if g.state.feet["left"].w >= 1.0:
            pinned.append(_joints(r, out, "left_ankle", "left_foot", "right_ankle", "right_foot"))
    assert len(pinned) >= 120 - BLEND_FRAMES - 1           # pinned within the blend time
    assert np.ptp(np.array(pinned), axis=0).max() < 1e-3   # ankles and toes stayed put (sub-mm)


def _walk(n: int, speed: float = 1.2):
    """A crude walk: the root moves forward, the legs swing out of phase (thighs and knees),
    the pelvis bobs; (roots, locals) at 90 Hz."""
    roots, locs = [], []
    for i in range(n):
        ph = 2 * np.pi * i / FPS
        local = quat.identity((24,))
        local[0] = quat.from_axis_angle([0, 1, 0], np.pi)
        for s, sgn in (("left", 1.0), ("right", -1.0)):
            swing = sgn * np.sin(ph)
            local[J[f"{s}_hip"]] = quat.from_axis_angle([1, 0, 0], -0.45 * swing)
            local[J[f"{s}_knee"]] = quat.from_axis_angle([1, 0, 0], 0.35 * (1.0 + sgn * np.cos(ph)))
        roots.append([0.0, smpl.PELVIS_HEIGHT - 0.08 + 0.015 * np.cos(2 * ph), -speed * i / FPS])
        locs.append(local)
    return np.array(roots), np.array(locs)


def test_touch_down_and_lift_off_blend_without_a_pop():
    """A walk: feet plant and lift many times; the shown feet never jump more in a frame
    than the incoming ones did plus what one frame of the release may move (the release is a
    smoothstep, whose steepest frame moves 1.5 × the gap over the blend's frames, and the gap is
    at most the leash; touch-down stops the foot where it is shown); each pin reaches full
    weight within the blend time (100 ms)."""
    p = grounding.ContactParams()
    g = grounding.Grounding(params=p)
    roots, locs = _walk(540)
    names = ("left_ankle", "left_foot", "right_ankle", "right_foot")
    shown, free, ws, plants = [], [], [], []
    for i, (r, q) in enumerate(zip(roots, locs, strict=True)):
        out, planted = g(r, q, i / FPS)
        shown.append(_joints(r, out, *names))
        free.append(_joints(r, q, *names))
        ws.append([g.state.feet[s].w for s in ("left", "right")])
        plants.append([planted["left"], planted["right"]])
    shown, free, ws, plants = map(np.array, (shown, free, ws, plants))
    step_shown = np.linalg.norm(np.diff(shown, axis=0), axis=-1)
    step_free = np.linalg.norm(np.diff(free, axis=0), axis=-1)
    bound = step_free.max() + 1.5 * p.leash / (p.blend_s * FPS) + 0.005
    assert step_shown.max() <= bound, (step_shown.max(), bound)
    for k in range(2):
        starts = np.flatnonzero(np.diff(plants[:, k].astype(int)) == 1) + 1
        lifts = np.flatnonzero(np.diff(plants[:, k].astype(int)) == -1) + 1
        assert len(starts) >= 3 and len(lifts) >= 3            # it does step
        for s0 in starts:
            stance = plants[s0:, k]
            if stance[:BLEND_FRAMES + 1].all() and s0 + BLEND_FRAMES < len(ws):
                assert ws[s0 + BLEND_FRAMES, k] >= 1.0          # pinned within 100 ms
        for l0 in lifts:
            if not plants[l0:l0 + BLEND_FRAMES + 1, k].any() and l0 + BLEND_FRAMES < len(ws):
                assert ws[l0 + BLEND_FRAMES, k] <= 0.0           # released within 100 ms


def test_no_foot_below_the_floor():
    rng = np.random.default_rng(5)
    for floor in (0.0, 0.1):
        g = grounding.Grounding(floor)
        local = quat.identity((24,))
        for i in range(600):
            local = quat.normalize(local + rng.normal(0, 0.05, (24, 4)))
            root = np.array([0.0, floor + smpl.PELVIS_HEIGHT + rng.uniform(-0.3, 0.05), 0.0])
            contact = None if i < 300 else tuple(rng.uniform(0, 1, 2))
            out, _ = g(root, local, i / FPS, contact)
            gpos, _ = fk.forward_kinematics(root, out)
            for s in ("left", "right"):
                reach = np.linalg.norm(gpos[J[f"{s}_hip"], 1] - floor) < 0.9   # the leg reaches the floor
                if reach:
                    assert gpos[J[f"{s}_ankle"], 1] >= floor + grounding.ANKLE_REST_HEIGHT - 1e-6
                    assert gpos[J[f"{s}_foot"], 1] >= floor + grounding.TOE_REST_HEIGHT - 1e-6


def test_lifted_foot_is_released_and_stays_lifted():
    g = grounding.Grounding()
    root, local = _standing()
    for i in range(20):
        g(root, local, i / FPS)
    lifted = local.copy()
    lifted[J["left_hip"]] = quat.from_axis_angle([1, 0, 0], -1.0)     # the ankle 26 cm up: in the air
    lifted[J["left_knee"]] = quat.from_axis_angle([1, 0, 0], 1.6)
    want = _joints(root, lifted, "left_ankle")[0]
    for i in range(20, 20 + BLEND_FRAMES + 1):
        out, planted = g(root, lifted, i / FPS)
    assert not planted["left"] and planted["right"]
    got = _joints(root, out, "left_ankle")[0]
    assert np.linalg.norm(got - want) < 1e-6             # released: the leg as it came
    assert got[1] > grounding.ANKLE_REST_HEIGHT + 0.05


def _left_leg_up(hip: float, knee: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The standing pose with the left thigh raised by ``hip`` and the knee bent by ``knee`` (rad):
    (root, local, the left ankle's height above its standing height)."""
    root, local = _standing()
    up = local.copy()
    up[J["left_hip"]] = quat.from_axis_angle([1, 0, 0], -hip)
    up[J["left_knee"]] = quat.from_axis_angle([1, 0, 0], knee)
    return root, up, float(_joints(root, up, "left_ankle")[0, 1] - grounding.ANKLE_REST_HEIGHT)


def test_a_foot_on_a_step_is_pinned_where_it_stands():
    """Stairs / uneven floors: a still foot 10 cm above the floor plane is planted at its own
    height, not pulled down to the plane."""
    g = grounding.Grounding()
    root, up, h = _left_leg_up(0.6, 1.0)
    assert 0.08 < h < 0.14
    for i in range(40):
        out, planted = g(root, up, i / FPS)
    assert planted["left"]
    np.testing.assert_allclose(_joints(root, out, "left_ankle")[0], _joints(root, up, "left_ankle")[0], atol=1e-6)


def test_contact_from_elsewhere_drives_the_pin():
    """The contact interface a learned contact head will use: (left, right) probabilities
    replace the estimate (here: the pose would plant both feet)."""
    g = grounding.Grounding()
    root, local = _standing()
    pinned = []
    for i in range(60):
        r = root + np.array([0.05 * np.sin(i / 10), -0.05, 0.04 * np.cos(i / 13) - 0.04])
        out, planted = g(r, local, i / FPS, (1.0, 0.0))
        assert planted["left"] and not planted["right"]
        if i > BLEND_FRAMES:
            pinned.append(_joints(r, out, "left_ankle", "left_foot")[:, [0, 2]])
    assert np.ptp(np.array(pinned), axis=0).max() < 1e-3
    assert g.contacts() == (1.0, 0.0)
    for c in ((0.0, 0.0), (float("nan"), -3.0)):          # no contact; NaN / out of range count as none
        g2 = grounding.Grounding()
        for i in range(30):
            _, planted = g2(root, local, i / FPS, c)
            assert not any(planted.values())


def test_a_given_contact_never_plants_a_foot_the_legs_hold_in_the_air():
    """Bad input (issue 27, item 7): the contact head says planted while the legs (the camera)
    hold the foot 20 cm up: the foot stays where the legs put it, never pulled to the floor."""
    g = grounding.Grounding()
    root, up, h = _left_leg_up(1.2, 1.6)
    assert h > grounding.ContactParams().height_hi
    for i in range(40):
        out, planted = g(root, up, i / FPS, (1.0, 1.0))
        assert not planted["left"] and planted["right"]
    assert g.contacts()[0] == 0.0 and g.contacts()[1] == 1.0
    np.testing.assert_allclose(_joints(root, out, "left_ankle")[0], _joints(root, up, "left_ankle")[0], atol=1e-9)


def test_loss_blend_reaches_stance_within_half_a_second():
    b = stance.LossBlend(0.5)
    legs = quat.normalize(np.random.default_rng(1).normal(size=(8, 4)))
    for i in range(-10, 10):  # camera legs fade in over 0.5 s too
        out, w = b(legs, i / 30)
    assert w.max() == 0 and np.allclose(np.abs(quat.dot(out, legs)), 1)
    ts = np.arange(10, 30) / 30
    weights = [b(None, t)[1].min() for t in ts]
    assert weights[0] < 0.2 and all(np.diff(weights) >= 0)
    t_full = ts[np.argmax(np.array(weights) >= 1.0)] - 9 / 30
    assert t_full <= 0.5 + 1e-9
    out, w = b(None, 2.0)
    assert w.min() == 1 and np.allclose(np.abs(quat.dot(out, stance.stance_legs())), 1)


def test_loss_blend_is_per_joint():
    b = stance.LossBlend(0.5)
    legs = quat.normalize(np.random.default_rng(3).normal(size=(8, 4)))
    for i in range(30):
        b(legs, i / 30)
    ok = np.ones(8, bool)
    ok[3] = False  # one ankle leaves the frame for a second
    for i in range(30, 60):
        out, w = b(legs, i / 30, ok)
    assert w[3] == 1 and np.all(w[ok] == 0)
    assert np.allclose(np.abs(quat.dot(out[ok], legs[ok])), 1)
    assert np.isclose(abs(quat.dot(out[3], stance.stance_legs()[3])), 1)


def _foot_heading(root, out):
    _, grot = fk.forward_kinematics(root, out)
    fwd = quat.rotate(grot[J["left_ankle"]], np.array([0.0, 0.0, 1.0]))
    return np.degrees(np.arctan2(fwd[0], fwd[2]))


def test_planted_sole_keeps_its_heading_and_turns_without_a_snap():
    g = grounding.Grounding()
    root, local = _standing()
    for i in range(BLEND_FRAMES + 2):
        g(root, local, i / FPS)
    headings = []
    for i in range(BLEND_FRAMES + 2, 40):      # the estimated leg twists by a few degrees each frame
        wobble = local.copy()
        wobble[J["left_hip"]] = quat.from_axis_angle([0, 1, 0], np.radians(8.0 * np.sin(i / 3)))
        out, planted = g(root, wobble, i / FPS)
        assert planted["left"]
        headings.append(_foot_heading(root, out))
    assert np.ptp(headings) < 1e-3                    # the toe does not swing round the ankle
    turns = []
    for k in range(60):                               # a pivot: the leg turns 1.5 degrees a frame, to 90
        turned = local.copy()
        turned[J["left_hip"]] = quat.from_axis_angle([0, 1, 0], np.radians(1.5 * (k + 1)))
        out, planted = g(root, turned, (40 + k) / FPS)
        assert planted["left"]
        turns.append(_foot_heading(root, out))
    steps = np.abs(np.diff(np.unwrap(np.radians([headings[-1]] + turns))))
    assert np.degrees(steps).max() <= 1.5 + 1e-6      # it follows, never snaps
    assert abs(np.degrees(np.unwrap(np.radians([headings[-1], turns[-1]])))[1] - headings[-1]) > 50.0


def _shown_weights(g: grounding.Grounding, contacts: list[float]) -> np.ndarray:
    """Drive the left foot with given contacts while the body, knees bent, glides forward 1 m/s
    (the free ankle moves, so a pin opens a gap the leg can reach); per frame the share of the pinned point the shown
    ankle takes, from positions: |shown - free| / |pinned point - free| (0 where free)."""
    root, local = _standing(smpl.PELVIS_HEIGHT - 0.06)
    lock, out_w = None, []
    for i, c in enumerate(contacts):
        r = root + np.array([0.0, 0.0, i / FPS])
        out, planted = g(r, local, i / FPS, (c, 0.0))
        free = _joints(r, local, "left_ankle")[0]
        shown = _joints(r, out, "left_ankle")[0]
        if planted["left"] and (lock is None or c > 0 and contacts[i - 1] <= 0):
            lock = shown if g.state.feet["left"].w < 1.0 and lock is not None else free
        gap = np.linalg.norm((lock - free)[[0, 2]]) if lock is not None else 0.0
        out_w.append(np.linalg.norm((shown - free)[[0, 2]]) / gap if gap > 1e-9 else 0.0)
    return np.array(out_w)


@pytest.mark.parametrize("compiled", [False, True])
def test_the_pin_eases_in_fast_and_lets_go_slowly_without_a_jump(compiled):
    """Touch-down stops the shown foot at once horizontally (it is pinned where it was shown, so
    nothing jumps), lift-off starts slowly (the estimate often lifts before the real foot) and ends
    smoothly; a lift-off in the middle of a touch-down goes on from where the foot stood.  Python
    and compiled alike."""
    from virtooair import native
    g = grounding.Grounding(native=native.load("on") if compiled else None)
    n = BLEND_FRAMES
    contacts = [0.0] * 3 + [1.0] * 12 + [0.0] * 20 + [1.0] * (n // 2) + [0.0] * 20
    w = _shown_weights(g, contacts)
    lin = 1.0 / n                                                    # a linear blend's step
    down = 3                                                         # the first touch-down frame
    assert np.all(w[down + 1:down + 12] > 1.0 - 1e-9)                # stopped at once, and held
    up = 3 + 12
    assert 1.0 - w[up] < 0.5 * lin                                   # the release starts slowly
    assert w[up + n] < 1e-6                                          # and is over within the blend
    assert np.abs(np.diff(w[up:up + n + 1])).max() <= 1.5 * lin + 1e-6   # smoothstep's steepest step
    mid = up + 20 + n // 2                                           # lifted in the middle of a touch-down
    assert w[mid - 1] > 1.0 - 1e-9
    assert abs(w[mid] - w[mid - 1]) <= 0.5 * lin                     # no jump at the switch: a slow start


@pytest.mark.parametrize("compiled", [False, True])
def test_a_touch_down_blends_the_height_in_and_a_lift_off_mid_blend_goes_on_from_it(compiled):
    """A foot that touches down 4 cm above its standing height (within ``snap_height``: pinned on
    the floor) while the body glides on: from the first planted frame the shown ankle stands still
    horizontally; its height comes down to the floor within the blend, never jumping; lifted again
    in the middle of that blend, the shown ankle goes on from the height it had (no pop) and follows
    the estimate once released.  Python and compiled alike."""
    from virtooair import native
    p = grounding.ContactParams()
    g = grounding.Grounding(params=p, native=native.load("on") if compiled else None)
    root, local = _standing()
    local[J["left_hip"]] = quat.from_axis_angle([1, 0, 0], -0.3)
    local[J["left_knee"]] = quat.from_axis_angle([1, 0, 0], 0.6)    # the knee bent: the floor is within reach
    lift = 0.04
    root[1] += grounding.ANKLE_REST_HEIGHT + lift - _joints(root, local, "left_ankle")[0][1]
    lift_root = root.copy()
    n = BLEND_FRAMES
    contacts = [0.0] * 3 + [1.0] * (n + 5) + [0.0] * (2 * n) + [1.0] * (n // 2) + [0.0] * (2 * n)
    shown, free = [], []
    for i, c in enumerate(contacts):
        r = lift_root + np.array([0.0, 0.0, 0.3 * i / FPS])         # 0.3 m/s: within the leash for a while
        out, _ = g(r, local, i / FPS, (c, 0.0))
        shown.append(_joints(r, out, "left_ankle")[0])
        free.append(_joints(r, local, "left_ankle")[0])
    shown, free = np.array(shown), np.array(free)
    floor = grounding.ANKLE_REST_HEIGHT
    down = 3
    assert np.abs(shown[down:down + n + 5, [0, 2]] - shown[down, [0, 2]]).max() < 1e-9   # still at once
    assert abs(shown[down + n, 1] - floor) < 1e-6                    # on the floor within the blend
    dy = np.diff(shown[down - 1:down + n + 1, 1])
    assert np.all(dy <= 1e-12) and -dy.max() <= lift * 3.0 / n + 1e-9   # down, never faster than the ease's start
    second = down + n + 5 + 2 * n
    mid = second + n // 2
    assert shown[mid - 1, 1] < free[mid - 1, 1] - 0.005              # the height was still blending in
    step = np.linalg.norm(np.diff(shown[second:], axis=0), axis=-1)
    free_step = np.linalg.norm(np.diff(free[second:], axis=0), axis=-1)
    assert step.max() <= free_step.max() + 1.5 * 0.3 * (mid - second) / FPS / n + lift / n + 1e-6   # no pop
    assert np.linalg.norm(shown[-1] - free[-1]) < 1e-9               # released: the estimate again


@pytest.mark.parametrize("compiled", [False, True])
def test_a_planted_foot_lifts_off_on_the_exit_speed_ramp(compiled):
    """The estimate's ankle slides while the real foot is down: a planted foot lifts off on its
    speed only past ``exit_speed_*``, while a free foot at that speed is not planted (the entry
    ramp).  Python and compiled alike."""
    from virtooair import native
    params = grounding.ContactParams(speed_tau_s=0.02, speed_lo=0.6, speed_hi=1.2, exit_speed_lo=1.2,
                                     exit_speed_hi=2.4, leash=0.5)
    root, local = _standing()
    glide = np.array([0.0, 0.0, -1.15 / FPS])              # 1.15 m/s: past the entry ramp, below the exit's

    def run(p: grounding.ContactParams, still: int, lifted: int = 0) -> list[bool]:
        g = grounding.Grounding(params=p, native=native.load("on") if compiled else None)
        out = []
        for i in range(still + 20):
            r = root + glide * max(0, i - still) + (0.0, 0.25 if i < lifted else 0.0, 0.0)
            out.append(g(r, local, i / FPS)[1]["left"])
        return out

    held = run(params, 30)
    assert all(held[5:])                                    # planted while still, and kept through the glide
    same = dataclasses.replace(params, exit_speed_lo=0.6, exit_speed_hi=1.2)
    assert not all(run(same, 30)[30:])                      # the entry ramp alone lets it go
    # a foot that comes down onto the floor at that speed (held 25 cm up, gliding from the start) is not planted
    assert not any(run(params, 0, lifted=10))


@pytest.mark.parametrize("compiled", [False, True])
def test_the_leash_is_shorter_while_a_fresh_camera_drives_the_legs(compiled):
    """A planted foot whose estimate creeps 25 cm away (slowly, at floor height: the contact
    estimate keeps it planted) lifts off on the camera's 20 cm leash, not on the devices-only
    30 cm one.  Python and compiled alike."""
    from virtooair import native
    # the slow creep at floor height is a drift (``drift_leash``, tested below): here the plain leashes
    p = grounding.ContactParams(drift_leash=1.0)
    assert p.leash_camera < 0.25 < p.leash
    root, local = _standing()

    def planted(camera: bool) -> list[bool]:
        g = grounding.Grounding(params=p, native=native.load("on") if compiled else None)
        out = []
        for i in range(30 + 90):
            creep = min(max(0, i - 30), 90) * 0.25 / 90          # 25 cm in 1 s: 0.25 m/s
            out.append(g(root + (0.0, 0.0, -creep), local, i / FPS, camera=camera)[1]["left"])
        return out

    assert all(planted(camera=False)[5:])
    cam = planted(camera=True)
    # held until the estimate is 20 cm off (frame 102), then let go (and planted again where it stands)
    assert all(cam[5:30 + 70]) and not all(cam[30 + 70:])


@pytest.mark.parametrize("compiled", [False, True])
def test_a_foot_its_leash_lets_go_steps_instead_of_being_dragged(compiled):
    """The estimate's foot glides away at floor height (the contact estimate keeps it planted): once
    the leash lets the pin go, the shown foot steps to the estimate and is planted there, instead of
    being planted again a frame later near the old pin and dragged at leash length.  With
    ``replant_w`` 1 (the old behaviour) it trails by the leash.  Python and compiled alike."""
    from virtooair import native
    root, local = _standing()
    glide = np.array([0.0, 0.0, -0.9 / FPS])           # 0.9 m/s: below the planted foot's exit ramp

    def trail(p: grounding.ContactParams) -> tuple[np.ndarray, list[bool]]:
        g = grounding.Grounding(params=p, native=native.load("on") if compiled else None)
        gap, planted = [], []
        for i in range(30 + 90):
            r = root + glide * max(0, i - 30)
            out, pl = g(r, local, i / FPS)
            shown = _joints(r, out, "left_ankle")[0]
            free = _joints(r, local, "left_ankle")[0]
            gap.append(float(np.hypot(*(shown - free)[[0, 2]])))
            planted.append(pl["left"])
        return np.array(gap), planted

    p = grounding.ContactParams()
    assert p.replant_w < 1.0
    gap, planted = trail(p)
    assert all(planted[5:30]) and not all(planted[30:])
    assert gap[30:].max() <= p.leash + 0.9 / FPS + 1e-6      # never further behind than the leash
    tripped = 30 + int(np.argmax(gap[30:] > p.leash - 0.02))
    # within the release the foot has caught up with most of the leash, and is planted there again
    assert gap[tripped + BLEND_FRAMES] < 0.5 * p.leash
    assert any(planted[tripped + 2:tripped + 2 * BLEND_FRAMES])
    dragged, _ = trail(dataclasses.replace(p, replant_w=1.0))
    assert dragged[-30:].min() > 0.8 * p.leash                # the old way: it trails by the leash


@pytest.mark.parametrize("compiled", [False, True])
def test_foot_states_follow_a_foot_through_a_step(compiled):
    """``Grounding.foot_states``: a free foot touches down (touching down, then pinned within the
    blend), lifts off on a low contact (lifting off, then free), is planted again and let go when the
    estimate glides past the leash (let go by the leash).  Python and compiled alike."""
    from virtooair import native
    S = grounding.FOOT_STATES
    g = grounding.Grounding(native=native.load("on") if compiled else None)
    root, local = _standing(smpl.PELVIS_HEIGHT - 0.06)
    n = BLEND_FRAMES
    seen = []
    contacts = [0.0] * 3 + [1.0] * (n + 5) + [0.0] * (n + 5) + [1.0] * (2 * n + 60)
    for i, c in enumerate(contacts):
        glide = max(0, i - (3 + 2 * (n + 5) + 2 * n)) * 0.8 / FPS       # then 0.8 m/s away from the pin
        g(root + (0.0, 0.0, glide), local, i / FPS, (c, 0.0))
        seen.append(S[g.foot_states()[0]])
    assert seen[0] == "free"
    assert seen[3] == "touching down" and seen[3 + n] == "pinned"
    up = 3 + n + 5
    assert seen[up] == "lifting off" and seen[up + n] == "free"
    assert "let go by the leash" in seen[up + n + 5:]
    assert g.foot_states()[1] == S.index("free")                         # the right foot never planted


@pytest.mark.parametrize("compiled", [False, True])
def test_an_estimate_that_drifts_at_floor_height_is_held_to_the_longer_leash(compiled):
    """A planted foot's estimate creeps away at 0.25 m/s on the floor (it looks planted itself: a
    drift): the pin holds past the 30 cm leash, to ``drift_leash`` × it.  The same creep with the
    estimate lifted 10 cm (a step: above ``height_lo``) lets go at the leash; so does the drift when
    the contacts come from elsewhere (the grounding tracks no speed then).  Python and compiled alike."""
    from virtooair import native
    p = grounding.ContactParams()
    assert p.drift_leash * p.leash > 0.45 > p.leash
    root, local = _standing()

    def gap_at_release(lift: float, given: bool = False) -> float:
        g = grounding.Grounding(params=p, native=native.load("on") if compiled else None)
        for i in range(30 + 270):
            creep = max(0, i - 30) * 0.25 / FPS                              # 0.25 m/s for 3 s: 0.75 m
            r = root + (0.0, lift if i >= 30 else 0.0, -creep)
            _, pl = g(r, local, i / FPS, (1.0, 1.0) if given else None)
            if i > 30 and not pl["left"]:
                return creep
        return math.inf

    drift = gap_at_release(0.0)
    assert p.drift_leash * p.leash - 0.01 <= drift <= p.drift_leash * p.leash + 0.01
    step = gap_at_release(0.10)
    assert p.leash - 0.01 <= step <= p.leash + 0.01
    assert p.leash - 0.01 <= gap_at_release(0.0, given=True) <= p.leash + 0.01
