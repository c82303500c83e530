"""The source registry: kind names, their properties, and adding a source by registration."""
import dataclasses
import os
import typing

import numpy as np
import pytest
from virtooair import config, exit_codes, pipeline
from virtooair.shm import layouts
from virtooair.shm.ring import Ring, segment_name
from virtooair.shm.telemetry import Telemetry
from virtooair.sources import registry
from virtooair.sources.base import TimedSource, TrackerSource
from virtooair.stages.base import StageConfigError
from virtooair.stages.tracking import TrackingStage, make_source


def _config_source_kinds() -> set[str]:
    """The values config accepts for source.kind, as declared on the field."""
    hint = typing.get_type_hints(config.SourceConfig, include_extras=True)["kind"]
    limit = next(a for a in typing.get_args(hint)[1:] if isinstance(a, config.OneOf))
    return set(limit.choices())


def test_registry_kinds_are_the_config_choices():
    assert set(registry.kinds()) == _config_source_kinds() == {"synthetic", "openvr", "replay"}
    for kind in registry.kinds():  # each is accepted (replay needs its file)
        cfg = config.from_dict({"source": {"kind": kind, "replay": {"file": "demo"}}})
        assert registry.of(cfg).kind == kind


def test_entries_name_their_class_and_section():
    for kind in registry.kinds():
        entry = registry.get(kind)
        cls = entry.load()
        assert issubclass(cls, TrackerSource) and cls.name == kind
        assert entry.section is None or entry.section in {f.name for f in dataclasses.fields(config.SourceConfig)}
    assert registry.get("openvr").live and not registry.get("openvr").carries_ground_truth
    assert registry.get("synthetic").carries_ground_truth and not registry.get("synthetic").live
    assert registry.get("replay").plays_session


def test_replay_is_a_timed_source_and_synthetic_is_not():
    cfg = config.from_dict({"source": {"kind": "replay", "replay": {"file": "demo"}}})
    assert isinstance(make_source(cfg), TimedSource)
    assert not isinstance(make_source(config.from_dict({})), TimedSource)


def test_unknown_kind_is_a_configuration_error():
    cfg = config.from_dict({})
    cfg.source.kind = "kinect"
    with pytest.raises(StageConfigError, match="kinect.*not available"):
        make_source(cfg)


class FakeSource(TrackerSource):
    """A source added by registration only: N samples, the headset moving along x."""
    name = "fake"
    SAMPLES = 6

    def __init__(self, rate_hz: float) -> None:
        self.rate_hz = rate_hz
        self.n = 0

    @classmethod
    def from_config(cls, cfg) -> "FakeSource":
        return cls(cfg.source.rate_hz)

    def read(self, rec: np.ndarray, now_ns: int) -> bool:
        rec[...] = np.zeros((), layouts.TRACKER_SAMPLE)
        rec["t_sample"], rec["source_seq"] = now_ns, self.n
        rec["dev_valid"][layouts.HMD] = 1
        rec["dev_pos"][layouts.HMD] = (0.01 * self.n, 1.7, 0.0)
        rec["dev_rot"][layouts.HMD] = (0.0, 0.0, 0.0, 1.0)
        self.n += 1
        return True

    @property
    def finished(self) -> bool:
        return self.n >= self.SAMPLES


@pytest.fixture
def fake_kind():
    entry = registry.register(registry.SourceKind("fake", f"{__name__}:FakeSource", None,
                                                  carries_ground_truth=False))
    yield entry
    registry.unregister("fake")


def test_a_registered_source_runs_through_the_tracking_stage(fake_kind):
    # one registry entry is all config needs to accept the new kind
    cfg = config.from_dict({"source": {"kind": "fake", "rate_hz": 500.0},
                            "daemon": {"instance": f"t{os.getpid() % 100000}reg"}})
    topo = pipeline.resolve(cfg)
    assert topo.stage("tracking").writes == ("tracker",)
    assert isinstance(make_source(cfg), FakeSource)
    inst = cfg.daemon.instance
    ring = Ring.create(segment_name(inst, "tracker"), layouts.TRACKER_SAMPLE, 16)
    tel = Telemetry.create(segment_name(inst, "telemetry"), topo.stage_names)
    try:
        stage = TrackingStage(cfg, tel.stage("tracking"), topo)
        assert stage.run() == exit_codes.FINISHED  # a finite source ends the daemon
        stage.close()
        assert ring.write_seq == FakeSource.SAMPLES
        got = [ring.next(i, timeout_s=0).record for i in range(FakeSource.SAMPLES)]
        assert [int(r["source_seq"]) for r in got] == list(range(FakeSource.SAMPLES))
        assert np.allclose([r["dev_pos"][layouts.HMD][0] for r in got], 0.01 * np.arange(FakeSource.SAMPLES))
    finally:
        for seg in (ring, tel):
            seg.unlink()
            seg.close()
