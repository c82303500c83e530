import numpy as np

from virtooair.camera_legs.vision import detector_decode as dd


def test_anchor_layout_matches_mediapipe_options():
    a = dd.anchors()
    assert a.shape == (2254, 2)
    np.testing.assert_allclose(a[0], [0.5 / 28, 0.5 / 28])
    np.testing.assert_allclose(a[1], a[0])                      # 2 anchors per cell
    np.testing.assert_allclose(a[2], [1.5 / 28, 0.5 / 28])      # x varies fastest
    np.testing.assert_allclose(a[1568], [0.5 / 14, 0.5 / 14])   # stride-16 layer starts
    np.testing.assert_allclose(a[1960], [0.5 / 7, 0.5 / 7])     # merged stride-32 layers, 6 per cell
    np.testing.assert_allclose(a[1965], [0.5 / 7, 0.5 / 7])
    np.testing.assert_allclose(a[1966], [1.5 / 7, 0.5 / 7])


def _raw(entries):
    boxes = np.zeros((2254, 12), np.float32)
    scores = np.full((2254, 1), -20.0, np.float32)
    for i, (dx, dy, w, h, logit) in entries.items():
        boxes[i, :4] = (dx, dy, w, h)
        boxes[i, 4:] = np.tile([dx, dy + 10], 4)
        scores[i] = logit
    return boxes, scores


def test_decode_box_and_keypoints_relative_to_anchor():
    i = 2000
    boxes, scores = _raw({i: (11.2, -22.4, 44.8, 67.2, 3.0)})
    dets = dd.decode(boxes, scores)
    assert len(dets) == 1
    a = dd.anchors()[i]
    cx, cy = a[0] + 0.05, a[1] - 0.1
    np.testing.assert_allclose(dets[0].box, [cx - 0.1, cy - 0.15, cx + 0.1, cy + 0.15], atol=1e-6)
    np.testing.assert_allclose(dets[0].keypoints[1], [cx, cy + 10 / 224], atol=1e-6)
    assert abs(dets[0].score - 1 / (1 + np.exp(-3.0))) < 1e-6


def test_threshold_clipping_and_empty():
    boxes, scores = _raw({})
    assert dd.decode(boxes, scores) == []
    boxes, scores = _raw({5: (0, 0, 20, 20, 0.1)})       # sigmoid 0.52 > 0.5
    assert len(dd.decode(boxes, scores)) == 1
    boxes, scores = _raw({5: (0, 0, 20, 20, 1e30)})      # clipped to 100, no overflow
    assert dd.decode(boxes, scores)[0].score == 1.0


def test_weighted_nms_merges_overlaps_and_keeps_separate_people():
    # Two anchors in the same cell (identical centres) and one far away.
    boxes, scores = _raw({100: (0, 0, 40, 40, 4.0), 101: (4.48, 0, 40, 40, 2.0), 1500: (0, 0, 40, 40, 1.0)})
    dets = dd.decode(boxes, scores)
    assert len(dets) == 2
    s1, s2 = 1 / (1 + np.exp(-4.0)), 1 / (1 + np.exp(-2.0))
    a = dd.anchors()[100]
    merged_cx = a[0] + (s2 * 0.02) / (s1 + s2)
    assert abs(0.5 * (dets[0].box[0] + dets[0].box[2]) - merged_cx) < 1e-6
    assert abs(dets[0].score - s1) < 1e-6
