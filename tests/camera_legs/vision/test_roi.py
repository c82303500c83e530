import math

import numpy as np

from virtooair.camera_legs.vision.roi import RotatedRect, apply_affine, crop_matrix, iou, rect_from_alignment, rect_from_box


def test_alignment_upright_and_rotated():
    r = rect_from_alignment(np.array([100.0, 200.0]), np.array([100.0, 100.0]))
    assert abs(r.rotation) < 1e-12 and abs(r.w - 2 * 100 * 1.25) < 1e-9 and (r.cx, r.cy) == (100.0, 200.0)
    # Scale point to the right of the centre: the body lies along +x, rotate by +90 deg.
    r = rect_from_alignment(np.array([0.0, 0.0]), np.array([10.0, 0.0]))
    assert abs(r.rotation - math.pi / 2) < 1e-12


def test_crop_matrix_maps_corners_and_centre():
    r = RotatedRect(320.0, 240.0, 200.0, 200.0, 0.3)
    m = crop_matrix(r, 256)
    got = apply_affine(m, r.corners())
    np.testing.assert_allclose(got, [[0, 0], [256, 0], [256, 256], [0, 256]], atol=1e-3)
    np.testing.assert_allclose(apply_affine(m, np.array([[320.0, 240.0]])), [[128, 128]], atol=1e-3)


def test_box_helpers():
    r = rect_from_box(10, 20, 110, 220, scale=1.0)
    assert (r.cx, r.cy, r.w, r.h) == (60.0, 120.0, 200.0, 200.0)
    assert iou((0, 0, 10, 10), (5, 0, 15, 10)) == 50 / 150
    assert iou((0, 0, 1, 1), (2, 2, 3, 3)) == 0.0
    assert not RotatedRect(float("nan"), 0, 10, 10).valid
