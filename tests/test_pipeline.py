"""pipeline.py decides the topology once; everything else asks the Topology."""
import shutil

import pytest
from virtooair import config, pipeline
from virtooair import model_files as paths

MODEL = paths.model_path("ik_upper.onnx")


def test_upper_body_runs_rules(tmp_path):
    on = config.from_dict({})
    assert pipeline.upper_body_runs(on) == MODEL.is_file()
    assert not pipeline.upper_body_runs(config.from_dict({"upper_body": {"enabled": False}}))
    missing = {"upper_body": {"model": str(tmp_path / "x.onnx")}}
    assert not pipeline.upper_body_runs(config.from_dict(missing))                       # synthetic: GT instead
    assert pipeline.upper_body_runs(config.from_dict({**missing, "source": {"kind": "openvr"}}))  # live: needs it


def test_minimal_topology(tmp_path):
    cfg = config.from_dict({"upper_body": {"enabled": False}})
    t = pipeline.resolve(cfg)
    assert t.stage_names == ["tracking", "fusion"]
    assert [r.name for r in t.rings] == ["tracker"]
    assert t.stage("fusion").reads == ("tracker",) and t.stage("fusion").writes == ()
    assert not t.runs("upper_body") and t.ring("upper") is None
    assert t.downstream("tracker") == ["fusion"] and t.readers("camera") == []


def test_full_topology_has_the_feedback_ring(tmp_path):
    cfg = config.from_dict({"source": {"kind": "openvr"}, "camera": {"enabled": True},
                            "record": {"file": str(tmp_path / "s.vts")}})
    t = pipeline.resolve(cfg)
    # merged (the default): the upper body is solved inside fusion, which has a warm standby
    assert t.parts.upper_body and t.parts.merged
    assert t.stage_names == ["tracking", "camera", "legs", "fusion", "recorder"]
    assert {r.name for r in t.rings} == {"tracker", "camera", "legs", "fused"}
    assert t.stage("fusion").reads == ("tracker", "legs") and t.stage("fusion").standby
    assert t.downstream("tracker") == ["fusion"]
    assert not any(s.standby for s in t.stages if s.name != "fusion")


def test_split_topology_has_the_upper_ring(tmp_path):
    cfg = config.from_dict({"source": {"kind": "openvr"}, "camera": {"enabled": True},
                            "record": {"file": str(tmp_path / "s.vts")}, "hot_path": {"topology": "split"}})
    t = pipeline.resolve(cfg)
    assert t.stage_names == ["tracking", "upper_body", "camera", "legs", "fusion", "recorder"]
    assert {r.name for r in t.rings} == {"tracker", "upper", "camera", "legs", "fused"}
    assert "fused" in t.stage("fusion").writes and "fused" in t.stage("legs").reads   # fused -> legs
    assert t.stage("fusion").reads == ("upper", "tracker", "legs")
    # one item per tracker sample: the camera-paced legs stage and the observing recorder are not in it
    assert t.downstream("tracker") == ["upper_body", "fusion"]
    assert t.readers("camera") == ["legs"] and t.writers("camera") == ["camera"]
    assert t.stage("recorder").observer and t.stage("recorder").reads == ("tracker", "camera")
    assert t.ring("camera").dtype["pixels"].shape == (cfg.camera.height, cfg.camera.width, 3)


def test_stages_get_the_decision_the_supervisor_made(tmp_path):
    """A model file that appears or vanishes after start-up cannot change the shape the
    supervisor created: stage processes rebuild the topology from its decisions."""
    model = tmp_path / "ik.onnx"
    shutil.copy(MODEL, model) if MODEL.is_file() else model.write_bytes(b"x")
    cfg = config.from_dict({"upper_body": {"model": str(model)}, "camera": {"enabled": True}})
    t = pipeline.resolve(cfg)
    assert t.parts.upper_body
    model.unlink()
    assert not pipeline.resolve(cfg).parts.upper_body
    again = pipeline.Topology.from_json(cfg, t.to_json())
    assert again == t and again.parts.upper_body


def test_standby_can_be_switched_off():
    t = pipeline.resolve(config.from_dict({"hot_path": {"standby": False}}))
    assert not t.stage("fusion").standby
    assert pipeline.Topology.from_json(config.from_dict({}), t.to_json()) == t


def test_unknown_stage_is_a_key_error():
    t = pipeline.resolve(config.from_dict({}))
    with pytest.raises(KeyError, match="nope"):
        t.stage("nope")
