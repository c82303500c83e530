"""A stand-in for the ``openvr`` module with pyopenvr's exact API surface.

Constants, ctypes structs (``TrackedDevicePose_t``, ``HmdMatrix34_t`` …) and the error
classes are the real package's; only ``init``/``shutdown`` and the IVRSystem methods
the driver calls are replaced, with pyopenvr's names, signatures and return types
(``getDeviceToAbsoluteTrackingPose`` fills and returns the caller's ctypes array,
``getControllerState`` returns ``(bool, VRControllerState_t)``, init failures raise
``openvr.error_code.InitError_*``).
"""
from __future__ import annotations

import inspect
import types
from dataclasses import dataclass, field

import numpy as np
import openvr

from virtooair.core import quat


@dataclass
class Device:
    cls: int
    serial: str
    role: int = openvr.TrackedControllerRole_Invalid
    pos: tuple = (0.0, 0.0, 0.0)
    rot: tuple = (0.0, 0.0, 0.0, 1.0)
    result: int = openvr.TrackingResult_Running_OK
    valid: bool = True
    connected: bool = True
    pressed: int = 0            # ulButtonPressed bit mask
    trigger: float = 0.0        # rAxis[1].x


@dataclass
class Runtime:
    """What the fake SteamVR has: devices by index, queued events, its availability."""
    devices: dict[int, Device] = field(default_factory=dict)
    events: list[tuple[int, int]] = field(default_factory=list)   # (eventType, trackedDeviceIndex)
    init_error: type | None = None      # e.g. openvr.error_code.InitError_Init_NoServerForBackgroundApp
    inits: int = 0
    shutdowns: int = 0
    acks: int = 0
    pose_calls: list[tuple[int, float]] = field(default_factory=list)


class FakeIVRSystem:
    def __init__(self, rt: Runtime) -> None:
        self.rt = rt

    def getDeviceToAbsoluteTrackingPose(self, origin, predictedSecondsToPhotonsFromNow: float,
                                        trackedDevicePoseArray):
        self.rt.pose_calls.append((origin, predictedSecondsToPhotonsFromNow))
        if trackedDevicePoseArray is None:
            trackedDevicePoseArray = (openvr.TrackedDevicePose_t * openvr.k_unMaxTrackedDeviceCount)()
        for i in range(len(trackedDevicePoseArray)):
            p = trackedDevicePoseArray[i]
            d = self.rt.devices.get(i)
            if d is None:
                p.bPoseIsValid, p.bDeviceIsConnected = 0, 0
                p.eTrackingResult = openvr.TrackingResult_Uninitialized
                continue
            m = np.zeros((3, 4))
            m[:, :3] = quat.to_matrix(np.asarray(d.rot, float))
            m[:, 3] = d.pos
            for r in range(3):
                for c in range(4):
                    p.mDeviceToAbsoluteTracking.m[r][c] = m[r, c]
            p.eTrackingResult = d.result
            p.bPoseIsValid = int(d.valid)
            p.bDeviceIsConnected = int(d.connected)
        return trackedDevicePoseArray

    def getTrackedDeviceClass(self, deviceIndex):
        d = self.rt.devices.get(deviceIndex)
        return openvr.TrackedDeviceClass_Invalid if d is None else d.cls

    def isTrackedDeviceConnected(self, deviceIndex):
        d = self.rt.devices.get(deviceIndex)
        return d is not None and d.connected

    def getControllerRoleForTrackedDeviceIndex(self, deviceIndex):
        d = self.rt.devices.get(deviceIndex)
        return openvr.TrackedControllerRole_Invalid if d is None else d.role

    def getStringTrackedDeviceProperty(self, deviceIndex, prop):
        d = self.rt.devices.get(deviceIndex)
        if d is None:
            raise openvr.error_code.TrackedProp_InvalidDevice(openvr.TrackedProp_InvalidDevice)
        if prop != openvr.Prop_SerialNumber_String:
            raise openvr.error_code.TrackedProp_UnknownProperty(openvr.TrackedProp_UnknownProperty)
        return d.serial

    def getControllerState(self, controllerDeviceIndex):
        st = openvr.VRControllerState_t()
        d = self.rt.devices.get(controllerDeviceIndex)
        if d is None:
            return False, st
        st.ulButtonPressed = d.pressed
        st.rAxis[1].x = d.trigger
        return True, st

    def pollNextEvent(self, event):
        if not self.rt.events:
            return False
        event.eventType, event.trackedDeviceIndex = self.rt.events.pop(0)
        return True

    def acknowledgeQuit_Exiting(self):
        self.rt.acks += 1


def make_module(rt: Runtime) -> types.ModuleType:
    """A module object: the real openvr's names, with init/shutdown going to ``rt``."""
    mod = types.ModuleType("fake_openvr")
    mod.__dict__.update({k: v for k, v in vars(openvr).items() if not k.startswith("__")})

    def init(applicationType, pStartupInfo=None):
        rt.inits += 1
        if rt.init_error is not None:
            raise rt.init_error(0)
        assert applicationType == openvr.VRApplication_Background
        return FakeIVRSystem(rt)

    def shutdown():
        rt.shutdowns += 1

    mod.init, mod.shutdown = init, shutdown
    return mod


def check_signatures() -> list[str]:
    """Names whose parameters differ from pyopenvr's (must be empty)."""
    bad = []
    for name, fn in vars(FakeIVRSystem).items():
        if name.startswith("_") or not callable(fn):
            continue
        real = getattr(openvr.IVRSystem, name)
        if list(inspect.signature(real).parameters) != list(inspect.signature(fn).parameters):
            bad.append(name)
    if list(inspect.signature(openvr.init).parameters) != ["applicationType", "pStartupInfo"]:
        bad.append("init")
    return bad
