"""Where the shipped ONNX models live (import-light: the pipeline topology and `doctor` ask it)."""
from __future__ import annotations

import os
from pathlib import Path


def models_dir() -> Path:
    """$VIRTOOAIR_MODELS, else models/ at the repository root (the ONNX files are committed)."""
    env = os.environ.get("VIRTOOAIR_MODELS")
    return Path(env) if env else Path(__file__).resolve().parents[2] / "models"


def model_path(configured: str) -> Path:
    """A configured model file (``upper_body.model``, ``lower_body.model``): absolute or ~ paths
    as given, bare names in ``models_dir()``."""
    p = Path(configured).expanduser()
    return p if p.is_absolute() or p.parent != Path(".") else models_dir() / p

