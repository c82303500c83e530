"""The supervisor of `virtooair replay`: the daemon's own, plus a copy of the telemetry
table taken after the stages stopped (for the report) and a thread-safe stop."""
from __future__ import annotations

import numpy as np

from ..supervisor import Supervisor


class ReportingSupervisor(Supervisor):
    telemetry_rows: np.ndarray | None = None

    def request_stop(self) -> None:
        self._stop = True  # read by the supervisor loop every 50 ms

    def _cleanup(self) -> None:
        if self._tel is not None:
            self.telemetry_rows = self._tel.rows.copy()
        super()._cleanup()
