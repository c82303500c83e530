"""Fixtures for the vision tests: the BlazePose sessions (2 threads, shared) and a real
full-body photograph fetched at test time from a registry package (not committed):
``ultralytics/assets/bus.jpg`` inside the PyPI wheel ultralytics==8.3.0 (four people
standing in front of a bus, 810 x 1080)."""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
ASSETS = ROOT / ".cache" / "test-assets"
WHEEL_SPEC = "ultralytics==8.3.0"
MEMBER = "ultralytics/assets/bus.jpg"


def fetch_bus_photo() -> Path | None:
    out = ASSETS / "bus.jpg"
    if out.is_file():
        return out
    ASSETS.mkdir(parents=True, exist_ok=True)
    wheels = sorted(ASSETS.glob("ultralytics-8.3.0-*.whl"))
    if not wheels:
        try:
            subprocess.run([sys.executable, "-m", "pip", "download", "-q", "--no-deps", WHEEL_SPEC,
                            "-d", str(ASSETS)], check=True, timeout=120, capture_output=True)
        except (subprocess.SubprocessError, OSError):
            return None
        wheels = sorted(ASSETS.glob("ultralytics-8.3.0-*.whl"))
    if not wheels:
        return None
    with zipfile.ZipFile(wheels[0]) as z:
        out.write_bytes(z.read(MEMBER))
    return out


@pytest.fixture(scope="session")
def bus_photo() -> np.ndarray:
    import cv2
    p = fetch_bus_photo()
    if p is None:
        pytest.skip(f"could not fetch {MEMBER} from the PyPI wheel {WHEEL_SPEC} (no registry access)")
    img = cv2.imread(str(p))
    assert img is not None and img.shape == (1080, 810, 3)
    return img


@pytest.fixture(scope="session")
def blazepose():
    from virtooair.legs.vision.blazepose import BlazePose
    return BlazePose(intra_op_threads=2)
