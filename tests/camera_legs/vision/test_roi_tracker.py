import numpy as np

from virtooair.camera_legs.vision.blazepose import PoseResult
from virtooair.camera_legs.vision.detector_decode import Detection
from virtooair.camera_legs.vision.roi import RotatedRect, rect_from_alignment
from virtooair.camera_legs.vision.roi_tracker import RoiTracker, TrackState


class FakeModel:
    """People are (centre x, centre y, size) squares; a ROI finds a person when its
    centre lies inside one."""

    def __init__(self, people, detect_ok=True):
        self.people, self.detect_ok, self.calls = people, detect_ok, []

    def detect(self, frame):
        self.calls.append("detect")
        if not self.detect_ok:
            return []
        return [Detection(0.9 - 0.1 * i, np.zeros(4), np.array([[x, y], [x, y - s / 2.5], [x, y], [x, y]]))
                for i, (x, y, s) in enumerate(self.people)]

    def landmarks(self, frame, roi):
        self.calls.append("landmarks")
        hit = [p for p in self.people if abs(roi.cx - p[0]) < p[2] / 2 and abs(roi.cy - p[1]) < p[2] / 2]
        x, y, s = hit[0] if hit else (roi.cx, roi.cy, roi.w)
        return PoseResult(bool(hit), 0.99 if hit else 0.01, roi, np.zeros((33, 3)), np.zeros((33, 3)),
                          np.ones(33), np.ones(33), np.array([[x, y], [x, y - s / 2.5]]))

    roi_from_detection = staticmethod(lambda d: rect_from_alignment(d.keypoints[0], d.keypoints[1]))
    roi_from_landmarks = staticmethod(lambda r: rect_from_alignment(r.aux_px[0], r.aux_px[1]))


FRAME = np.zeros((480, 640, 3), np.uint8)


def test_detect_then_track_then_lose():
    m = FakeModel([(320, 240, 200)])
    t = RoiTracker(m, lost_after=2)
    assert t.step(FRAME).state is TrackState.DETECTED
    m.calls.clear()
    r = t.step(FRAME)
    assert r.state is TrackState.TRACKING and r.source == "tracked" and m.calls == ["landmarks"]
    m.people = []
    assert [t.step(FRAME).state for _ in range(3)] == [TrackState.LOST, TrackState.LOST, TrackState.NO_PERSON]


def test_second_person_does_not_steal_the_track():
    m = FakeModel([(500, 240, 150)])
    t = RoiTracker(m)
    t.step(FRAME)
    m.people = [(100, 240, 150), (500, 240, 150)]     # higher-scored newcomer on the left
    t.roi = None                                       # force re-detection
    r = t.step(FRAME)
    assert r.people == 2 and abs(r.pose.roi.cx - 500) < 1


def test_background_box_fallback_and_insane_roi():
    m = FakeModel([(320, 300, 200)], detect_ok=False)
    t = RoiTracker(m)
    r = t.step(FRAME, prior_box=(240, 200, 400, 400))
    assert r.state is TrackState.DETECTED and r.source == "background"
    t.roi = RotatedRect(320, 300, 1e6, 1e6)            # absurd ROI is not even tried
    m.calls.clear()
    t.step(FRAME)
    assert m.calls[0] == "detect"
