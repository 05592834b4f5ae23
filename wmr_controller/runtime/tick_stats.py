"""Tick jitter and compute-time statistics (pure; the nodes feed them)."""

from __future__ import annotations

import numpy as np


class TickStats:
    """Per tick: wall interval between tick *starts* vs the period (jitter), and compute time
    (so a slow computation shows as compute time and overruns, not as jitter)."""

    def __init__(self, period: float, keep: int = 100_000):
        self.period = period
        self.keep = keep
        self.intervals: list[float] = []
        self.compute: list[float] = []
        self._last_wall = None

    def add(self, wall_start: float, compute_seconds: float) -> None:
        """A tick that began at ``wall_start`` (time.perf_counter()) and computed for
        ``compute_seconds``."""
        if self._last_wall is not None and len(self.intervals) < self.keep:
            self.intervals.append(wall_start - self._last_wall)
        self._last_wall = wall_start
        if len(self.compute) < self.keep:
            self.compute.append(compute_seconds)

    def summary(self) -> dict:
        def pct(values):
            if not values:
                return {}
            a = np.asarray(values) * 1e3
            return {
                "p50_ms": float(np.percentile(a, 50)),
                "p99_ms": float(np.percentile(a, 99)),
                "max_ms": float(a.max()),
                "n": len(values),
            }

        jitter = [abs(i - self.period) for i in self.intervals]
        # rcl timers skip the ticks they are too late for: an interval of k periods is k - 1
        # missed ticks; an overrun is a sample whose computation took longer than the period
        missed = sum(max(0, round(i / self.period) - 1) for i in self.intervals)
        overruns = sum(c > self.period for c in self.compute)
        return {
            "jitter": pct(jitter),
            "compute": pct(self.compute),
            "missed_ticks": int(missed),
            "overruns": int(overruns),
        }
