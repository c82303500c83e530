"""Fixtures for the vision tests: the BlazePose sessions (2 threads, shared) and real
photographs of people, none fetched at test time:

* ``basketball1.png`` / ``basketball2.png`` (committed, ``data/``; OpenCV's sample data
  from the Debian package opencv-doc, Apache-2.0 AND BSD-3-Clause: data/README.md): a man
  standing full-body with a basketball, a second person at the right edge in the second;
* ``bus.jpg`` / ``zidane.jpg`` from the PyPI wheel ultralytics==8.3.0 (AGPL-3.0, so not
  committed): ``make test`` puts them in .cache/test-assets first
  (``models/convert_blazepose.py --test-assets``, sha256-checked), with the three
  landmark .tflite files of the npm package the models are converted from.

A missing photograph or model file fails its tests; none skips."""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
DATA = Path(__file__).resolve().parent / "data"
ASSETS = ROOT / ".cache" / "test-assets"
FETCH = "make test-assets (models/convert_blazepose.py --test-assets .cache/test-assets)"
COMMITTED_SHA256 = {
    "basketball1.png": "ba06f6701f7260998b430c39b6557f775497e6ce7b1a74f0b7ea6af371bf54a6",
    "basketball2.png": "b3047772e0dc6c9d83c26f64894ca1a897f799f855c5574ac24b2ef934c2978e",
}
FETCHED = {"bus.jpg": (1080, 810, 3), "zidane.jpg": (720, 1280, 3)}


def fetched(name: str) -> Path:
    """A file ``make test-assets`` puts in .cache/test-assets; fails the test when it is not there."""
    p = ASSETS / name
    if not p.is_file():
        pytest.fail(f"{p} is missing: run {FETCH}")
    return p


def fetch_bus_photo() -> Path:
    return fetched("bus.jpg")


def _read(path: Path, shape: tuple[int, int, int]) -> np.ndarray:
    import cv2
    img = cv2.imread(str(path))
    assert img is not None and img.shape == shape, (path, None if img is None else img.shape)
    return img


def committed(name: str) -> np.ndarray:
    p = DATA / name
    assert p.is_file(), f"{p} is missing: restore it from git (git checkout -- {p.relative_to(ROOT)})"
    assert hashlib.sha256(p.read_bytes()).hexdigest() == COMMITTED_SHA256[name], f"{p} was changed"
    return _read(p, (480, 640, 3))


@pytest.fixture(scope="session")
def bus_photo() -> np.ndarray:
    return _read(fetched("bus.jpg"), FETCHED["bus.jpg"])


@pytest.fixture(scope="session")
def zidane_photo() -> np.ndarray:
    return _read(fetched("zidane.jpg"), FETCHED["zidane.jpg"])


@pytest.fixture(scope="session")
def basketball_photos() -> list[np.ndarray]:
    return [committed("basketball1.png"), committed("basketball2.png")]


@pytest.fixture(scope="session")
def blazepose():
    from virtooair.camera_legs.vision.blazepose import BlazePose
    return BlazePose(intra_op_threads=2)


@pytest.fixture(scope="session")
def convert():
    """models/convert_blazepose.py as a module (its recipes and pins)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("convert_blazepose", ROOT / "models" / "convert_blazepose.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
