"""Calibration: file format and validation, T-pose checks, the trigger gesture, `virtooair calibrate`."""
import json
import subprocess
import sys

import numpy as np
import openvr
import pytest

from sources import fake_openvr as fv
from virtooair import calibration as calib, config
from virtooair.commands.calibrate import guided
from virtooair.upper_body.features import default_arm_span
from virtooair.sources.driver_synthetic import default_calibration

HMD, L, R = np.array([0.0, 1.62, 0.1]), np.array([0.8, 1.4, -0.02]), np.array([-0.78, 1.41, -0.03])


def test_save_load_roundtrip_and_atomic(tmp_path):
    p = tmp_path / "sub" / "u.json"
    calib.save(calib.Calibration(1.71, 1.65, "alice", source="manual"), p)
    c = calib.load(p)
    assert (c.arm_span, c.head_height, c.user, c.source) == (1.71, 1.65, "alice", "manual")
    assert json.loads(p.read_text())["format"] == calib.FORMAT
    assert not list(p.parent.glob("*.tmp"))


@pytest.mark.parametrize("text,needle", [
    ('{"format": "virtooair-calibration-1", "arm_span_m": 2.5, "head_height_m": 1.7}', "1.2–2.3"),
    ('{"format": "virtooair-calibration-1", "arm_span_m": 1.1, "head_height_m": 1.7}', "outside"),
    ('{"format": "virtooair-calibration-1", "arm_span_m": "1.7", "head_height_m": 1.7}', "arm span"),
    ('{"format": "virtooair-calibration-1", "arm_span_m": true, "head_height_m": 1.7}', "numbers"),
    ('{"format": "virtooair-calibration-1", "arm_span_m": 1.7, "head_height_m": 0.2}', "head height"),
    ('{"format": "virtooair-calibration-1", "head_height_m": 1.7}', "missing arm_span_m"),
    ('{"format": "other", "arm_span_m": 1.7, "head_height_m": 1.7}', "not a virtooair-calibration-1"),
    ('{"format": ', "not valid JSON"),
    ('[1, 2]', "not a"),
])
def test_invalid_files_give_clear_errors(tmp_path, text, needle):
    p = tmp_path / "c.json"
    p.write_text(text)
    with pytest.raises(calib.CalibrationError, match=needle):
        calib.load(p)


def test_missing_file_says_what_to_do(tmp_path):
    with pytest.raises(calib.CalibrationError, match="virtooair calibrate"):
        calib.load(tmp_path / "nope.json")


def test_default_path_per_user(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    assert calib.default_path("bob") == tmp_path / "virtooair" / "calibration" / "bob.json"
    assert calib.default_path("../x").name == ".._x.json"


def test_arm_span_definition_matches_ik_features_and_synthetic():
    span, head = default_calibration()
    assert abs(span - default_arm_span()) < 1e-9          # controller to controller in a T-pose
    assert calib.ARM_SPAN_RANGE[0] <= span <= calib.ARM_SPAN_RANGE[1]


def test_tpose_problems():
    assert calib.tpose_problem(HMD, L, R) is None
    assert "level" in calib.tpose_problem(HMD, L + [0, 0.3, 0], R)
    assert "raise" in calib.tpose_problem(HMD, L - [0, 0.8, 0], R - [0, 0.8, 0])
    assert "lower" in calib.tpose_problem(HMD, L + [0, 0.4, 0], R + [0, 0.4, 0])
    assert "stretch" in calib.tpose_problem(HMD, L * [0.4, 1, 1], R * [0.4, 1, 1])
    assert "between" in calib.tpose_problem(HMD + [0, 0, 0.6], L, R)


def test_measure_uses_median_and_refuses_movement():
    n = 90
    c = calib.measure(np.tile(HMD, (n, 1)), np.tile(L, (n, 1)), np.tile(R, (n, 1)))
    assert abs(c.arm_span - np.linalg.norm(L - R)) < 1e-12 and abs(c.head_height - HMD[1]) < 1e-12
    moving = np.tile(L, (n, 1)) + np.linspace(0, 0.1, n)[:, None] * [1, 0, 0]
    with pytest.raises(calib.CalibrationError, match="hold still"):
        calib.measure(np.tile(HMD, (n, 1)), moving, np.tile(R, (n, 1)))
    with pytest.raises(calib.CalibrationError, match="1.2–2.3"):          # a child / a mis-tracked hand
        calib.measure(np.tile(HMD, (n, 1)), np.tile(L * [0.6, 1, 1], (n, 1)), np.tile(R * [0.6, 1, 1], (n, 1)))


def test_trigger_calibrator_needs_hold_and_release():
    tc = calib.TriggerCalibrator()
    t, dt = 0, 11_111_111
    got = []
    for k in range(200):                     # 2.2 s held: exactly one calibration
        t += dt
        got.append(tc.feed(t, True, HMD, L, R))
    assert sum(c is not None for c in got) == 1 and next(i for i, c in enumerate(got) if c) in (90, 91)
    assert tc.feed(t + dt, False, HMD, L, R) is None
    for k in range(45):                      # released, then a short press: nothing
        t += dt
        assert tc.feed(t, True, HMD, L, R) is None
    t += dt
    assert tc.feed(t, True, None, L, R) is None and "tracked" in tc.last_problem


def test_calibrate_manual_writes_and_validates(tmp_path):
    p = tmp_path / "c.json"
    run = lambda *a: subprocess.run([sys.executable, "-m", "virtooair", "calibrate", "--set",
                                     f"calibration.file='{p}'", *a], capture_output=True, text=True, timeout=60)
    r = run("--arm-span", "1.74", "--head-height", "1.68")
    assert r.returncode == 0 and "saved" in r.stdout, r.stdout + r.stderr
    assert calib.load(p).arm_span == 1.74
    r = run("--show")
    assert r.returncode == 0 and "1.740" in r.stdout
    r = run("--arm-span", "2.9", "--head-height", "1.68")
    assert r.returncode == 2 and "1.2–2.3" in r.stdout
    assert calib.load(p).arm_span == 1.74                 # the bad value did not overwrite it


def test_calibrate_guided_with_fake_steamvr():
    trig = 1 << openvr.k_EButton_SteamVR_Trigger
    rt = fv.Runtime(devices={
        0: fv.Device(openvr.TrackedDeviceClass_HMD, "H", pos=tuple(HMD)),
        1: fv.Device(openvr.TrackedDeviceClass_Controller, "L", role=openvr.TrackedControllerRole_LeftHand,
                     pos=tuple(L), pressed=trig),
        2: fv.Device(openvr.TrackedDeviceClass_Controller, "R", role=openvr.TrackedControllerRole_RightHand,
                     pos=tuple(R), pressed=trig),
    })
    clock = [10**12]
    out = []
    cal = guided(config.from_dict({}), 5.0, vr=fv.make_module(rt), clock=lambda: clock[0], write=out.append,
                 sleep=lambda s: clock.__setitem__(0, clock[0] + int(s * 1e9)))
    assert cal is not None and abs(cal.arm_span - np.linalg.norm(L - R)) < 1e-3
    assert "T-pose" in "".join(out) and "hold still" in "".join(out)


def test_calibrate_guided_times_out_without_steamvr():
    clock = [10**12]
    out = []
    rt = fv.Runtime(init_error=openvr.error_code.InitError_Init_NoServerForBackgroundApp)
    cal = guided(config.from_dict({}), 3.0, vr=fv.make_module(rt), clock=lambda: clock[0], write=out.append,
                 sleep=lambda s: clock.__setitem__(0, clock[0] + int(s * 1e9)))
    assert cal is None and "waiting for SteamVR" in "".join(out) and rt.inits >= 2


def test_daemon_source_loads_calibration_or_refuses_a_bad_file(tmp_path):
    from virtooair.sources.driver_openvr import load_user_calibration
    from virtooair.stages.base import StageConfigError
    p = tmp_path / "c.json"
    cfg = config.from_dict({"source": {"kind": "openvr"}, "calibration": {"file": str(p)}})
    assert load_user_calibration(cfg) == (None, p)                   # none yet: default span, not fatal
    calib.save(calib.Calibration(1.8, 1.7), p)
    cal, path = load_user_calibration(cfg)
    assert cal.arm_span == 1.8 and path == p
    p.write_text('{"format": "virtooair-calibration-1", "arm_span_m": 0.4, "head_height_m": 1.7}')
    with pytest.raises(StageConfigError, match="1.2–2.3"):
        load_user_calibration(cfg)
