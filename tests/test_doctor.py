"""`virtooair doctor`: on this machine (no SteamVR, no Vive, no camera) and with fakes."""
import json
import socket
import subprocess
import sys

import openvr

from sources import fake_openvr as fv
from virtooair import config, diagnostics as dg
from virtooair.net import free_port


def _doctor(*args, env=None):
    return subprocess.run([sys.executable, "-m", "virtooair", "doctor", *args], capture_output=True, text=True,
                          timeout=60, env=env)


def test_doctor_on_this_machine_synthetic_is_ready(tmp_path):
    import os
    env = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path)}
    r = _doctor("--zmq-port", str(free_port()), "--metrics-port", str(free_port()), env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    for section in ("OpenVR", "USB (HID)", "Cameras (V4L2)", "Models", "Ports", "Calibration"):
        assert f"\n{section}\n" in "\n" + r.stdout, section
    assert "SteamVR not available" in r.stdout and "sha256" in r.stdout
    assert "source 'synthetic': ready" in r.stdout
    assert "Unable to read VR Path Registry" not in r.stderr       # the runtime's message is captured


def test_doctor_openvr_without_steamvr_fails_with_advice(tmp_path):
    import os
    env = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path)}
    r = _doctor("--source", "openvr", "--json", "--zmq-port", str(free_port()), "--metrics-port", str(free_port()), env=env)
    assert r.returncode == 1
    doc = json.loads(r.stdout)
    assert not doc["ok"] and doc["source"] == "openvr"
    bad = [f for f in doc["findings"] if f["status"] == "FAIL" and f["required"]]
    assert bad and bad[0]["section"] == "OpenVR" and "SteamVR" in bad[0]["fix"]
    cal = next(f for f in doc["findings"] if f["section"] == "Calibration")
    assert cal["status"] == "warn" and "virtooair calibrate" in cal["fix"]


def test_port_in_use_is_required_failure():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        cfg = config.from_dict({"publish": {"port": port}})
        f = dg.check_ports(cfg)
        assert f[0].status == dg.FAIL and f[0].required and str(port) in f[0].message
        assert dg.exit_code(f) == 1


def test_openvr_running_lists_devices_and_missing_controller():
    rt = fv.Runtime(devices={
        0: fv.Device(openvr.TrackedDeviceClass_HMD, "LHR-HMD"),
        1: fv.Device(openvr.TrackedDeviceClass_Controller, "LHR-C1", role=openvr.TrackedControllerRole_LeftHand),
        2: fv.Device(openvr.TrackedDeviceClass_TrackingReference, "LHB-A"),
        5: fv.Device(openvr.TrackedDeviceClass_GenericTracker, "LHR-T1"),
    })
    cfg = config.from_dict({"source": {"kind": "openvr", "openvr": {"trackers": ["LHR-T9=hip"]}}})
    f = dg.check_openvr(cfg, fv.make_module(rt))
    assert f[0].status == dg.OK and any("left serial LHR-C1" in d for d in f[0].details)
    assert any("base station" in d for d in f[0].details)
    msgs = {x.message: x for x in f}
    assert msgs["SteamVR sees 1 of 2 controllers"].status == dg.FAIL
    assert any("LHR-T9" in m and "not seen" in m for m in msgs)
    assert any("LHR-T1" in m and "no role" in m for m in msgs)
    assert rt.shutdowns == 1 and dg.exit_code(f) == 1


def test_openvr_not_running_advice_from_init_error():
    rt = fv.Runtime(init_error=openvr.error_code.InitError_Init_NoServerForBackgroundApp)
    f = dg.check_openvr(config.from_dict({"source": {"kind": "openvr"}}), fv.make_module(rt))
    assert f[0].status == dg.FAIL and "not running: start SteamVR" in f[0].fix


def test_cameras_from_sysfs(tmp_path):
    dev, sysd = tmp_path / "dev", tmp_path / "sys"
    dev.mkdir()
    for n, name in (("video0", "HD Pro Webcam C920"), ("video1", "HD Pro Webcam C920"), ("video10", "bcm2835")):
        (dev / n).write_bytes(b"")
        (sysd / n).mkdir(parents=True)
        (sysd / n / "name").write_text(name + "\n")
    f = dg.check_cameras(config.from_dict({}), dev, sysd)
    assert f[0].status == dg.OK and f[0].details[0].endswith("video0: HD Pro Webcam C920")
    assert len(f[0].details) == 3 and "video10" in f[0].details[2]
    f = dg.check_cameras(config.from_dict({}), tmp_path / "none", sysd)
    assert f[0].status == dg.INFO and not f[0].required


def test_corrupt_and_missing_models(tmp_path):
    bad = tmp_path / "ik.onnx"
    bad.write_bytes(b"not a model")
    f = dg.check_model("Models", bad, True, "upper-body IK", ik=True)
    assert f.status == dg.FAIL and f.required and "cannot be loaded" in f.message and f.details[0].startswith("sha256")
    f = dg.check_model("Models", tmp_path / "none.onnx", False, "x")
    assert f.status == dg.WARN and "missing" in f.message


def test_invalid_calibration_file_fails_for_openvr(tmp_path):
    p = tmp_path / "c.json"
    p.write_text('{"format": "virtooair-calibration-1", "arm_span_m": 3.4, "head_height_m": 1.7}')
    cfg = config.from_dict({"source": {"kind": "openvr"}, "calibration": {"file": str(p)}})
    f = dg.check_calibration(cfg)
    assert f[0].status == dg.FAIL and "3.4" in f[0].message and "1.2–2.3" in f[0].message


def test_corrupt_ik_model_is_required_even_for_synthetic(tmp_path):
    bad = tmp_path / "ik.onnx"
    bad.write_bytes(b"garbage")
    f = dg.check_models(config.from_dict({"upper_body": {"model": str(bad)}}))
    assert f[0].status == dg.FAIL and f[0].required        # the daemon would stop on it (exit 2)
    f = dg.check_models(config.from_dict({"upper_body": {"model": str(tmp_path / "none.onnx")}}))
    assert f[0].status == dg.WARN and not f[0].required    # synthetic publishes ground truth instead
