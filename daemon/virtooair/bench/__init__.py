"""`make bench` / `virtooair bench`: benchmarks as tables on the terminal and one JSON file.

Each benchmark module in this package exposes ``run(opts: BenchOptions) -> list[Result]``.
A ``Result`` holds raw samples; the report gives median, p90, p99, max, n, the target
and — where a baseline is measured in the same run — the ratio against it, because this
machine is shared and absolute numbers drift between runs.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MODULES: tuple[str, ...] = ("ring", "pipeline", "idle", "replay", "vision", "camera", "ik", "upper_body", "hot_path",
                            "subscribers", "faults", "lower_body", "contention", "outputs", "view")


@dataclass
class BenchOptions:
    quick: bool = False
    samples: int = 2000
    seconds: float = 10.0


@dataclass
class Result:
    group: str
    name: str
    unit: str  # "us", "ms", "%" ...
    samples: np.ndarray
    target: str = ""
    target_ok: bool | None = None
    baseline: str | None = None  # name of the result in the same group to compare with
    extra: dict = field(default_factory=dict)

    def stats(self) -> dict:
        if "quantiles" in self.extra:  # computed elsewhere (e.g. from a histogram)
            return dict(self.extra["quantiles"])
        s = np.asarray(self.samples, dtype=np.float64)
        if s.size == 0:
            return {"n": 0}
        return {"n": int(s.size), "median": float(np.median(s)), "p90": float(np.percentile(s, 90)),
                "p99": float(np.percentile(s, 99)), "max": float(s.max()), "mean": float(s.mean())}
