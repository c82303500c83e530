"""OpenVR source: device mapping, pose conversion, flags, buttons, calibration gesture and
SteamVR coming and going — through a fake with pyopenvr's API, plus the real package."""
import logging

import numpy as np
import openvr
import pytest

import fake_openvr as fv
from virtooair import calibration as calib
from virtooair.core import quat
from virtooair.protocol.v1 import Flag
from virtooair.shm import layouts
from virtooair.sources.driver_openvr import OpenVRSource, pose_dtype

HMD_POS, L_POS, R_POS = (0.1, 1.6, 0.2), (0.88, 1.38, 0.15), (-0.7, 1.37, 0.16)
HIP_POS = (0.1, 1.0, 0.2)
ROT = tuple(quat.normalize(quat.from_rotvec([0.1, 2.5, -0.2])))


def runtime(**kw) -> fv.Runtime:
    rt = fv.Runtime()
    rt.devices = {
        0: fv.Device(openvr.TrackedDeviceClass_HMD, "LHR-HMD", pos=HMD_POS, rot=ROT),
        1: fv.Device(openvr.TrackedDeviceClass_TrackingReference, "LHB-1"),
        3: fv.Device(openvr.TrackedDeviceClass_Controller, "LHR-RIGHT", role=openvr.TrackedControllerRole_RightHand,
                     pos=R_POS),
        4: fv.Device(openvr.TrackedDeviceClass_Controller, "LHR-LEFT", role=openvr.TrackedControllerRole_LeftHand,
                     pos=L_POS),
        6: fv.Device(openvr.TrackedDeviceClass_GenericTracker, "LHR-HIP", pos=HIP_POS),
        7: fv.Device(openvr.TrackedDeviceClass_GenericTracker, "LHR-UNLISTED"),
    }
    for k, v in kw.items():
        setattr(rt, k, v)
    return rt


def source(rt, **kw) -> OpenVRSource:
    kw.setdefault("trackers", ["LHR-HIP=hip"])
    s = OpenVRSource(vr=fv.make_module(rt), **kw)
    s.open()
    return s


def read(s, now=None):
    rec = np.zeros((), layouts.TRACKER_SAMPLE)
    ok = s.read(rec, now if now is not None else 10**12)
    return ok, rec


def test_fake_matches_pyopenvr_signatures():
    assert fv.check_signatures() == []


def test_pose_dtype_matches_ctypes_struct():
    arr = (openvr.TrackedDevicePose_t * 2)()
    arr[1].mDeviceToAbsoluteTracking.m[2][3] = 7.5
    arr[1].eTrackingResult = openvr.TrackingResult_Running_OK
    arr[1].bPoseIsValid = 1
    v = np.frombuffer(arr, dtype=pose_dtype(openvr), count=2)
    assert v["m"][1, 2, 3] == 7.5 and v["result"][1] == 200 and v["valid"][1] == 1 and v["valid"][0] == 0


def test_maps_devices_by_class_role_and_serial():
    rt = runtime()
    s = source(rt)
    ok, rec = read(s)
    assert ok and s.state == "connected"
    assert rt.pose_calls[-1][0] == openvr.TrackingUniverseStanding
    assert list(s.slot_index[:4]) == [0, 4, 3, 6]
    assert np.allclose(rec["dev_pos"][layouts.HMD], HMD_POS, atol=1e-6)
    assert np.allclose(rec["dev_pos"][layouts.LEFT], L_POS, atol=1e-6)
    assert np.allclose(rec["dev_pos"][layouts.RIGHT], R_POS, atol=1e-6)
    assert quat.geodesic_angle(rec["dev_rot"][layouts.HMD], ROT) < 1e-5   # float32 matrix → quat
    assert layouts.TRACKER_ROLES[rec["dev_role"][3]] == "hip" and rec["dev_valid"][3]
    assert np.allclose(rec["dev_pos"][3], HIP_POS, atol=1e-6)
    assert rec["dev_valid"][4:].sum() == 0            # the unlisted tracker is not used
    f = Flag(int(rec["flags"]))
    assert Flag.HMD_TRACKED in f and Flag.LEFT_CONTROLLER_TRACKED in f and Flag.RIGHT_CONTROLLER_TRACKED in f
    assert Flag.CALIBRATED not in f and rec["has_gt"] == 0
    assert rec["t_sample"] > 0 and rec["source_seq"] == 1


def test_extra_tracker_is_published_by_compose():
    from virtooair.fusion.compose import compose
    ok, rec = read(source(runtime()))
    pose = compose(rec)
    assert set(pose.trackers) == {"hip"} and np.allclose(pose.trackers["hip"][:3], HIP_POS, atol=1e-6)


def test_controllers_without_role_take_free_hands():
    rt = runtime()
    for i in (3, 4):
        rt.devices[i].role = openvr.TrackedControllerRole_Invalid
    s = source(rt)
    read(s)
    assert sorted(s.slot_index[1:3]) == [3, 4]


@pytest.mark.parametrize("change", ["invalid", "out_of_range", "calibrating", "disconnected", "nan"])
def test_tracking_loss_clears_validity_and_flag(change):
    rt = runtime()
    d = rt.devices[4]
    if change == "invalid":
        d.valid = False
    elif change == "out_of_range":
        d.result = openvr.TrackingResult_Running_OutOfRange
    elif change == "calibrating":
        d.result = openvr.TrackingResult_Calibrating_InProgress
    elif change == "disconnected":
        d.connected = False
    else:
        d.pos = (float("nan"), 1.0, 0.0)
    ok, rec = read(source(rt))
    assert ok and not rec["dev_valid"][layouts.LEFT] and rec["dev_valid"][layouts.RIGHT]
    assert not rec["flags"] & Flag.LEFT_CONTROLLER_TRACKED and rec["flags"] & Flag.HMD_TRACKED
    assert np.all(np.isfinite(rec["dev_rot"]))


def test_buttons_from_mask_and_analogue_trigger():
    rt = runtime()
    rt.devices[4].pressed = (1 << openvr.k_EButton_Grip) | (1 << openvr.k_EButton_ApplicationMenu)
    rt.devices[3].trigger = 0.95
    ok, rec = read(source(rt))
    assert rec["buttons"][1] == layouts.BUTTON_GRIP | layouts.BUTTON_MENU
    assert rec["buttons"][2] == layouts.BUTTON_TRIGGER
    rt.devices[4].pressed = 1 << openvr.k_EButton_SteamVR_Trigger
    ok, rec = read(source(rt))
    assert rec["buttons"][1] == layouts.BUTTON_TRIGGER


def test_steamvr_not_running_then_starting_then_quitting(caplog):
    rt = runtime(init_error=openvr.error_code.InitError_Init_NoServerForBackgroundApp)
    caplog.set_level(logging.INFO)
    t = 10**12
    s = source(rt, clock=lambda: t)
    assert s.state == "not running" and "NoServerForBackgroundApp" in s.error
    ok, rec = read(s, t)                       # heartbeat sample: nothing valid, flagged
    assert ok and rec["dev_valid"].sum() == 0 and rec["flags"] & Flag.STALE_INPUT and rec["flags"] & Flag.DEGRADED
    assert not read(s, t + 10**6)[0]           # heartbeats are rate-limited
    for k in range(1, 6):                      # retried, logged once
        read(s, t + k * 20 * 10**9)
    assert rt.inits >= 3
    assert sum("SteamVR not available" in r.message for r in caplog.records) == 1
    rt.init_error = None
    ok, rec = read(s, t + 200 * 10**9)
    assert s.state == "connected" and rec["flags"] & Flag.HMD_TRACKED
    rt.events.append((openvr.VREvent_Quit, 0))
    ok, rec = read(s, t + 201 * 10**9)
    assert s.system is None and rt.acks == 1 and rt.shutdowns == 1 and rec["dev_valid"].sum() == 0
    ok, rec = read(s, t + 210 * 10**9)         # SteamVR back: reconnects
    assert s.state == "connected" and rec["dev_valid"][0]


def test_device_events_trigger_rescan():
    rt = runtime()
    s = source(rt)
    read(s)
    rt.devices[4].role, rt.devices[3].role = rt.devices[3].role, rt.devices[4].role
    rt.events.append((openvr.VREvent_TrackedDeviceRoleChanged, 3))
    read(s)
    assert list(s.slot_index[1:3]) == [3, 4]


def test_runtime_error_mid_session_disconnects_not_raises():
    rt = runtime()
    s = source(rt)
    read(s)

    def boom(*a):
        raise openvr.error_code.TrackedProp_CouldNotContactServer(0)
    s.system.getDeviceToAbsoluteTrackingPose = boom
    ok, rec = read(s, 10**13)
    assert s.system is None and s.state == "disconnected"


def test_live_calibration_gesture_saves_file(tmp_path):
    rt = runtime()
    path = tmp_path / "cal.json"
    clock = [10**12]
    s = source(rt, calibration_path=path, live_calibration=True, clock=lambda: clock[0])
    ok, rec = read(s, clock[0])
    assert not rec["flags"] & Flag.CALIBRATED
    for d in (rt.devices[3], rt.devices[4]):
        d.pressed = 1 << openvr.k_EButton_SteamVR_Trigger
    for k in range(80):                        # 0.88 s: not long enough
        clock[0] += 11_111_111
        read(s, clock[0])
    assert not path.exists()
    for k in range(20):
        clock[0] += 11_111_111
        ok, rec = read(s, clock[0])
    cal = calib.load(path)
    assert abs(cal.arm_span - np.linalg.norm(np.subtract(L_POS, R_POS))) < 1e-3
    assert abs(cal.head_height - HMD_POS[1]) < 1e-3
    assert rec["flags"] & Flag.CALIBRATED and abs(rec["arm_span"] - cal.arm_span) < 1e-3


def test_calibration_gesture_outside_tpose_is_refused(tmp_path):
    rt = runtime()
    rt.devices[4].pos = (0.3, 1.0, 0.2)        # left arm hanging down
    for d in (rt.devices[3], rt.devices[4]):
        d.pressed = 1 << openvr.k_EButton_SteamVR_Trigger
    clock = [10**12]
    s = source(rt, calibration_path=tmp_path / "c.json", clock=lambda: clock[0])
    for k in range(200):
        clock[0] += 11_111_111
        read(s, clock[0])
    assert not (tmp_path / "c.json").exists() and s.calibration is None


def test_real_package_without_steamvr_is_handled():
    s = OpenVRSource()                         # imports and initialises the real pyopenvr
    s.open()
    assert s.system is None and s.state in ("not running", "unavailable")
    rec = np.zeros((), layouts.TRACKER_SAMPLE)
    assert s.read(rec, 10**12) and rec["flags"] & Flag.STALE_INPUT and rec["dev_valid"].sum() == 0
    s.close()


def test_openvr_samples_drive_the_upper_body_like_synthetic_ones():
    """Devices of a synthetic body reported through the (fake) OpenVR API → upper body on them."""
    from virtooair.core import fk, smpl
    from virtooair.fusion.compose import compose_upper
    from virtooair.upper_body.onnx_model import IKModel
    from virtooair.sources.driver_synthetic import SyntheticSource
    from virtooair import model_files as paths
    from virtooair.upper_body.solver import UpperBodySolver
    import committed
    committed.model("ik_upper.onnx")
    syn = SyntheticSource(2)
    gt = np.zeros((), layouts.TRACKER_SAMPLE)
    for _ in range(40):
        syn.read(gt, 0)
        syn.idle()
    rt = fv.Runtime(devices={
        0: fv.Device(openvr.TrackedDeviceClass_HMD, "H", pos=tuple(gt["dev_pos"][0]), rot=tuple(gt["dev_rot"][0])),
        1: fv.Device(openvr.TrackedDeviceClass_Controller, "L", role=openvr.TrackedControllerRole_LeftHand,
                     pos=tuple(gt["dev_pos"][1]), rot=tuple(gt["dev_rot"][1])),
        2: fv.Device(openvr.TrackedDeviceClass_Controller, "R", role=openvr.TrackedControllerRole_RightHand,
                     pos=tuple(gt["dev_pos"][2]), rot=tuple(gt["dev_rot"][2])),
    })
    ok, rec = read(source(rt, trackers=[]))
    out = np.zeros((), layouts.POSE)
    UpperBodySolver(IKModel(paths.model_path("ik_upper.onnx"))).solve(rec, out)
    p = compose_upper(rec, out)
    assert p.flags & Flag.LEGS_FALLBACK and not p.flags & Flag.GROUND_TRUTH
    gp, gr = fk.forward_kinematics(p.root, p.quats.astype(np.float64))
    gtp, _ = fk.forward_kinematics(gt["gt_root"], gt["gt_quats"])
    J = smpl.J
    for j in ("head", "left_wrist", "right_wrist"):          # float32 matrices: sub-millimetre
        assert np.linalg.norm(gp[J[j]] - gtp[J[j]]) < 1.5e-3, j
