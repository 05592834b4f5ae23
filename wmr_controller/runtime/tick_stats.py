"""Tick jitter, compute-time and latency statistics (pure; the nodes feed them)."""

from __future__ import annotations

import numpy as np


def percentiles_ms(values_s) -> dict:
    """p50, p99 and max [ms] of durations [s], and how many; {} for none."""
    if not len(values_s):
        return {}
    a = np.asarray(values_s) * 1e3
    return {
        "p50_ms": float(np.percentile(a, 50)),
        "p99_ms": float(np.percentile(a, 99)),
        "max_ms": float(a.max()),
        "n": len(a),
    }


# what the lockstep plant logs at its end, then LatencyStats.text() (run_report shows the line)
ROUND_TRIP_LOG = "lockstep: /odom to the command answering it"
# in realtime: each stamped command's age when the plant takes it (its stamp, the instant the
# controller's tick read the clock, to the plant's clock: the actuation latency, one clock)
COMMAND_AGE_LOG = "realtime: a command's stamp to its taking"
PLANT_LATENCY_LOGS = (ROUND_TRIP_LOG, COMMAND_AGE_LOG)


class LatencyStats:
    """Durations between two events of a sample, on one clock [ns] (the lockstep plant: its
    /odom's publication to its taking of the command answering it)."""

    def __init__(self, keep: int = 1_000_000):
        self.keep = keep
        self.values_s: list[float] = []

    def add(self, start_ns: int, end_ns: int) -> None:
        if len(self.values_s) < self.keep:
            self.values_s.append((end_ns - start_ns) / 1e9)

    def summary(self) -> dict:
        return percentiles_ms(self.values_s)

    def text(self) -> str:
        """One line for a log, in us; "" for none."""
        s = self.summary()
        if not s:
            return ""
        return (
            f"p50 {s['p50_ms'] * 1e3:.0f} us, p99 {s['p99_ms'] * 1e3:.0f} us, "
            f"max {s['max_ms'] * 1e3:.0f} us over {s['n']} samples"
        )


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
        jitter = [abs(i - self.period) for i in self.intervals]
        # an overrun is a sample whose computation took longer than the period
        overruns = sum(c > self.period for c in self.compute)
        return {
            "from_ns": self._first_ns,  # the first sample timed (int: exact)
            "samples": self.samples,
            "jitter": percentiles_ms(jitter),
            "compute": percentiles_ms(self.compute),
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
