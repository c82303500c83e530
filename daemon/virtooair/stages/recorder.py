"""Recorder stage: writes every tracker sample (and camera frame, when the pipeline has
a camera ring) of the running pipeline to a session file (proto/session_v1.md).

It is one more reader of the rings, so recording costs the other stages nothing.  A
write error (disk full) stops the recording with a clear message while the pipeline
keeps running; ``record.duration_s`` reached ends the file and stops the daemon.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .. import config as config_mod
from .. import exit_codes
from ..session.writer import RecordingError, SessionWriter
from ..sources import registry
from .base import Stage, StageConfigError


def session_metadata(cfg: config_mod.Config) -> dict:
    """Device metadata known from the configuration (serials etc. come with the samples' roles);
    the source adds its own (``TrackerSource.session_metadata``)."""
    devices = {"slots": ["hmd", "left_controller", "right_controller"]}
    own = dict(registry.of(cfg).load().session_metadata(cfg))
    devices.update(own.pop("devices", {}))
    return {"source": cfg.source.kind, "rate_hz": cfg.source.rate_hz, "user": cfg.daemon.user,
            "devices": devices, **own}


_PRIVATE = ("secret", "key", "allow_ips", "password", "token", "auth_file")


def redacted(d: dict) -> dict:
    """The config as stored in a session: key files, secrets and client addresses are
    replaced by "<redacted>" so a session can be shared."""
    out: dict = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out[k] = redacted(v)
        elif any(p in k for p in _PRIVATE) and v:
            out[k] = "<redacted>"
        else:
            out[k] = v
    return out


def write_camera_record(w: SessionWriter, rec: np.ndarray, codec: str, quality: int) -> None:
    """One camera-ring record (layouts.camera_frame) -> a camera chunk."""
    h, wd = int(rec["height"]), int(rec["width"])
    w.write_frame(np.ascontiguousarray(rec["pixels"][:h, :wd]), int(rec["t_capture"]), int(rec["frame_index"]),
                  int(rec["flags"]), codec, quality)


def restart_path(p: Path, n: int) -> Path:
    """Where the recorder writes after its n-th restart: a restarted recorder never
    overwrites what the crashed one wrote (s.vts, s.restart1.vts, ...)."""
    return p if n == 0 else p.with_name(f"{p.stem}.restart{n}{p.suffix or '.vts'}")


class RecorderStage(Stage):
    name = "recorder"

    def _path(self) -> Path:
        return restart_path(Path(self.cfg.record.file).expanduser(), int(self.stats.row["restarts"]))

    def run(self) -> int:
        rc = self.cfg.record
        tracker = self.ring("tracker")
        camera = self.ring("camera") if "camera" in self.spec.reads else None
        try:
            writer = SessionWriter(self._path(), session_metadata(self.cfg), fsync=rc.fsync, overwrite=rc.overwrite)
            writer.write_config(redacted(config_mod.to_dict(self.cfg)))
        except RecordingError as e:
            raise StageConfigError(str(e)) from None
        self.log.info("recording to %s", writer.path)
        w: SessionWriter | None = writer  # None once a write failed: recording stops, the stage runs on
        after_t, after_c = tracker.write_seq, camera.write_seq if camera else 0
        calib: tuple[float, float] | None = None
        t_first: int | None = None
        try:
            while not self.stopping:
                res = tracker.next(after_t, timeout_s=0.05 if camera else 0.1)
                self.stats.heartbeat()
                if res is not None:
                    after_t = res.seq
                    self.stats.inc("frames_in")
                    if res.missed:
                        self.stats.inc("overruns", res.missed)
                    rec = res.record
                    t_first = int(rec["t_sample"]) if t_first is None else t_first
                    if w is not None:
                        w = self._guard(w, self._sample, rec, calib)
                        calib = (float(rec["arm_span"]), float(rec["head_height"]))
                if camera is not None:
                    cres = camera.next(after_c, timeout_s=0)
                    if cres is not None:
                        after_c = cres.seq
                        if cres.missed:
                            self.stats.inc("overruns", cres.missed)
                        if w is not None:
                            w = self._guard(w, write_camera_record, cres.record, rc.camera_codec, rc.jpeg_quality)
                if (rc.duration_s and t_first is not None
                        and time.monotonic_ns() - t_first >= rc.duration_s * 1e9):
                    if w is not None:
                        counts = dict(w.counts)
                        self._guard(w, SessionWriter.close, "duration reached")
                        self.log.info("recorded %d tracker samples, %d camera frames (%d bytes) to %s",
                                      counts["tracker"], counts["camera"], counts["bytes"], w.path)
                    return exit_codes.FINISHED
        finally:
            if w is not None and not w.closed:
                self._guard(w, SessionWriter.close, "stopped")
        return 0

    def _sample(self, w: SessionWriter, rec: np.ndarray, calib: tuple[float, float] | None) -> None:
        now = (float(rec["arm_span"]), float(rec["head_height"]))
        if now != calib:
            w.write_calibration(int(rec["t_sample"]), {"arm_span": now[0], "head_height": now[1]})
        w.write_sample(rec)
        self.stats.inc("frames_out")

    def _guard(self, w: SessionWriter, op: Callable[..., object], *args: Any) -> SessionWriter | None:
        """Run a write, ``op(w, *args)``; on error log it once, count it and stop recording
        (the pipeline runs on)."""
        try:
            op(w, *args)
            return w
        except RecordingError as e:
            self.stats.inc("errors")
            self.log.error("%s", e)
            return None
