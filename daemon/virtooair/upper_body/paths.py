"""Where the upper-body model lives (kept import-light: the pipeline topology needs it)."""
from __future__ import annotations

import os
from pathlib import Path


def models_dir() -> Path:
    """$VIRTOOAIR_MODELS, else models/ at the repository root (the ONNX files are committed)."""
    env = os.environ.get("VIRTOOAIR_MODELS")
    return Path(env) if env else Path(__file__).resolve().parents[3] / "models"


def model_path(configured: str) -> Path:
    """``upper_body.model``: absolute or ~ paths as given, bare names in ``models_dir()``."""
    p = Path(configured).expanduser()
    return p if p.is_absolute() or p.parent != Path(".") else models_dir() / p


def stage_enabled(cfg) -> bool:
    """The upper-body stage runs when enabled and, for sources that carry ground truth
    (synthetic, replay), only when its model exists — they publish the ground truth
    without it.  With live hardware (openvr) a missing model is an error the stage reports."""
    ub = cfg.upper_body
    if not ub.enabled:
        return False
    if cfg.source.kind in ("synthetic", "replay"):
        return model_path(ub.model).is_file()
    return True
