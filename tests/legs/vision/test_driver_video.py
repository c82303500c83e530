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
