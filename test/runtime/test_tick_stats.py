"""The latency figures the lockstep plant logs (runtime/tick_stats.py)."""

import pytest

from wmr_controller.runtime.tick_stats import LatencyStats, percentiles_ms


def test_percentiles_interpolate_between_the_order_statistics():
    # 1..100 us: the p-th percentile of n sorted values is at rank p/100 (n - 1), linearly
    # interpolated: p50 = (50 + 51) / 2 us, p99 = 99 + 0.01 us
    stats = percentiles_ms([k * 1e-6 for k in range(100, 0, -1)])
    assert stats["n"] == 100
    assert stats["p50_ms"] == pytest.approx(50.5e-3)
    assert stats["p99_ms"] == pytest.approx(99.01e-3)
    assert stats["max_ms"] == pytest.approx(100e-3)
    assert percentiles_ms([]) == {}


def test_latency_is_end_minus_start_and_keeps_at_most_keep():
    latency = LatencyStats(keep=3)
    assert latency.text() == ""
    for start_ns, end_ns in [(1_000, 201_000), (5_000, 105_000), (0, 300_000), (0, 10**9)]:
        latency.add(start_ns, end_ns)
    assert latency.values_s == pytest.approx([200e-6, 100e-6, 300e-6])  # the 4th not kept
    assert latency.text() == "p50 200 us, p99 298 us, max 300 us over 3 samples"
