"""What `virtooair doctor` checks: each check returns Findings (status, what, what to do).

A finding is ``required`` when the configured pipeline cannot work without it (the
OpenVR runtime for ``source.kind = "openvr"``, the IK model for the upper-body stage,
the camera for ``camera.enabled``, free ports always); doctor's exit code is 1 iff a
required finding failed.  Everything is probed read-only: SteamVR is opened as a
background app and shut down again, ports are bound and released, models are loaded
into a throwaway onnxruntime session.
"""
from __future__ import annotations

import errno
import grp
import hashlib
import os
import socket
import stat
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from . import calibration as calib
from . import exit_codes, priority
from .model_files import model_path, models_dir
from .pipeline import camera_stage, legs_stage, upper_body_runs
from .sources import registry
from .sources.driver_openvr import captured_stderr

OK, WARN, FAIL, INFO = "ok", "warn", "FAIL", "info"


@dataclass
class Finding:
    section: str
    status: str                 # ok | warn | FAIL | info
    message: str
    fix: str = ""
    required: bool = False
    details: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"section": self.section, "status": self.status, "message": self.message, "fix": self.fix,
                "required": self.required, "details": self.details}


# ---- OpenVR -----------------------------------------------------------------------
_INIT_ADVICE = {
    "InitError_Init_PathRegistryNotFound": "SteamVR is not installed for this user: install Steam and SteamVR "
                                           "and start SteamVR once",
    "InitError_Init_InstallationNotFound": "SteamVR is not installed: install Steam and SteamVR",
    "InitError_Init_InstallationCorrupt": "the SteamVR installation is broken: verify it in Steam",
    "InitError_Init_NoServerForBackgroundApp": "SteamVR is installed but not running: start SteamVR",
    "InitError_Init_HmdNotFound": "SteamVR runs but finds no headset: check the headset's cables / link box "
                                  "and the USB devices below",
    "InitError_Init_HmdNotFoundPresenceFailed": "SteamVR finds no headset: check cables / link box",
    "InitError_Init_VRClientDLLNotFound": "the SteamVR client library is missing: reinstall SteamVR",
}


def check_openvr(cfg: Any, vr: ModuleType | None = None) -> list[Finding]:
    need = registry.of(cfg).runtime == "openvr"
    if vr is None:
        try:
            import openvr
        except Exception as e:       # package missing or its native library fails to load
            return [Finding("OpenVR", FAIL if need else WARN, f"the openvr package cannot be imported: {e}",
                            "pip install openvr (it is a run-time dependency)", need)]
        vr = openvr
    try:
        with captured_stderr() as said:
            system = vr.init(vr.VRApplication_Background)
    except vr.error_code.OpenVRError as e:
        name = type(e).__name__
        return [Finding("OpenVR", FAIL if need else INFO, f"SteamVR not available ({name})",
                        _INIT_ADVICE.get(name, "start SteamVR and check its status window") +
                        ("" if need else " (only needed with --source openvr)"), need,
                        [f"openvr: {line}" for line in said if line.strip()])]
    try:
        details = []
        counts = {"hmd": 0, "controller": 0}
        tracker_serials: set[str] = set()
        names = {vr.TrackedDeviceClass_HMD: "headset", vr.TrackedDeviceClass_Controller: "controller",
                 vr.TrackedDeviceClass_GenericTracker: "tracker",
                 vr.TrackedDeviceClass_TrackingReference: "base station"}
        roles = {vr.TrackedControllerRole_LeftHand: "left", vr.TrackedControllerRole_RightHand: "right"}
        for i in range(vr.k_unMaxTrackedDeviceCount):
            cls = int(system.getTrackedDeviceClass(i))
            if cls == vr.TrackedDeviceClass_Invalid:
                continue
            try:
                serial = system.getStringTrackedDeviceProperty(i, vr.Prop_SerialNumber_String)
            except vr.error_code.OpenVRError:
                serial = "?"
            extra = ""
            if cls == vr.TrackedDeviceClass_Controller:
                extra = " " + roles.get(int(system.getControllerRoleForTrackedDeviceIndex(i)), "no hand yet")
                counts["controller"] += 1
            elif cls == vr.TrackedDeviceClass_HMD:
                counts["hmd"] += 1
            elif cls == vr.TrackedDeviceClass_GenericTracker:
                tracker_serials.add(serial)
            connected = "" if system.isTrackedDeviceConnected(i) else " (not connected)"
            details.append(f"#{i} {names.get(cls, f'class {cls}')}{extra} serial {serial}{connected}")
    finally:
        try:
            vr.shutdown()
        except Exception:
            pass
    out = [Finding("OpenVR", OK, "SteamVR is running", details=details)]
    if counts["hmd"] == 0:
        out.append(Finding("OpenVR", FAIL if need else WARN, "SteamVR sees no headset",
                           "connect the headset (link box power, USB, HDMI/DP) and wait for SteamVR to show it",
                           need))
    if counts["controller"] < 2:
        out.append(Finding("OpenVR", FAIL if need else WARN, f"SteamVR sees {counts['controller']} of 2 controllers",
                           "switch the controllers on (hold the system button) and pair them in SteamVR",
                           need))
    configured = {e.partition("=")[0].strip() for e in cfg.source.openvr.trackers}
    seen = tracker_serials
    for s in sorted(configured - seen):
        out.append(Finding("OpenVR", WARN, f"configured tracker {s} is not seen by SteamVR",
                           "switch it on and pair it, or remove it from source.openvr.trackers"))
    for s in sorted(seen - configured):
        out.append(Finding("OpenVR", INFO, f"tracker {s} has no role and is ignored",
                           f'add "{s}=hip" (or another role) to source.openvr.trackers to publish it'))
    return out


def check_tracker_roles(cfg: Any, vr: ModuleType | None = None) -> list[Finding]:
    """Where the configured trackers are now against their roles (``fusion.trackers.role_problems``):
    run with the user standing upright."""
    if not cfg.source.openvr.trackers:
        return []
    from .fusion.compose import trackers_of
    from .fusion.trackers import role_problems
    from .shm import layouts
    from .sources.driver_openvr import OpenVRSource
    try:
        src = OpenVRSource(rate_hz=cfg.source.rate_hz, trackers=cfg.source.openvr.trackers, live_calibration=False,
                           user=cfg.daemon.user, retry_max_s=2.0, vr=vr)
        src.open()
    except Exception as e:          # no openvr package: check_openvr says so
        return [Finding("Trackers", INFO, f"tracker roles not checked ({e})")]
    try:
        rec = np.zeros((), layouts.TRACKER_SAMPLE)
        got = src.system is not None and src.read(rec, time.monotonic_ns())
    finally:
        src.close()
    if not got:
        return [Finding("Trackers", INFO, "tracker roles not checked (SteamVR not available)")]
    trk = trackers_of(rec)
    if not rec["dev_valid"][layouts.HMD] or not trk:
        return [Finding("Trackers", WARN, "tracker roles not checked: the headset or the trackers are not tracked",
                        "put the headset on and switch the trackers on")]
    problems = role_problems(rec["dev_pos"][layouts.HMD], rec["dev_rot"][layouts.HMD], trk, cfg.fusion.floor_y)
    if not problems:
        return [Finding("Trackers", OK, f"roles fit where the trackers are ({', '.join(sorted(trk))})",
                        details=["checked for a user standing upright"])]
    return [Finding("Trackers", WARN, p, "stand upright and run `virtooair doctor` again; if it persists, fix "
                    "the role in source.openvr.trackers") for p in problems]


# ---- USB HID ------------------------------------------------------------------------
def check_hid(cfg: Any, enum=None) -> list[Finding]:
    from .sources.hid_discovery import enumerate_vive
    devs, problem = enumerate_vive(enum)
    if problem:
        return [Finding("USB (HID)", WARN, problem, "install hidapi (pip install hidapi)")]
    if not devs:
        return [Finding("USB (HID)", WARN if registry.of(cfg).runtime == "openvr" else INFO,
                        "no HTC (0bb4) or Valve (28de) HID devices",
                        "plug in the headset's link box and the controllers' Watchman dongles; on Linux "
                        "non-root access needs the udev rules of the steam-devices package")]
    return [Finding("USB (HID)", OK, f"{len(devs)} Vive-family device(s)", details=[d.describe() for d in devs])]


# ---- cameras ------------------------------------------------------------------------
def in_container() -> bool:
    """Docker (/.dockerenv), podman (/run/.containerenv, $container): the fixes differ."""
    return Path("/.dockerenv").exists() or Path("/run/.containerenv").exists() or bool(os.environ.get("container"))


def _group_name(gid: int) -> str:
    try:
        return grp.getgrgid(gid).gr_name
    except KeyError:
        return f"gid {gid}"


def open_problem(path: str | Path) -> tuple[str, str] | None:
    """None when this process can open the video device read-write (as the camera stage
    does); else (what is wrong, what to do) from the error, the node's owner and mode and
    this process's groups (the usual case in a container: not in the device's group)."""
    try:
        fd = os.open(path, os.O_RDWR | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        return explain_open_error(str(path), e)
    os.close(fd)
    return None


def explain_open_error(path: str, e: OSError) -> tuple[str, str]:
    box = in_container()
    if e.errno == errno.ENOENT:
        return "not present", ("pass it into the container: --device " + path if box else "plug it in")
    if e.errno == errno.EBUSY:
        return "busy (another program has it)", "close the other program that uses the camera"
    if e.errno in (errno.ENODEV, errno.ENXIO):
        return "no device behind the node (unplugged?)", "plug it in again" + (
            "; in a container pass it with --device, not a /dev bind mount" if box else "")
    if e.errno == errno.EPERM and box:
        return ("not permitted: the container's device cgroup refuses it",
                f"pass the device itself: docker/podman run --device {path} (a -v /dev mount is not enough)")
    if e.errno not in (errno.EACCES, errno.EPERM):
        return f"cannot be opened: {e.strerror or e}", "check the device (dmesg) and the driver"
    try:
        st = os.stat(path)
    except OSError:
        return "no permission", "add your user to the device's group"
    groups = sorted({os.getegid(), *os.getgroups()})
    mode, gname = stat.filemode(st.st_mode), _group_name(st.st_gid)
    who = f"{path} is {mode} owner uid {st.st_uid} group {gname} ({st.st_gid})"
    me = f"this process is uid {os.geteuid()} in groups {', '.join(f'{_group_name(g)} ({g})' for g in groups)}"
    if st.st_gid not in groups:
        fix = (f"add the device's group to the container: --group-add {st.st_gid} (compose: group_add, "
               f"VIDEO_GID={st.st_gid}); the image's user is in its own 'video' group, which only helps when "
               f"the host's video gid is the same" if box else
               f"sudo usermod -aG {gname} $USER, then log in again")
        return f"permission denied: not in the device's group {gname} ({st.st_gid}); {who}; {me}", fix
    if not st.st_mode & stat.S_IRGRP or not st.st_mode & stat.S_IWGRP:
        return (f"permission denied: in group {gname} but the group may not read and write it; {who}",
                "fix the device's mode (a udev rule, MODE=\"0660\")")
    return (f"permission denied although in group {gname} ({who}; {me}): a security module (AppArmor, "
            "SELinux) refuses it", "check the security module's log (dmesg, journalctl)")


def v4l2_devices(dev_dir: Path = Path("/dev"),
                 sys_dir: Path = Path("/sys/class/video4linux")) -> list[tuple[str, str, tuple[str, str] | None]]:
    """(device path, name, why it cannot be opened or None) for every /dev/video*."""
    out = []
    for p in sorted(dev_dir.glob("video*"), key=lambda x: (len(x.name), x.name)):
        try:
            name = (sys_dir / p.name / "name").read_text().strip()
        except OSError:
            name = "?"
        out.append((str(p), name, open_problem(p)))
    return out


def check_cameras(cfg: Any, dev_dir: Path = Path("/dev"),
                  sys_dir: Path = Path("/sys/class/video4linux")) -> list[Finding]:
    cam = getattr(cfg, "camera", None)
    need = bool(cam is not None and getattr(cam, "enabled", False) and getattr(cam, "source", "v4l2") == "v4l2")
    devs = v4l2_devices(dev_dir, sys_dir)
    configured = configured_cameras(cfg, dev_dir, {p: (n, why) for p, n, why in devs}) \
        if cam is not None and getattr(cam, "enabled", False) else []
    if not devs:
        return [Finding("Cameras (V4L2)", FAIL if need else INFO, "no /dev/video* devices",
                        "plug in a USB webcam (UVC); in a container pass --device /dev/video0 and "
                        "--group-add video" + ("" if need else " (only needed with camera.enabled)"),
                        need)] + configured
    out = [Finding("Cameras (V4L2)", OK, f"{len(devs)} video device(s)",
                   details=[f"{p}: {n}" + ("" if why is None else f" ({why[0]})") for p, n, why in devs])]
    if all(why is not None for _, _, why in devs):
        first = next(why for _, _, why in devs if why is not None)
        out.append(Finding("Cameras (V4L2)", FAIL if need else WARN, "no video device can be opened", first[1], need,
                           [f"{p}: {why[0]}" for p, _, why in devs if why is not None]))
    return out + configured


def configured_cameras(cfg: Any, dev_dir: Path,
                       devs: dict[str, tuple[str, tuple[str, str] | None]]) -> list[Finding]:
    """One line per configured camera (``camera.devices``): its stages and whether its
    device (or video file) is there.  With several cameras one missing is a warning — the
    daemon runs with the others and shows that one reconnecting; all missing fail."""
    from .config import camera_devices
    cam = cfg.camera
    entries = camera_devices(cam)
    found: list[tuple[int, str, tuple[str, str] | None]] = []     # (index, device, (problem, fix))
    for i, d in enumerate(entries):
        if cam.source == "v4l2":
            path = str(dev_dir / f"video{d}") if d.isdigit() else d
            name, why = devs[path] if path in devs else ("", open_problem(path))
            found.append((i, f"{path}" + (f" ({name})" if name else ""), why))
        elif cam.source == "video":
            found.append((i, d, None if Path(d).is_file() else ("no such file", f"fix camera.devices[{i}]")))
        else:
            found.append((i, f"{cam.source}: the session's camera", None))
    missing = sum(1 for _, _, p in found if p)
    out = []
    for i, what, problem in found:
        label = f"camera {i} ({camera_stage(i)} / {legs_stage(i)}): {what}"
        if problem is None:
            out.append(Finding("Cameras", OK, label))
            continue
        all_gone = missing == len(found)
        fix = f"{problem[1]} or fix camera.devices[{i}]" if problem[0] == "not present" else problem[1]
        out.append(Finding("Cameras", FAIL if all_gone else WARN, f"{label}: {problem[0]}",
                           fix + ("" if all_gone else "; the daemon runs with the other cameras and retries this one"),
                           all_gone))
    return out


# ---- models -------------------------------------------------------------------------
def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def check_model(section: str, path: Path, required: bool, what: str, ik: bool = False) -> Finding:
    if not path.is_file():
        return Finding(section, FAIL if required else WARN, f"{what}: {path} is missing",
                       "restore it from git (git checkout -- models/) or rebuild it (make train for the IK)",
                       required)
    digest = _sha256(path)
    try:
        if ik:
            from .upper_body.onnx_model import IKModel
            m = IKModel(path, warmup=1)
            desc = f"{m.variant} variant, {m.input_frame} frame"
        else:
            import onnxruntime as ort
            sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
            desc = f"inputs {[i.name for i in sess.get_inputs()]}"
    except Exception as e:          # onnxruntime / IKModelError: the file is unusable
        return Finding(section, FAIL if required else WARN, f"{what}: {path} cannot be loaded: {e}",
                       "the file is corrupt or from another version: git checkout -- models/, or make train",
                       required, [f"sha256 {digest}"])
    return Finding(section, OK, f"{what}: {path.name} loads ({desc})", details=[f"sha256 {digest}", str(path)])


def check_models(cfg: Any) -> list[Finding]:
    ub = cfg.upper_body
    need_ik = upper_body_runs(cfg)        # live sources: always; ground-truth sources: when the file exists
    out = [check_model("Models", model_path(ub.model), need_ik, "upper-body IK", ik=True)]
    if ub.enabled and not need_ik:
        out[-1].fix = (out[-1].fix + "; until then " if out[-1].fix else "") + \
            "the synthetic source publishes ground truth without the learned upper body"
    cam = getattr(cfg, "camera", None)
    legs = getattr(cfg, "legs", None)
    need_cam = bool(cam is not None and getattr(cam, "enabled", False))
    model_dir = getattr(legs, "model_dir", "") if legs is not None else ""
    cdir = Path(model_dir) if model_dir else models_dir()
    landmarks = f"pose_landmark_{getattr(legs, 'model', 'full')}.onnx"   # legs.model
    for name in ("pose_detection.onnx", landmarks):
        out.append(check_model("Models", cdir / name, need_cam, f"camera pose model ({name})"))
    return out


# ---- ports --------------------------------------------------------------------------
def _port_free(host: str, port: int) -> str | None:
    fam = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(fam, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as e:
            return e.strerror or str(e)
    return None


def check_ports(cfg: Any) -> list[Finding]:
    out = []
    items = [("ZeroMQ publisher", cfg.publish.host, cfg.publish.port, "publish.port / --zmq-port")]
    if cfg.metrics.enabled:
        items.append(("Prometheus metrics", cfg.metrics.host, cfg.metrics.port, "metrics.port / --metrics-port"))
    for what, host, port, key in items:
        err = _port_free(host, port)
        if err is None:
            out.append(Finding("Ports", OK, f"{what} {host}:{port} is free"))
        else:
            out.append(Finding("Ports", FAIL, f"{what} {host}:{port} is not free ({err})",
                               f"a daemon may already run (`virtooair listen` shows it); stop it or set {key}",
                               True))
    return out


# ---- calibration --------------------------------------------------------------------
def check_calibration(cfg: Any) -> list[Finding]:
    path = calib.resolve_path(cfg.calibration.file, cfg.daemon.user)
    live = registry.of(cfg).live
    if not path.exists():
        return [Finding("Calibration", WARN if live else INFO, f"no calibration for user {cfg.daemon.user!r} ({path})",
                        "run `virtooair calibrate` with SteamVR running (or, while the daemon runs, stand in "
                        "a T-pose and hold both triggers for 1 s); until then the default arm span is used")]
    try:
        c = calib.load(path)
    except calib.CalibrationError as e:
        return [Finding("Calibration", FAIL if live else WARN, str(e), "run `virtooair calibrate` again", live)]
    return [Finding("Calibration", OK, f"arm span {c.arm_span:.3f} m, head height {c.head_height:.3f} m",
                    details=[str(path), f"measured {c.measured_at or '?'} ({c.source or '?'})"])]


def check_priority(cfg: Any) -> list[Finding]:
    pr = cfg.priority
    p = priority.plan(pr.chain, pr.realtime_priority, pr.chain_nice)
    if p.kind == "none" and pr.chain != "off":
        return [Finding("Priority", WARN, f"the 90 Hz chain will run at normal priority: {p.why}",
                        "beside a busy game its latency grows: `sudo setcap cap_sys_nice+ep "
                        f"{Path(sys.executable).resolve()}` or raise `ulimit -r` (README 'Beside a busy game')")]
    return [Finding("Priority", OK if p.kind != "none" else INFO, f"90 Hz chain: {p.describe()}", details=[p.why])]


def check_native(cfg: Any) -> list[Finding]:
    """The 90 Hz path's C library (``hot_path.compiled``): built and loadable?"""
    from . import native
    from .native import build
    mode = cfg.hot_path.compiled
    if mode == "off":
        return [Finding("Hot path", INFO, "compiled hot path off (hot_path.compiled = \"off\"): Python reference")]
    try:
        path = build.build()
        native.load("on")
    except (build.BuildError, native.NativeUnavailable, OSError) as e:
        unreadable = build.unreadable_libraries()
        fix = (f"as the library's owner: `chmod 0755 {unreadable[0]}`, or rebuild it (`python -m "
               "virtooair.native.build --force` makes it readable by every user)" if unreadable else
               "install a C compiler: `apt-get install gcc` (make does), then `make native`")
        return [Finding("Hot path", FAIL if mode == "on" else WARN,
                        f"compiled hot path unavailable, the Python reference runs (slower): {e}", fix)]
    return [Finding("Hot path", OK, f"compiled hot path: {path.name}", details=[str(path)])]


def check_legs_provider(cfg: Any, have: list[str] | None = None) -> list[Finding]:
    """``legs.provider``: which onnxruntime execution providers the installed build has and
    which one the pose models will get (``have``: the available ones, for tests)."""
    from .camera_legs.vision import providers as pv
    cam = getattr(cfg, "camera", None)
    requested = getattr(getattr(cfg, "legs", None), "provider", "auto")
    try:
        have = pv.available() if have is None else have
    except ImportError as e:
        return [Finding("Pose model provider", WARN, f"onnxruntime is not installed: {e}")]
    c = pv.choose(requested, have)
    details = [f"available: {', '.join(have)}"] + \
        [f"{k}: {pv.INSTALL_HINT[k]}" for k in pv.INSTALL_HINT if k not in have]
    msg = f"legs.provider = {requested}: the pose models run on {c.provider} ({pv.PROVIDERS[c.provider]})"
    if requested not in ("auto", "cpu") and c.provider == "cpu":
        enabled = bool(cam is not None and getattr(cam, "enabled", False))
        return [Finding("Pose model provider", WARN if enabled else INFO, f"{msg}: {c.note}",
                        pv.INSTALL_HINT[requested], details=details)]
    return [Finding("Pose model provider", OK if c.provider != "cpu" or requested == "cpu" else INFO, msg,
                    details=details)]


def run_all(cfg: Any) -> list[Finding]:
    out: list[Finding] = []
    for check in (check_openvr, check_tracker_roles, check_hid, check_cameras, check_models, check_legs_provider,
                  check_ports, check_calibration, check_priority, check_native):
        try:
            out += check(cfg)
        except Exception as e:      # a broken probe must not hide the other checks
            out.append(Finding(check.__name__.removeprefix("check_"), WARN, f"check failed: {e!r}"))
    return out


def exit_code(findings: list[Finding]) -> int:
    return exit_codes.FAIL if any(f.required and f.status == FAIL for f in findings) else exit_codes.OK
