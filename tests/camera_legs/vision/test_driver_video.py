import cv2
import numpy as np

from virtooair.sources.camera_base import CameraState, FrameFlag
from virtooair.sources.driver_video import VideoFileSource


def _video(path, n=5, fps=25.0):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (64, 48))
    assert w.isOpened()
    for i in range(n):
        w.write(np.full((48, 64, 3), 40 * i, np.uint8))
    w.release()
    return path


def test_reads_all_frames_with_file_rate_timestamps_then_ends(tmp_path):
    src = VideoFileSource(_video(tmp_path / "a.avi"))
    assert src.open() and src.status.fps == 25.0 and (src.status.width, src.status.height) == (64, 48)
    frames = []
    while (f := src.read()) is not None:
        frames.append(f)
    assert len(frames) == 5 and src.state is CameraState.ENDED
    dt = np.diff([f.t_capture_ns for f in frames])
    assert np.all(dt == 40_000_000)
    assert abs(int(frames[2].image.mean()) - 80) <= 3


def test_loop_and_failures(tmp_path):
    src = VideoFileSource(_video(tmp_path / "b.avi", n=3), loop=True)
    src.open()
    got = [src.read() for _ in range(7)]
    assert all(f is not None for f in got)
    assert [bool(f.flags & FrameFlag.LOOPED) for f in got] == [False, False, False, True, False, False, True]
    assert [f.seq for f in got] == list(range(7))
    missing = VideoFileSource(tmp_path / "nope.avi")
    assert not missing.open() and missing.state is CameraState.FAILED and missing.read() is None
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"not a video")
    bad = VideoFileSource(junk)
    assert not bad.open() or bad.read() is None
    assert bad.state in (CameraState.FAILED, CameraState.ENDED)


def test_mjpg_file_frames_decode_like_the_ffmpeg_path(tmp_path):
    """An MJPG file is read as compressed frames and decoded by libjpeg-turbo: the same
    pictures as FFmpeg's decode (chroma upsampling and IDCT rounding aside), every frame,
    in order."""
    rng = np.random.default_rng(3)
    frames = [cv2.resize(rng.integers(0, 255, (30, 40, 3), dtype=np.uint8), (640, 480)) for _ in range(5)]
    path = tmp_path / "m.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (640, 480))
    for f in frames:
        w.write(f)
    w.release()
    src = VideoFileSource(path)
    assert src.open()
    ref = cv2.VideoCapture(str(path))
    for i in range(5):
        got = src.read()
        ok, want = ref.read()
        assert got is not None and ok and got.image.shape == want.shape == (480, 640, 3)
        err, ffmpeg_err = (np.abs(a.astype(int) - frames[i]).mean() for a in (got.image, want))
        assert err <= ffmpeg_err < 5.0          # as close to what was written as FFmpeg's decode (closer here)
        assert np.abs(got.image.astype(int) - want).mean() < 4.0
        assert err < np.abs(frames[(i + 1) % 5].astype(int) - frames[i]).mean() / 10      # this frame, not another
    assert src.read() is None and src.state is CameraState.ENDED
