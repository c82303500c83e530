import numpy as np
import pytest

from virtooair.camera_legs.vision.background import AdaptiveBackground, EmptySceneModel

H, W = 240, 320
BOX = (120, 40, 180, 220)   # the "person"


def _scene(rng, gain=1.0, person=True, chair=False):
    yy, xx = np.mgrid[0:H, 0:W]
    base = np.stack((80 + 60 * np.sin(xx / 17.0), 100 + 50 * np.cos(yy / 11.0), 90 + 0 * xx), axis=-1)
    img = base * gain + rng.normal(0, 3, (H, W, 3))
    if person:
        x0, y0, x1, y1 = BOX
        img[y0:y1, x0:x1] = (30, 30, 200)
    if chair:
        img[150:200, 250:300] = (220, 220, 220)
    return np.clip(img, 0, 255).astype(np.uint8)


def test_empty_scene_mask_box_and_light_change(tmp_path):
    rng = np.random.default_rng(0)
    model = EmptySceneModel.record([_scene(rng, person=False) for _ in range(10)])
    res = model.mask(_scene(rng))
    assert res.box is not None and all(abs(a - b) <= 3 for a, b in zip(res.box, BOX))
    # A 40 % brighter room: the gain correction keeps the box on the person.
    res = model.mask(_scene(rng, gain=1.4), exclude=BOX)
    assert abs(res.gain - 1.4) < 0.05
    assert all(abs(a - b) <= 3 for a, b in zip(res.box, BOX)) and res.area_fraction < 0.2
    # Round trip through the file `virtooair camera background` writes.
    model.save(tmp_path / "bg.npz")
    again = EmptySceneModel.load(tmp_path / "bg.npz")
    assert again.mask(_scene(rng)).box == res.box
    assert model.mask(_scene(rng, person=False)).box is None
    with pytest.raises(ValueError):
        model.mask(np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(ValueError):
        EmptySceneModel.record([_scene(rng)])


def test_adaptive_model_absorbs_moved_object_but_sees_person():
    rng = np.random.default_rng(1)
    bg = AdaptiveBackground(history=50)
    for _ in range(60):
        bg.mask(_scene(rng, person=False, chair=True))
    res = bg.mask(_scene(rng, person=True, chair=True))
    assert res.box is not None and abs(res.box[0] - BOX[0]) <= 3 and abs(res.box[2] - BOX[2]) <= 3
    with pytest.raises(ValueError):
        AdaptiveBackground("nope")
