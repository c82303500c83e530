"""legs.provider: the execution provider of the pose models, its CPU fallback (logged once)
and what `doctor` says.  This machine's onnxruntime is the CPU build, so the GPU paths run
against a stand-in onnxruntime module that lists, or fails, a GPU provider."""
from __future__ import annotations

import logging

import numpy as np
import pytest

from virtooair.camera_legs.vision import providers as pv


@pytest.fixture(autouse=True)
def _fresh_log_once(monkeypatch):
    monkeypatch.setattr(pv, "_logged", set())


def test_choose_maps_names_and_falls_back_to_the_cpu():
    assert pv.choose("auto", ["cpu"]).provider == "cpu"
    assert pv.choose("auto", ["cpu", "coreml", "cuda"]).provider == "cuda"          # AUTO_ORDER, not listing order
    assert pv.choose("auto", ["cpu", "coreml"]).provider == "cpu"                   # CoreML only when asked for
    assert pv.choose("coreml", ["cpu", "coreml"]).provider == "coreml"
    assert pv.choose("cuda", ["cpu", "cuda"]).ort_providers == ["CUDAExecutionProvider", "CPUExecutionProvider"]
    c = pv.choose("directml", ["cpu", "cuda"])
    assert c.provider == "cpu" and "DmlExecutionProvider" in c.note and "onnxruntime-directml" in c.note
    assert pv.choose("cpu", ["cpu", "cuda"]).ort_providers == ["CPUExecutionProvider"]
    with pytest.raises(ValueError, match="unknown legs.provider 'gpu'"):
        pv.choose("gpu", ["cpu"])


class FakeOrt:
    """onnxruntime as a GPU build would look: lists CUDA; ``cuda_fails`` makes a CUDA
    session raise (the build without its CUDA libraries)."""
    def __init__(self, listed: list[str], cuda_fails: bool = False, cuda_dropped: bool = False) -> None:
        self.listed, self.cuda_fails, self.cuda_dropped = listed, cuda_fails, cuda_dropped
        self.made: list[list[str]] = []

    def get_available_providers(self) -> list[str]:
        return self.listed

    def InferenceSession(self, path, sess_options=None, providers=()):  # noqa: N802 - onnxruntime's name
        self.made.append(list(providers))
        if "CUDAExecutionProvider" in providers and self.cuda_fails:
            raise RuntimeError("libcudnn.so.9: cannot open shared object file")
        kept = [p for p in providers if not (self.cuda_dropped and p == "CUDAExecutionProvider")]

        class S:
            def get_providers(self):
                return kept
        return S()


def test_a_gpu_session_that_fails_falls_back_to_the_cpu_logged_once(caplog):
    ort = FakeOrt(["CUDAExecutionProvider", "CPUExecutionProvider"], cuda_fails=True)
    with caplog.at_level(logging.WARNING, logger="virtooair.camera_legs.provider"):
        a = pv.session("det.onnx", None, "cuda", ort)
        b = pv.session("lmk.onnx", None, "cuda", ort)
    assert pv.used(a) == pv.used(b) == "cpu"
    assert ort.made == [["CUDAExecutionProvider", "CPUExecutionProvider"], ["CPUExecutionProvider"]] * 2
    msgs = [r.getMessage() for r in caplog.records]
    assert len(msgs) == 1 and "libcudnn" in msgs[0] and "using the CPU" in msgs[0]


def test_auto_takes_the_gpu_the_build_has_and_says_when_onnxruntime_drops_it(caplog):
    ort = FakeOrt(["CUDAExecutionProvider", "CPUExecutionProvider"])
    assert pv.used(pv.session("m.onnx", None, "auto", ort)) == "cuda"
    assert not caplog.records
    dropping = FakeOrt(["CUDAExecutionProvider", "CPUExecutionProvider"], cuda_dropped=True)
    with caplog.at_level(logging.WARNING, logger="virtooair.camera_legs.provider"):
        for _ in range(3):
            assert pv.used(pv.session("m.onnx", None, "auto", dropping)) == "cpu"
    assert len(caplog.records) == 1 and "could not start CUDAExecutionProvider" in caplog.records[0].getMessage()


def test_auto_without_a_gpu_build_is_silent(caplog):
    with caplog.at_level(logging.WARNING, logger="virtooair.camera_legs.provider"):
        s = pv.session("m.onnx", None, "auto", FakeOrt(["CPUExecutionProvider"]))
    assert pv.used(s) == "cpu" and not caplog.records


def test_blazepose_asked_for_a_provider_this_build_lacks_runs_on_the_cpu(caplog):
    """The real fallback on this machine's onnxruntime (CPU build: no CUDA; DirectML exists
    on Windows builds only, so one of them is always missing here)."""
    from virtooair.camera_legs.vision.blazepose import BlazePose, RotatedRect
    missing = next(p for p in ("cuda", "directml", "coreml") if p not in pv.available())
    with caplog.at_level(logging.WARNING, logger="virtooair.camera_legs.provider"):
        bp = BlazePose(model="lite", provider=missing)
        bp.use_model("full")
    assert bp.provider == "cpu" and pv.used(bp.detector) == "cpu"
    assert len(caplog.records) == 1 and pv.PROVIDERS[missing] in caplog.records[0].getMessage()
    res = bp.landmarks(np.zeros((480, 640, 3), np.uint8), RotatedRect(320, 240, 400, 400))
    assert not res.present and np.all(np.isfinite(res.world))


def test_config_and_doctor():
    from virtooair import config
    from virtooair import diagnostics as dg
    assert config.from_dict({}).legs.provider == "auto"
    cfg = config.from_dict({"camera": {"enabled": True}, "legs": {"provider": "cuda"}})
    with pytest.raises(config.ConfigError, match="legs.provider"):
        config.from_dict({"legs": {"provider": "gpu"}})
    [f] = dg.check_legs_provider(cfg, have=["cpu"])
    assert f.status == dg.WARN and "run on cpu" in f.message and "onnxruntime-gpu" in f.fix
    assert "available: cpu" in f.details
    [f] = dg.check_legs_provider(cfg, have=["cpu", "cuda"])
    assert f.status == dg.OK and "run on cuda" in f.message
    [f] = dg.check_legs_provider(config.from_dict({}), have=["cpu"])
    assert f.status == dg.INFO and "auto" in f.message and "run on cpu" in f.message
    assert any(x.section == "Pose model provider" for x in dg.run_all(config.from_dict({})))
