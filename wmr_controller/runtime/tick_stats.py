"""Tick jitter and compute-time statistics (pure; the nodes feed them)."""

from __future__ import annotations

import numpy as np


class TickStats:
    """Per sample: the interval between sample instants on the node's clock vs the period
    (jitter; the wall clock in realtime, robot time on /clock), and compute time (so a slow
    computation shows as compute time and overruns, not as jitter)."""

    def __init__(self, period: float, keep: int = 100_000):
        self.period = period
        self.keep = keep
        self.intervals: list[float] = []
        self.compute: list[float] = []
        self.samples = 0
        self._first_ns = self._last_ns = None  # on the node's clock [ns]

    def add(self, sample_ns: int, compute_seconds: float) -> None:
        """A sample at ``sample_ns`` on the node's clock that computed for ``compute_seconds``."""
        if self._last_ns is None:
            self._first_ns = sample_ns
        elif len(self.intervals) < self.keep:
            self.intervals.append((sample_ns - self._last_ns) / 1e9)
        self._last_ns = sample_ns
        self.samples += 1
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
        # an overrun is a sample whose computation took longer than the period
        overruns = sum(c > self.period for c in self.compute)
        return {
            "from_ns": self._first_ns,  # the first sample timed (int: exact)
            "samples": self.samples,
            "jitter": pct(jitter),
            "compute": pct(self.compute),
            "missed_ticks": self.missed(),
            "overruns": int(overruns),
        }

    def missed(self) -> int:
        """Sample instants skipped: an rcl timer keeps its ticks on the grid of its period and
        skips those it is too late for, so the grid's instants between the first sample and
        the last that none answered. The grid's phase is the median of the samples' (most run
        on time) and a tick is never early (a quarter period of jitter allowed), so a late
        first or last sample, or a late tick followed by one on time, is counted right."""
        if self._first_ns is None:
            return 0
        period_ns = self.period * 1e9
        t = np.cumsum([0.0, *self.intervals]) * 1e9  # the kept instants, from the first
        phase = float(np.median((t + period_ns / 2) % period_ns - period_ns / 2))
        first, last = np.floor(
            (np.array([0, self._last_ns - self._first_ns]) - phase) / period_ns + 0.25
        )
        return max(0, int(last - first) + 1 - self.samples)
