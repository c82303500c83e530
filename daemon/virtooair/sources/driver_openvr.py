"""OpenVR (SteamVR) tracking source through pyopenvr (the ``openvr`` package).

Runs as a *background* application (``VRApplication_Background``: no scene app, no
compositor, SteamVR must already run) and polls ``getDeviceToAbsoluteTrackingPose`` in
the standing universe once per tick of the tracking stage.  Devices map to the sample's
slots by class and role: the headset → 0, controllers → 1/2 by
``getControllerRoleForTrackedDeviceIndex`` (a controller SteamVR has not given a hand
yet takes a free hand slot in device order), generic trackers → 3.. by serial number
from ``source.openvr.trackers`` (unlisted trackers are ignored, logged once).

A pose is valid when OpenVR says so *and* tracking runs normally
(``TrackingResult_Running_OK``); everything else leaves the slot invalid and the
downstream stages hold their last good estimate.  SteamVR missing, not running, or
quitting mid-session (``VREvent_Quit``) never raises: the source disconnects, logs the
reason once, emits empty samples flagged ``DEGRADED | STALE_INPUT`` at 2 Hz so clients
see the state, and retries with exponential backoff (0.5 s doubling to
``retry_max_s``).
"""
from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from .. import calibration as calib
from ..core import quat
from ..fusion.compose import trackers_of
from ..protocol.v1 import Flag
from ..shm import layouts
from ..upper_body.features import default_arm_span
from .base import TrackerSource

log = logging.getLogger("virtooair.source.openvr")

TRIGGER_AXIS_PRESSED = 0.9      # analogue trigger value counted as "pressed"
HEARTBEAT_NS = 500_000_000      # empty sample rate while disconnected
_TRACKED_FLAG = (Flag.HMD_TRACKED, Flag.LEFT_CONTROLLER_TRACKED, Flag.RIGHT_CONTROLLER_TRACKED)


@contextlib.contextmanager
def captured_stderr():
    """The OpenVR client library prints its reasons to the C stderr: collect them instead."""
    lines: list[str] = []
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:
        yield lines
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            try:
                ctypes.CDLL(None).fflush(None)
            except (OSError, AttributeError):
                pass
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines += tmp.read().decode(errors="replace").splitlines()


def pose_dtype(vr: ModuleType) -> np.dtype:
    """numpy view of ``TrackedDevicePose_t`` (same offsets as the ctypes struct)."""
    T = vr.TrackedDevicePose_t
    return np.dtype({
        "names": ["m", "vel", "avel", "result", "valid", "connected"],
        "formats": [("<f4", (3, 4)), ("<f4", (3,)), ("<f4", (3,)), "<u4", "u1", "u1"],
        "offsets": [T.mDeviceToAbsoluteTracking.offset, T.vVelocity.offset, T.vAngularVelocity.offset,
                    T.eTrackingResult.offset, T.bPoseIsValid.offset, T.bDeviceIsConnected.offset],
        "itemsize": ctypes.sizeof(T)})


def parse_tracker_roles(entries: list[str]) -> dict[str, int]:
    """["SERIAL=role", ...] (validated by config) → serial → TRACKER_ROLES index."""
    out = {}
    for e in entries:
        serial, _, role = (x.strip() for x in e.partition("="))
        out[serial] = layouts.TRACKER_ROLES.index(role)
    return out


class OpenVRSource(TrackerSource):
    name = "openvr"

    def __init__(self, rate_hz: float = 90.0, trackers: list[str] | None = None,
                 calibration: calib.Calibration | None = None, calibration_path: Path | None = None,
                 live_calibration: bool = True, user: str = "local", retry_max_s: float = 10.0,
                 vr: ModuleType | None = None, clock=time.monotonic_ns) -> None:
        self.rate_hz = rate_hz
        self.clock = clock                   # injectable for tests (fake SteamVR time)
        self.roles = parse_tracker_roles(trackers or [])
        self.calibration = calibration
        self.calibration_path = calibration_path
        self.calibrator = calib.TriggerCalibrator(user, "openvr") if live_calibration else None
        self.retry_initial_s, self.retry_max_s = 0.5, retry_max_s
        self._vr = vr
        self.system: Any = None
        self.state = "not started"          # for doctor / logs
        self.error: str | None = None
        self._logged: set[str] = set()
        self._retry_s = self.retry_initial_s
        self._next_try = 0
        self._last_heartbeat = 0
        self._seq = 0
        self.slot_index = np.full(layouts.MAX_DEVICES, -1, np.int64)   # slot → OpenVR device index
        self.slot_role = np.zeros(layouts.MAX_DEVICES, np.uint8)
        self.serials: dict[int, str] = {}
        self.classes: dict[int, int] = {}
        self._poses: Any = None              # ctypes array of openvr.TrackedDevicePose_t (set on connect)
        self._np: np.ndarray | None = None   # structured view of _poses
        self._event: Any = None              # openvr.VREvent_t, reused by every poll
        self._rescan = True

    @classmethod
    def from_config(cls, cfg: Any) -> OpenVRSource:
        cal, path = load_user_calibration(cfg)
        return cls(rate_hz=cfg.source.rate_hz, trackers=cfg.source.openvr.trackers, calibration=cal,
                   calibration_path=path, live_calibration=cfg.calibration.live, user=cfg.daemon.user,
                   retry_max_s=cfg.source.openvr.retry_max_s)

    @classmethod
    def session_metadata(cls, cfg: Any) -> dict:
        trackers = cfg.source.openvr.trackers
        return {"devices": {"trackers": list(trackers)}} if trackers else {}

    # ---- connection -----------------------------------------------------------------
    def _once(self, key: str, level: int, msg: str, *args: object) -> None:
        if key not in self._logged:
            self._logged.add(key)
            log.log(level, msg, *args)

    def _module(self) -> ModuleType | None:
        if self._vr is None:
            try:
                import openvr
            except Exception as e:          # missing package, or its native library fails to load
                self.state, self.error = "unavailable", f"the openvr package cannot be imported: {e}"
                self._once("import", logging.ERROR, "%s (pip install openvr)", self.error)
                return None
            self._vr = openvr
        return self._vr

    @property
    def _loaded(self) -> ModuleType:
        """The openvr module, for the methods that run only while connected (after ``_module``)."""
        assert self._vr is not None
        return self._vr

    def open(self) -> None:
        self._connect(self.clock())

    def _connect(self, now_ns: int) -> bool:
        vr = self._module()
        if vr is None:
            self._schedule_retry(now_ns)
            return False
        try:
            # The runtime prints its reason to stderr on every attempt: log it once instead.
            with captured_stderr() as said:
                self.system = vr.init(vr.VRApplication_Background)
        except vr.error_code.OpenVRError as e:
            self.system = None
            self.state = "not running"
            self.error = f"{type(e).__name__}"
            said_text = "; ".join(x.strip() for x in said if x.strip())
            self._once("init:" + self.error, logging.WARNING,
                       "SteamVR not available (%s%s); retrying in the background — start SteamVR "
                       "(and run room setup) to get tracking", self.error,
                       f": {said_text}" if said_text else "")
            self._schedule_retry(now_ns)
            return False
        self.state, self.error = "connected", None
        self._retry_s = self.retry_initial_s
        self._logged = {k for k in self._logged if not k.startswith("init:")}
        n = vr.k_unMaxTrackedDeviceCount
        self._poses = (vr.TrackedDevicePose_t * n)()
        self._np = np.frombuffer(self._poses, dtype=pose_dtype(vr), count=n)
        self._event = vr.VREvent_t()
        self._rescan = True
        log.info("connected to SteamVR")
        return True

    def _schedule_retry(self, now_ns: int) -> None:
        self._next_try = now_ns + int(self._retry_s * 1e9)
        self._retry_s = min(self._retry_s * 2.0, self.retry_max_s)

    def _disconnect(self, why: str, now_ns: int) -> None:
        vr = self._vr
        if self.system is not None and vr is not None:
            try:
                vr.shutdown()
            except Exception:            # shutting down a dead runtime: nothing more to do
                pass
        self.system = None
        self.state, self.error = "disconnected", why
        log.warning("SteamVR connection lost (%s); retrying in the background", why)
        self._retry_s = self.retry_initial_s
        self._schedule_retry(now_ns)

    def close(self) -> None:
        if self.system is not None and self._vr is not None:
            try:
                self._vr.shutdown()
            except Exception:
                pass
        self.system = None

    # ---- device map -----------------------------------------------------------------
    def scan(self) -> None:
        """Assign device indices to slots (after connecting and on device events)."""
        vr, s = self._loaded, self.system
        self.slot_index[:] = -1
        self.slot_role[:] = 0
        self.classes.clear()
        hands: list[int] = []
        free_trackers = list(range(3, layouts.MAX_DEVICES))
        for i in range(vr.k_unMaxTrackedDeviceCount):
            cls = int(s.getTrackedDeviceClass(i))
            if cls == vr.TrackedDeviceClass_Invalid:
                continue
            self.classes[i] = cls
            if i not in self.serials:
                try:
                    self.serials[i] = s.getStringTrackedDeviceProperty(i, vr.Prop_SerialNumber_String)
                except vr.error_code.OpenVRError:
                    self.serials[i] = ""
            if cls == vr.TrackedDeviceClass_HMD and self.slot_index[layouts.HMD] < 0:
                self.slot_index[layouts.HMD] = i
            elif cls == vr.TrackedDeviceClass_Controller:
                role = int(s.getControllerRoleForTrackedDeviceIndex(i))
                slot = {vr.TrackedControllerRole_LeftHand: layouts.LEFT,
                        vr.TrackedControllerRole_RightHand: layouts.RIGHT}.get(role)
                if slot is not None and self.slot_index[slot] < 0:
                    self.slot_index[slot] = i
                else:
                    hands.append(i)
            elif cls == vr.TrackedDeviceClass_GenericTracker:
                serial = self.serials.get(i, "")
                tracker_role = self.roles.get(serial)
                if tracker_role is None:
                    self._once("tracker:" + serial, logging.INFO,
                               "Vive tracker %s has no role; add \"%s=hip\" (or another role) to "
                               "source.openvr.trackers to use it", serial or f"#{i}", serial)
                elif free_trackers:
                    slot = free_trackers.pop(0)
                    self.slot_index[slot] = i
                    self.slot_role[slot] = tracker_role
        for i in hands:                      # controllers without a hand role yet
            for slot in (layouts.LEFT, layouts.RIGHT):
                if self.slot_index[slot] < 0:
                    self.slot_index[slot] = i
                    break
        self._rescan = False
        log.info("devices: %s", ", ".join(f"slot {k}: #{int(i)} {self.serials.get(int(i), '')}"
                                          for k, i in enumerate(self.slot_index) if i >= 0) or "none")

    def _poll_events(self, now_ns: int) -> bool:
        """Handle queued events; False when SteamVR is quitting (we disconnected)."""
        vr, s, ev = self._loaded, self.system, self._event
        while s.pollNextEvent(ev):
            t = int(ev.eventType)
            if t == vr.VREvent_Quit:
                try:
                    s.acknowledgeQuit_Exiting()
                except Exception:
                    pass
                self._disconnect("SteamVR is quitting", now_ns)
                return False
            if t in (vr.VREvent_TrackedDeviceActivated, vr.VREvent_TrackedDeviceDeactivated,
                     vr.VREvent_TrackedDeviceRoleChanged):
                self.serials.pop(int(ev.trackedDeviceIndex), None)
                self._rescan = True
        return True

    # ---- sampling -------------------------------------------------------------------
    def _buttons(self, dev: int) -> int:
        vr = self._loaded
        ok, st = self.system.getControllerState(dev)
        if not ok:
            return 0
        pressed = int(st.ulButtonPressed)
        bits = 0
        if pressed & (1 << vr.k_EButton_SteamVR_Trigger) or st.rAxis[1].x >= TRIGGER_AXIS_PRESSED:
            bits |= layouts.BUTTON_TRIGGER
        if pressed & (1 << vr.k_EButton_Grip):
            bits |= layouts.BUTTON_GRIP
        if pressed & (1 << vr.k_EButton_ApplicationMenu):
            bits |= layouts.BUTTON_MENU
        if pressed & (1 << vr.k_EButton_SteamVR_Touchpad):
            bits |= layouts.BUTTON_TOUCHPAD
        return bits

    def _empty(self, rec: np.ndarray, now_ns: int) -> bool:
        if now_ns - self._last_heartbeat < HEARTBEAT_NS:
            return False
        self._last_heartbeat = now_ns
        rec[...] = np.zeros((), layouts.TRACKER_SAMPLE)
        rec["dev_rot"][:, 3] = 1.0
        self._seq += 1
        rec["t_sample"] = now_ns
        rec["source_seq"] = self._seq
        self._fill_calibration(rec)
        rec["flags"] |= int(Flag.DEGRADED | Flag.STALE_INPUT)
        return True

    def _fill_calibration(self, rec: np.ndarray) -> None:
        c = self.calibration
        if c is not None:
            rec["arm_span"], rec["head_height"] = c.arm_span, c.head_height
            rec["flags"] = int(rec["flags"]) | int(Flag.CALIBRATED)
        else:                               # uncalibrated: the training skeleton's span, not flagged
            rec["arm_span"], rec["head_height"] = default_arm_span(), 0.0

    def read(self, rec: np.ndarray, now_ns: int) -> bool:
        if self.system is None:
            if now_ns >= self._next_try:
                self._connect(now_ns)
            if self.system is None:
                return self._empty(rec, now_ns)
        vr = self._loaded
        try:
            if not self._poll_events(now_ns):
                return self._empty(rec, now_ns)
            if self._rescan:
                self.scan()
            t_sample = self.clock()
            self.system.getDeviceToAbsoluteTrackingPose(vr.TrackingUniverseStanding, 0.0, self._poses)
            buttons = [self._buttons(int(self.slot_index[k])) if self.slot_index[k] >= 0 else 0
                       for k in (layouts.LEFT, layouts.RIGHT)]
        except vr.error_code.OpenVRError as e:
            self._disconnect(f"{type(e).__name__}", now_ns)
            return self._empty(rec, now_ns)
        self.fill(rec, t_sample, buttons)
        return True

    def fill(self, rec: np.ndarray, t_sample: int, buttons: list[int]) -> None:
        """The sample from the pose array just read (vectorised over the mapped slots)."""
        self._seq += 1
        rec["t_sample"] = t_sample
        rec["source_seq"] = self._seq
        rec["has_gt"] = 0
        slots = np.flatnonzero(self.slot_index >= 0)
        rec["dev_valid"][:] = 0
        rec["dev_role"][:] = self.slot_role
        rec["dev_pos"][:] = 0.0
        rec["dev_rot"][:] = (0.0, 0.0, 0.0, 1.0)
        flags = 0
        if slots.size:
            vr, poses = self._loaded, self._np
            assert poses is not None  # slots are mapped only after connecting, which sets _np
            p = poses[self.slot_index[slots]]
            m = p["m"].astype(np.float64)
            ok = ((p["valid"] != 0) & (p["connected"] != 0) & (p["result"] == vr.TrackingResult_Running_OK)
                  & np.all(np.isfinite(m), axis=(1, 2)))
            rec["dev_pos"][slots] = m[:, :, 3]
            rec["dev_rot"][slots] = quat.from_matrix(np.nan_to_num(m[:, :, :3]))
            rec["dev_valid"][slots] = ok
            for k in range(3):
                if rec["dev_valid"][k]:
                    flags |= int(_TRACKED_FLAG[k])
        rec["buttons"][:] = (0, buttons[0], buttons[1])
        rec["flags"] = flags
        self._maybe_calibrate(rec)
        self._fill_calibration(rec)

    def _maybe_calibrate(self, rec: np.ndarray) -> None:
        if self.calibrator is None:
            return
        both = bool(rec["buttons"][1] & rec["buttons"][2] & layouts.BUTTON_TRIGGER)
        v = rec["dev_valid"]
        pos = rec["dev_pos"]
        cal = self.calibrator.feed(int(rec["t_sample"]), both,
                                   pos[layouts.HMD].copy() if v[layouts.HMD] else None,
                                   pos[layouts.LEFT].copy() if v[layouts.LEFT] else None,
                                   pos[layouts.RIGHT].copy() if v[layouts.RIGHT] else None,
                                   hmd_rot=rec["dev_rot"][layouts.HMD].copy() if v[layouts.HMD] else None,
                                   trackers=trackers_of(rec))
        if cal is None:
            if not both and self.calibrator.last_problem:
                log.info("calibration not taken: %s", self.calibrator.last_problem)
                self.calibrator.last_problem = None
            return
        self.calibration = cal
        log.info("calibrated: arm span %.3f m, head height %.3f m", cal.arm_span, cal.head_height)
        for problem in cal.problems:
            log.warning("calibration: %s", problem)
        if self.calibration_path is not None:
            try:
                calib.save(cal, self.calibration_path)
                log.info("calibration saved to %s", self.calibration_path)
            except (OSError, calib.CalibrationError) as e:
                log.error("cannot save the calibration to %s: %s", self.calibration_path, e)


def load_user_calibration(cfg: Any) -> tuple[calib.Calibration | None, Path]:
    """The configured user's calibration (None when there is no file yet).

    A file that exists but is invalid is a configuration problem (the stage exits 2 with
    the file's name and what to do), not something to silently ignore.
    """
    from ..stages.base import StageConfigError
    path = calib.resolve_path(cfg.calibration.file, cfg.daemon.user)
    if not path.exists():
        log.warning("no calibration for user %r (%s): using the default arm span %.2f m; stand in a "
                    "T-pose and hold both triggers for 1 s, or run `virtooair calibrate`",
                    cfg.daemon.user, path, default_arm_span())
        return None, path
    try:
        cal = calib.load(path)
    except calib.CalibrationError as e:
        raise StageConfigError(str(e)) from None
    log.info("calibration %s: arm span %.3f m, head height %.3f m", path, cal.arm_span, cal.head_height)
    return cal, path
