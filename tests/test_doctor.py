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


# ---- why a video device cannot be opened (issue 30: the camera in a container) ----------
_NO_DAC = ["--bounding-set", "-dac_override,-dac_read_search", "--inh-caps", "-dac_override,-dac_read_search"]


def _fake_video_device(tmp_path, mode=0o660):
    """A node owned like a webcam's (uid 10001, group video 44) that root without
    CAP_DAC_OVERRIDE may open only through the group."""
    import os
    d = tmp_path / "dev"
    d.mkdir()
    d.chmod(0o755)
    node = d / "video0"
    node.write_bytes(b"")
    os.chown(node, 10001, 44)
    node.chmod(mode)
    return node


def _unprivileged(*argv, groups="", container=False):
    import os
    import shutil

    import pytest
    if os.geteuid() != 0 or shutil.which("setpriv") is None:
        pytest.skip("needs root and setpriv (util-linux) to drop CAP_DAC_OVERRIDE for a real EACCES")
    env = {k: v for k, v in os.environ.items() if k != "container"}
    if container:
        env["container"] = "podman"    # what podman sets; in_container() reads it
    grp_args = [f"--groups={groups}"] if groups else ["--clear-groups"]
    return subprocess.run(["setpriv", *_NO_DAC, *grp_args, sys.executable, *argv], capture_output=True, text=True,
                          timeout=90, env=env)


def test_doctor_in_a_container_says_the_process_is_not_in_the_devices_group(tmp_path):
    node = _fake_video_device(tmp_path)
    r = _unprivileged("-m", "virtooair", "doctor", "--set", "camera.enabled=true",
                      "--set", f'camera.device="{node}"', "--zmq-port", str(free_port()),
                      "--metrics-port", str(free_port()), container=True)
    assert r.returncode == 1, r.stdout + r.stderr          # the camera is required with camera.enabled
    assert f"{node} (camera / legs)" not in r.stdout       # not listed as fine
    assert "permission denied: not in the device's group" in r.stdout and "(44)" in r.stdout, r.stdout
    assert "--group-add 44" in r.stdout and "VIDEO_GID=44" in r.stdout


def test_open_problem_names_the_cause(tmp_path):
    node = _fake_video_device(tmp_path)
    probe = ("import sys; from virtooair import diagnostics as dg; w = dg.open_problem(sys.argv[1]); "
             "print('OPEN' if w is None else w[0] + ' || ' + w[1])")
    out = _unprivileged("-c", probe, str(node)).stdout
    assert "not in the device's group video (44)" in out and "this process is uid 0 in groups root (0)" in out, out
    member = _unprivileged("-c", probe, str(node), groups="44")
    assert member.stdout.strip() == "OPEN", member.stdout + member.stderr
    node.chmod(0o600)
    no_rw = _unprivileged("-c", probe, str(node), groups="44")
    assert "the group may not read and write it" in no_rw.stdout, no_rw.stdout
    gone = _unprivileged("-c", probe, str(tmp_path / "dev" / "video7"), container=True)
    assert "not present || pass it into the container: --device" in gone.stdout, gone.stdout


def test_device_errors_in_and_outside_a_container(monkeypatch, tmp_path):
    import errno
    node = _fake_video_device(tmp_path)
    denied = PermissionError(errno.EACCES, "Permission denied")
    monkeypatch.setattr(dg, "in_container", lambda: False)
    what, fix = dg.explain_open_error(str(node), denied)
    assert "not in the device's group video (44)" in what and fix == "sudo usermod -aG video $USER, then log in again"
    monkeypatch.setattr(dg, "in_container", lambda: True)
    assert "--group-add 44" in dg.explain_open_error(str(node), denied)[1]
    what, fix = dg.explain_open_error("/dev/video0", PermissionError(errno.EPERM, "Operation not permitted"))
    assert "device cgroup" in what and "--device /dev/video0" in fix
    what, fix = dg.explain_open_error("/dev/video0", OSError(errno.EBUSY, "busy"))
    assert what.startswith("busy")
