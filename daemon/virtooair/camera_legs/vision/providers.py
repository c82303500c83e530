"""Which onnxruntime execution provider runs the pose models (``legs.provider``).

The GPU providers come with separate onnxruntime builds on PyPI (``onnxruntime-gpu`` for
CUDA, ``onnxruntime-directml`` on Windows; the CoreML provider is in the macOS wheels of
``onnxruntime`` itself), installed *instead of* the CPU-only ``onnxruntime`` wheel
(README: "GPU pose models").  What a build has is ``onnxruntime.get_available_providers()``;
a build may list CUDA and still fail to create a CUDA session (no driver, wrong CUDA or
cuDNN libraries), so the session that was really made is checked too.  Every fallback
ends on the CPU provider and is logged once per process, not once per model or frame.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

log = logging.getLogger("virtooair.camera_legs.provider")

PROVIDERS: dict[str, str] = {
    "cpu": "CPUExecutionProvider",
    "cuda": "CUDAExecutionProvider",
    "directml": "DmlExecutionProvider",
    "coreml": "CoreMLExecutionProvider",
}
"""``legs.provider`` values -> onnxruntime provider names."""
AUTO_ORDER = ("cuda", "directml")
"""``auto`` takes the first of these the installed build has, else the CPU: the builds a user
installs on purpose for a GPU.  CoreML comes with every macOS wheel, whether or not the user
wants the pose models off the CPU, and was not tried with these graphs here: asked for only."""
INSTALL_HINT = {
    "cuda": "pip install onnxruntime-gpu (in place of onnxruntime; needs the NVIDIA driver, CUDA 12 and cuDNN 9)",
    "directml": "pip install onnxruntime-directml (Windows, in place of onnxruntime)",
    "coreml": "the macOS onnxruntime wheel has it (pip install onnxruntime on macOS)",
}
_logged: set[str] = set()


def _warn_once(msg: str) -> None:
    if msg not in _logged:
        _logged.add(msg)
        log.warning("%s", msg)


def _onnxruntime(ort: Any) -> Any:
    if ort is None:
        import onnxruntime
        return onnxruntime
    return ort


def available(ort: Any = None) -> list[str]:
    """The ``legs.provider`` names the installed onnxruntime build offers ("cpu" always)."""
    have = set(_onnxruntime(ort).get_available_providers())
    return [k for k, v in PROVIDERS.items() if v in have or k == "cpu"]


@dataclass(frozen=True)
class Choice:
    requested: str
    provider: str           # legs.provider name that will be tried
    note: str               # why, when it is not what was asked for ("" otherwise)

    @property
    def ort_providers(self) -> list[str]:
        """The provider list for an InferenceSession: the chosen one, then the CPU (for
        any node the GPU provider does not implement)."""
        return [PROVIDERS[self.provider]] + ([] if self.provider == "cpu" else [PROVIDERS["cpu"]])


def choose(requested: str, have: list[str] | None = None) -> Choice:
    """The provider ``legs.provider = requested`` gets with these available ones."""
    if requested != "auto" and requested not in PROVIDERS:
        raise ValueError(f"unknown legs.provider {requested!r}: use auto, {', '.join(PROVIDERS)}")
    have = available() if have is None else have
    if requested == "auto":
        gpu = next((p for p in AUTO_ORDER if p in have), None)
        return Choice(requested, gpu or "cpu", "" if gpu else "no GPU provider in this onnxruntime build")
    if requested in have:
        return Choice(requested, requested, "")
    return Choice(requested, "cpu", f"this onnxruntime build has no {PROVIDERS[requested]} "
                                    f"({INSTALL_HINT[requested]})")


def session(path: Any, options: Any, requested: str = "cpu", ort: Any = None) -> Any:
    """An InferenceSession of ``path`` on the provider ``requested`` asks for, falling back
    to the CPU (logged once) when the build lacks it or the session cannot be made on it."""
    ort = _onnxruntime(ort)
    c = choose(requested, available(ort))
    if c.note and requested != "auto":
        _warn_once(f"legs.provider = {requested}: using the CPU: {c.note}")
    if c.provider == "cpu":
        return ort.InferenceSession(str(path), sess_options=options, providers=c.ort_providers)
    try:
        sess = ort.InferenceSession(str(path), sess_options=options, providers=c.ort_providers)
    except Exception as e:          # onnxruntime raises its own types (e.g. missing CUDA libraries)
        _warn_once(f"legs.provider = {requested}: {PROVIDERS[c.provider]} failed ({e}); using the CPU")
        return ort.InferenceSession(str(path), sess_options=options, providers=[PROVIDERS["cpu"]])
    if PROVIDERS[c.provider] not in sess.get_providers():
        # onnxruntime itself dropped it (it logs why): say so once in our log too.
        _warn_once(f"legs.provider = {requested}: onnxruntime could not start {PROVIDERS[c.provider]}; "
                   f"the pose models run on the CPU")
    return sess


def used(sess: Any) -> str:
    """The ``legs.provider`` name a session runs on (its first provider)."""
    first = sess.get_providers()[0]
    return next((k for k, v in PROVIDERS.items() if v == first), first)
