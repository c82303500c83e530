"""Tracker mountings in the calibration file, measured in the T-pose; role problems in
calibration and `virtooair doctor` (fake SteamVR)."""
import json

import numpy as np
import openvr
import pytest
from sources import fake_openvr as fv
from virtooair import calibration as calib
from virtooair import config
from virtooair import diagnostics as dg
from virtooair.commands.calibrate import guided
from virtooair.core import quat, rig, smpl
from virtooair.fusion import trackers as T

J = smpl.J
TRACKERS = ["T-HIP=hip", "T-LF=left_foot", "T-RF=right_foot"]


def tpose_devices(swap_feet: bool = False, mount=None):
    """Headset, controllers and trackers of the default skeleton in a T-pose facing SteamVR
    forward (-z), as fake SteamVR devices by index."""
    hmd_rot = quat.from_axis_angle([0, 1, 0], 0.0)
    gpos, grot = T.tpose_body(np.array([0.0, 0.0, 0.0]), hmd_rot)
    hp, hr = rig.attach(gpos[J["head"]], grot[J["head"]], rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT)
    gpos, grot = T.tpose_body(hp, hr)
    hp, hr = rig.attach(gpos[J["head"]], grot[J["head"]], rig.HEAD_TO_HMD_POS, rig.HEAD_TO_HMD_ROT)
    trig = 1 << openvr.k_EButton_SteamVR_Trigger
    devs = {0: fv.Device(openvr.TrackedDeviceClass_HMD, "H", pos=tuple(hp), rot=tuple(hr))}
    for i, (side, role) in enumerate(((("left"), openvr.TrackedControllerRole_LeftHand),
                                      ("right", openvr.TrackedControllerRole_RightHand)), 1):
        p, q = rig.attach(gpos[J[f"{side}_wrist"]], grot[J[f"{side}_wrist"]], rig.WRIST_TO_CONTROLLER_POS[side],
                          rig.WRIST_TO_CONTROLLER_ROT[side])
        devs[i] = fv.Device(openvr.TrackedDeviceClass_Controller, side[0].upper(), role=role, pos=tuple(p),
                            rot=tuple(q), pressed=trig)
    mount = mount or T.DEFAULT_OFFSETS
    roles = {"T-HIP": "hip", "T-LF": "left_foot", "T-RF": "right_foot"}
    if swap_feet:
        roles["T-LF"], roles["T-RF"] = "right_foot", "left_foot"
    for i, (serial, worn_on) in enumerate(roles.items(), 5):
        o, j = mount[worn_on], T.ROLE_JOINT[worn_on]
        p, q = rig.attach(gpos[j], grot[j], np.array(o.pos), np.array(o.rot))
        devs[i] = fv.Device(openvr.TrackedDeviceClass_GenericTracker, serial, pos=tuple(p), rot=tuple(q))
    return devs


def run_guided(devs):
    rt = fv.Runtime(devices=devs)
    clock = [10**12]
    out = []
    cfg = config.from_dict({"source": {"openvr": {"trackers": TRACKERS}}})
    cal = guided(cfg, 5.0, vr=fv.make_module(rt), clock=lambda: clock[0], write=out.append,
                 sleep=lambda s: clock.__setitem__(0, clock[0] + int(s * 1e9)))
    return cal


def test_old_file_without_tracker_offsets_loads(tmp_path):
    p = tmp_path / "old.json"
    p.write_text(json.dumps({"format": calib.FORMAT, "user": "u", "arm_span_m": 1.7, "head_height_m": 1.6}))
    c = calib.load(p)
    assert c.trackers == {} and calib.tracker_offsets(c) == {}
    assert T.TrackerFusion(calib.tracker_offsets(c)).offsets == T.DEFAULT_OFFSETS


def test_tracker_offsets_roundtrip(tmp_path):
    p = tmp_path / "c.json"
    off = T.Offset((0.01, 0.04, -0.12), tuple(quat.from_axis_angle([0, 1, 0], 3.0)))
    calib.save(calib.Calibration(1.7, 1.6, trackers={"hip": off.to_dict()}), p)
    got = calib.tracker_offsets(calib.load(p))["hip"]
    np.testing.assert_allclose(got.pos, off.pos, atol=1e-5)
    assert quat.geodesic_angle(np.array(got.rot), np.array(off.rot)) < 1e-4


@pytest.mark.parametrize("offsets,needle", [
    ({"knee": {"pos": [0, 0, 0], "rot": [0, 0, 0, 1]}}, "unknown role"),
    ({"hip": {"pos": [0, 0], "rot": [0, 0, 0, 1]}}, "tracker_offsets.hip"),
    ({"hip": {"pos": [0, 0, 2.0], "rot": [0, 0, 0, 1]}}, "0.5 m"),
    ({"hip": {"pos": [0, 0, 0], "rot": [0, 0, 0, 3]}}, "unit"),
    ([1, 2], "must be an object"),
])
def test_bad_tracker_offsets_are_clear_errors(tmp_path, offsets, needle):
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"format": calib.FORMAT, "arm_span_m": 1.7, "head_height_m": 1.6,
                             "tracker_offsets": offsets}))
    with pytest.raises(calib.CalibrationError, match=needle):
        calib.load(p)


def test_guided_calibration_measures_tracker_offsets():
    mount = {**T.DEFAULT_OFFSETS, "hip": T.Offset((0.03, 0.06, -0.15), tuple(quat.from_axis_angle([0, 1, 0], 2.8)))}
    cal = run_guided(tpose_devices(mount=mount))
    assert cal is not None and cal.problems == []
    got = calib.tracker_offsets(cal)
    assert set(got) == {"hip", "left_foot", "right_foot"}
    for r in got:
        np.testing.assert_allclose(got[r].pos, mount[r].pos, atol=1e-4)
        assert quat.geodesic_angle(np.array(got[r].rot), np.array(mount[r].rot)) < 1e-3


def test_guided_calibration_says_when_feet_are_swapped(capsys):
    cal = run_guided(tpose_devices(swap_feet=True))
    assert cal is not None and any("swapped" in p for p in cal.problems)


def test_doctor_checks_tracker_roles():
    cfg = config.from_dict({"source": {"kind": "openvr", "openvr": {"trackers": TRACKERS}}})
    ok = dg.check_tracker_roles(cfg, fv.make_module(fv.Runtime(devices=tpose_devices())))
    assert [f.status for f in ok] == [dg.OK]
    bad = dg.check_tracker_roles(cfg, fv.make_module(fv.Runtime(devices=tpose_devices(swap_feet=True))))
    assert any(f.status == dg.WARN and "swapped" in f.message for f in bad)
    devs = tpose_devices()
    devs[5].pos, devs[6].pos = devs[6].pos, devs[5].pos          # the hip tracker on a foot and back
    msgs = [f.message for f in dg.check_tracker_roles(cfg, fv.make_module(fv.Runtime(devices=devs)))]
    assert any("'hip' tracker" in m for m in msgs) and any("'left_foot' tracker" in m for m in msgs)
    assert dg.check_tracker_roles(config.from_dict({}), None) == []
