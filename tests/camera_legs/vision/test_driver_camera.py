"""V4L2 camera driver against a fake with cv2.VideoCapture's exact API: isOpened() ->
bool, grab() -> bool, retrieve()/read() -> (bool, ndarray | None), set() -> bool,
get() -> float (0.0 when unknown), release() -> None."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from virtooair.sources.camera_base import CameraSettings, CameraState, FrameFlag
from virtooair.sources.driver_camera import V4L2Camera, fourcc_to_str


class FakeDevice:
    """One USB webcam: plugged or not, which properties its driver accepts."""

    def __init__(self, supported=None, max_size=(1280, 720)):
        self.plugged = True
        self.supported = supported if supported is not None else {
            cv2.CAP_PROP_FOURCC, cv2.CAP_PROP_FRAME_WIDTH, cv2.CAP_PROP_FRAME_HEIGHT, cv2.CAP_PROP_FPS,
            cv2.CAP_PROP_BUFFERSIZE, cv2.CAP_PROP_AUTO_EXPOSURE, cv2.CAP_PROP_EXPOSURE}
        self.max_size = max_size
        self.opens = []
        self.set_order = []
        self.counter = 0


class FakeVideoCapture:
    def __init__(self, device: FakeDevice, index, api=cv2.CAP_ANY):
        self.dev, self.index, self.api = device, index, api
        self.opened = device.plugged
        self.props = {cv2.CAP_PROP_FRAME_WIDTH: 640.0, cv2.CAP_PROP_FRAME_HEIGHT: 480.0,
                      cv2.CAP_PROP_FPS: 30.0, cv2.CAP_PROP_FOURCC: float(cv2.VideoWriter_fourcc(*"YUYV"))}
        self.grabbed = False
        device.opens.append((index, api))

    def isOpened(self) -> bool:
        return self.opened

    def set(self, prop: int, value: float) -> bool:
        if not self.opened or prop not in self.dev.supported:
            return False
        self.dev.set_order.append(prop)
        if prop == cv2.CAP_PROP_FRAME_WIDTH:
            value = min(value, self.dev.max_size[0])
        if prop == cv2.CAP_PROP_FRAME_HEIGHT:
            value = min(value, self.dev.max_size[1])
        self.props[prop] = float(value)
        return True

    def get(self, prop: int) -> float:
        return float(self.props.get(prop, 0.0)) if self.opened else 0.0

    def grab(self) -> bool:
        self.grabbed = self.opened and self.dev.plugged
        return self.grabbed

    def retrieve(self, image=None, flag=0):
        if not self.grabbed:
            return False, None
        self.grabbed = False
        self.dev.counter += 1
        h, w = int(self.props[cv2.CAP_PROP_FRAME_HEIGHT]), int(self.props[cv2.CAP_PROP_FRAME_WIDTH])
        return True, np.full((h, w, 3), self.dev.counter % 256, np.uint8)

    def read(self, image=None):
        return self.retrieve() if self.grab() else (False, None)

    def release(self) -> None:
        self.opened = False


class Clock:
    def __init__(self):
        self.t = 1_000_000_000

    def __call__(self) -> int:
        self.t += 1_000_000       # 1 ms per call
        return self.t

    def advance(self, s: float) -> None:
        self.t += int(s * 1e9)


def _camera(dev, **kw):
    clock = Clock()
    cam = V4L2Camera(CameraSettings(device=2, **kw), capture_factory=lambda i, api: FakeVideoCapture(dev, i, api),
                     clock=clock)
    return cam, clock


def test_opens_with_v4l2_and_applies_settings_in_order():
    dev = FakeDevice()
    cam, _ = _camera(dev, exposure=150.0)
    assert cam.open() and cam.state is CameraState.STREAMING
    assert dev.opens == [(2, cv2.CAP_V4L2)]
    assert dev.set_order[0] == cv2.CAP_PROP_FOURCC           # before the size
    assert dev.set_order.index(cv2.CAP_PROP_AUTO_EXPOSURE) < dev.set_order.index(cv2.CAP_PROP_EXPOSURE)
    st = cam.status
    assert (st.width, st.height, st.fps, st.fourcc) == (640, 480, 30.0, "MJPG")
    assert "manual_focus" not in st.unsupported and "autofocus" in st.unsupported   # no focus control
    f = cam.read()
    assert f.image.shape == (480, 640, 3) and f.seq == 0 and f.flags & FrameFlag.TIMESTAMP_HOST
    g = cam.read()
    assert g.seq == 1 and g.t_capture_ns > f.t_capture_ns and g.t_read_ns >= g.t_capture_ns


def test_device_delivering_less_is_reported_not_fatal():
    dev = FakeDevice(max_size=(320, 240), supported={cv2.CAP_PROP_FRAME_WIDTH, cv2.CAP_PROP_FRAME_HEIGHT})
    cam, _ = _camera(dev, focus=10.0)
    assert cam.open()
    assert (cam.status.width, cam.status.height) == (320, 240)
    assert {"fourcc MJPG", "fps", "buffer_size", "manual_focus"} <= set(cam.status.unsupported)
    assert cam.read().image.shape == (240, 320, 3)


def test_unplug_replug_reconnects_with_backoff_and_flags():
    dev = FakeDevice()
    cam, clock = _camera(dev, max_consecutive_failures=3, reconnect_initial_s=0.5, reconnect_max_s=2.0)
    cam.open()
    assert cam.read() is not None
    dev.plugged = False
    assert [cam.read() for _ in range(3)] == [None, None, None]
    assert cam.state is CameraState.RECONNECTING and 0.4 < cam.retry_in_s <= 0.5
    assert cam.read() is None and len(dev.opens) == 1         # not yet time to retry
    clock.advance(0.6)
    assert cam.read() is None and len(dev.opens) == 2          # retried, still unplugged
    assert 0.9 < cam.retry_in_s <= 1.0                          # doubled
    for _ in range(4):
        clock.advance(2.1)
        cam.read()
    assert cam.retry_in_s <= 2.0                                # capped
    dev.plugged = True
    clock.advance(2.1)
    f = cam.read()
    assert f is not None and f.flags & FrameFlag.RECONNECTED and f.flags & FrameFlag.DROPPED
    assert cam.status.reconnects == 1 and cam.state is CameraState.STREAMING
    assert not (cam.read().flags & FrameFlag.RECONNECTED)


def test_missing_device_path_and_throwing_driver_do_not_raise(tmp_path):
    cam = V4L2Camera(CameraSettings(device=str(tmp_path / "video9")))
    assert not cam.open() and cam.state is CameraState.RECONNECTING and "not present" in cam.status.message
    assert cam.read() is None

    def boom(*a):
        raise cv2.error("driver exploded")
    cam = V4L2Camera(CameraSettings(device=0), capture_factory=boom)
    assert not cam.open() and cam.read() is None
    cam.close()
    assert cam.state is CameraState.CLOSED and cam.read() is None


def test_settings_validation_and_fourcc_names():
    with pytest.raises(ValueError):
        CameraSettings(fourcc="MJPEG").validate()
    with pytest.raises(ValueError):
        V4L2Camera(CameraSettings(width=0))
    assert fourcc_to_str(cv2.VideoWriter_fourcc(*"MJPG")) == "MJPG" and fourcc_to_str(0.0) == ""


class FakeMjpgCapture(FakeVideoCapture):
    """A driver that hands out the compressed MJPG frame when CAP_PROP_CONVERT_RGB is off,
    as OpenCV's V4L2 backend does (one row of bytes); ``frames`` is what it streams."""

    def __init__(self, device, index, api, frames):
        super().__init__(device, index, api)
        self.frames = frames

    def retrieve(self, image=None, flag=0):
        if not self.grabbed:
            return False, None
        self.grabbed = False
        img = self.frames[self.dev.counter % len(self.frames)]
        self.dev.counter += 1
        if self.props.get(cv2.CAP_PROP_CONVERT_RGB, 1.0) == 0.0 and cv2.CAP_PROP_CONVERT_RGB in self.dev.supported:
            return True, img if img.ndim == 1 else cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 95])[1].reshape(1, -1)
        return True, img if img.ndim == 3 else cv2.imdecode(img, cv2.IMREAD_COLOR)


def _mjpg_camera(dev, frames, **kw):
    return V4L2Camera(CameraSettings(device=2, **kw),
                      capture_factory=lambda i, api: FakeMjpgCapture(dev, i, api, frames), clock=Clock())


def _scene(h=480, w=640):
    rng = np.random.default_rng(1)
    img = cv2.resize(rng.integers(0, 255, (h // 16, w // 16, 3), dtype=np.uint8), (w, h),
                     interpolation=cv2.INTER_LINEAR)
    return img


def test_mjpg_frames_are_decoded_here_from_the_compressed_bytes():
    dev = FakeDevice()
    dev.supported = dev.supported | {cv2.CAP_PROP_CONVERT_RGB}
    scene = _scene()
    cam = _mjpg_camera(dev, [scene])
    assert cam.open()
    assert cv2.CAP_PROP_CONVERT_RGB in dev.set_order and cam._raw
    f = cam.read()
    assert f is not None and f.image.shape == (480, 640, 3) and f.image.dtype == np.uint8
    assert np.abs(f.image.astype(int) - scene).mean() < 2.0                 # JPEG q95 of the same scene
    assert "raw MJPG frames" not in cam.status.unsupported


def test_a_backend_that_keeps_converting_still_gives_bgr_frames():
    dev = FakeDevice()                                                     # CONVERT_RGB not supported
    cam = _mjpg_camera(dev, [_scene()])
    assert cam.open() and not cam._raw and "raw MJPG frames" in cam.status.unsupported
    f = cam.read()
    assert f is not None and f.image.shape == (480, 640, 3)


def test_an_oversized_mjpg_frame_is_decoded_at_a_reduction():
    from virtooair.sources.driver_camera import decode_jpeg, jpeg_size
    big = _scene(960, 1280)
    enc = cv2.imencode(".jpg", big)[1]
    assert jpeg_size(enc) == (1280, 960)
    assert decode_jpeg(enc, (640, 480)).shape == (480, 640, 3)             # 1/2 in the DCT, no resize
    assert decode_jpeg(enc, (320, 240)).shape == (240, 320, 3)             # 1/4
    assert decode_jpeg(enc, (800, 600)).shape == (960, 1280, 3)            # no reduction keeps 800 x 600
    assert decode_jpeg(enc, None).shape == (960, 1280, 3)


def test_corrupt_or_truncated_mjpg_frames_are_dropped_not_raised():
    from virtooair.sources.driver_camera import decode_jpeg, jpeg_size
    good = cv2.imencode(".jpg", _scene())[1].reshape(-1)
    assert decode_jpeg(np.zeros(1000, np.uint8)) is None
    assert decode_jpeg(good[:3]) is None
    assert jpeg_size(b"\xff\xd8\xff") is None and jpeg_size(b"not a jpeg") is None
    dev = FakeDevice()
    dev.supported = dev.supported | {cv2.CAP_PROP_CONVERT_RGB}
    cam = _mjpg_camera(dev, [np.zeros(500, np.uint8), good])               # garbage, then a good frame
    assert cam.open()
    assert cam.read() is None and cam.status.failures == 1
    f = cam.read()
    assert f is not None and f.flags & FrameFlag.DROPPED and f.image.shape == (480, 640, 3)
