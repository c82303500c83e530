"""Camera frames of a session file, as a camera source (``camera.source = "session"``).

Used with the tracker replay (``source.kind = "replay"``, same file): the two streams
run in different processes, so this source follows the tracker replay instead of a
clock of its own.  It reads the tracker ring, maps the newest injected sample back to
its recorded time (by ``source_seq``) and emits every recorded frame whose capture time
that position has passed — so camera and tracker keep their recorded interleaving at
any speed.  A frame goes out with ``t_capture_ns`` = the moment it is emitted, like
the tracker samples, so camera -> legs latency is this run's own.

At ``--speed max`` (lossless) it also waits until the stages reading the camera ring
are done with the previous frame, and the tracker replay waits for them in turn
(``stages/timed.py``): every frame is processed, in order, against the same body.
"""
from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from ..session import SessionError, SessionReader, load
from ..session.records import map_to_frame
from ..shm import layouts
from ..shm.ring import Ring, RingError, segment_name
from .camera_base import CameraFrame, CameraSource, CameraState
from .driver_replay import resolve

if TYPE_CHECKING:
    from ..shm.telemetry import Telemetry

WAIT_S = 0.02


class SessionCamera(CameraSource):
    name = "session"

    def __init__(self, path, instance: str, lossless: bool, consumers_done=None) -> None:
        super().__init__()
        self.path = resolve(str(path))
        self.instance = instance
        self.lossless = lossless
        self.consumers_done = consumers_done  # () -> frames the camera-ring readers are done with
        self._tracker: Ring | None = None
        self._reader: SessionReader | None = None
        self._tel: Telemetry | None = None  # attached when a lossless replay waits for consumers
        self._k = 0          # next frame of this lap
        self._emitted = 0    # frames emitted in total (all laps)
        self._last_pos = -1
        self._seen = 0

    @classmethod
    def from_config(cls, cfg, consumers: list[str]) -> SessionCamera:
        """``consumers``: the stages reading the camera ring, which a lossless replay waits for."""
        lossless = cfg.source.replay.speed == 0
        cam = cls(cfg.source.replay.file, cfg.daemon.instance, lossless)
        if lossless and consumers:
            from ..shm.telemetry import Telemetry
            from ..stages.timed import Progress
            cam._tel = Telemetry.attach(segment_name(cfg.daemon.instance, "telemetry"))
            cam.consumers_done = Progress(cam._tel, consumers).done
        return cam

    def open(self) -> bool:
        try:
            s = load(self.path)
        except SessionError as e:
            return self._fail(str(e))
        if not s.camera:
            return self._fail(f"{self.path}: the session has no camera frames")
        if len(s.samples) == 0:
            return self._fail(f"{self.path}: camera replay follows the tracker samples, and there are none")
        self._times = np.array([t for t, _ in s.camera], dtype=np.int64)
        self._offsets = [o for _, o in s.camera]
        t_rec = s.samples["t_sample"].astype(np.int64)
        self._t_of_seq = dict(zip(s.samples["source_seq"].tolist(), t_rec.tolist(), strict=True))
        self._t_end = int(t_rec[-1])
        self._reader = SessionReader(self.path)
        try:
            self._tracker = Ring.attach(segment_name(self.instance, "tracker"), layouts.TRACKER_SAMPLE, timeout_s=5.0)
        except RingError as e:
            return self._fail(str(e))
        st = self.status
        st.state, st.message = CameraState.STREAMING, f"{len(self._times)} recorded frames"
        return True

    def _fail(self, msg: str) -> bool:
        self.status.state, self.status.message = CameraState.FAILED, msg
        return False

    def _position(self) -> int | None:
        """Recorded time of the newest injected tracker sample (None before the first)."""
        assert self._tracker is not None
        res = self._tracker.latest()
        if res is None:
            return None
        if res.seq != self._seen:
            self._seen = res.seq
            t = self._t_of_seq.get(int(res.record["source_seq"]))
            if t is not None:
                if t < self._last_pos:  # the tracker replay looped
                    self._k = 0
                self._last_pos = t
        return self._last_pos if self._last_pos >= 0 else None

    def read(self) -> CameraFrame | None:
        if self._tracker is None or self._reader is None:
            return None
        pos = self._position()
        ready = pos is not None and self._k < len(self._times) and self._times[self._k] <= pos
        if ready and self.lossless and self.consumers_done is not None and self.consumers_done() < self._emitted:
            ready = False  # the previous frame is still being processed
        if not ready:
            if pos is not None and pos >= self._t_end and self._k >= len(self._times):
                self.status.state = CameraState.ENDED
            self._tracker.wait_newer(self._seen, WAIT_S)
            return None
        chunk = self._reader.read_at(self._offsets[self._k])
        self._k += 1
        try:
            if chunk is None:
                raise SessionError("unreadable chunk")
            img, _, _, flags = map_to_frame(chunk.payload())
        except SessionError as e:
            self.status.failures += 1
            self.status.message = f"frame {self._k - 1}: {e}; skipped"
            return None
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        now = time.monotonic_ns()
        self._emitted += 1
        self.status.frames += 1
        self.status.height, self.status.width = img.shape[:2]
        return CameraFrame(image=img, seq=self._emitted - 1, t_capture_ns=now, t_read_ns=now)

    def close(self) -> None:
        if self._tracker is not None:
            self._tracker.close()
            self._tracker = None
        if self._reader is not None:
            self._reader.close()
            self._reader = None
        tel, self._tel = self._tel, None
        if tel is not None:
            self.consumers_done = None
            tel.close()
        if self.status.state is not CameraState.FAILED:
            self.status.state = CameraState.CLOSED
