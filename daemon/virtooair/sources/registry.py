"""The tracking sources this build knows, by ``source.kind``.

Import-light (no driver is imported until a source is built), so the config, the
pipeline topology and `doctor` can ask about sources without loading SteamVR bindings
or a session file.  Adding a source = one driver module whose class has
``from_config(cfg)`` + one ``register`` call below.  Everything outside this module
asks the registry about a source's properties instead of comparing kind names.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .base import TrackerSource


class UnknownSource(KeyError):
    """``source.kind`` names no registered source."""

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class SourceKind:
    kind: str
    """The ``source.kind`` value."""
    target: str
    """"module:Class" of the driver; the class has ``from_config(cfg)``."""
    section: str | None
    """Its settings table under ``[source]`` (``source.<section>``), None when it has none."""
    carries_ground_truth: bool
    """Samples carry a full body (synthetic motion, a recording of one): the daemon can
    publish it when the learned upper body is unavailable."""
    runtime: str | None = None
    """The device runtime it needs ("openvr"); `doctor` makes that check required."""
    plays_session: bool = False
    """Plays ``source.replay.file``; the recorded camera frames (camera.source =
    "session") can follow it."""

    @property
    def live(self) -> bool:
        """Reads real devices worn by the user (their calibration matters)."""
        return self.runtime is not None

    def load(self) -> type[TrackerSource]:
        mod, cls = self.target.split(":")
        return getattr(importlib.import_module(mod), cls)

    def build(self, cfg: Any) -> TrackerSource:
        """The source for this configuration."""
        return self.load().from_config(cfg)


_KINDS: dict[str, SourceKind] = {}


def register(entry: SourceKind) -> SourceKind:
    """Add (or replace) a source kind; returns it."""
    _KINDS[entry.kind] = entry
    return entry


def unregister(kind: str) -> None:
    _KINDS.pop(kind, None)


def kinds() -> tuple[str, ...]:
    return tuple(_KINDS)


def get(kind: str) -> SourceKind:
    try:
        return _KINDS[kind]
    except KeyError:
        raise UnknownSource(f"source.kind {kind!r} is not available in this build "
                            f"(one of {', '.join(_KINDS)})") from None


def of(cfg: Any) -> SourceKind:
    """The configured source's entry."""
    return get(cfg.source.kind)


register(SourceKind("synthetic", "virtooair.sources.driver_synthetic:SyntheticSource", "synthetic",
                    carries_ground_truth=True))
register(SourceKind("openvr", "virtooair.sources.driver_openvr:OpenVRSource", "openvr",
                    carries_ground_truth=False, runtime="openvr"))
register(SourceKind("replay", "virtooair.sources.driver_replay:ReplaySource", "replay",
                    carries_ground_truth=True, plays_session=True))
