"""Shared fixtures. ROS tests get their own rclpy Context on their own DDS domain."""

import os
import random

import pytest

try:  # property-based tests: the same examples every run (a suite that cannot flake), printed
    # on failure; WMR_HYPOTHESIS=explore draws new ones each run (to look for bugs, not in CI)
    from hypothesis import settings

    settings.register_profile("repeatable", derandomize=True, print_blob=True)
    settings.register_profile("explore", print_blob=True)
    settings.load_profile(os.environ.get("WMR_HYPOTHESIS", "repeatable"))
except ImportError:
    pass

# Keep DDS traffic of concurrent test runs apart: one random domain per test, never 0.
# WMR_TEST_DOMAINS="lo-hi" confines a run to domains lo..hi (inclusive), so that suites run
# side by side on one machine (CI and a developer's run, say) never share a domain.
_rng = random.Random(os.getpid())


def _domain_range() -> tuple[int, int]:
    text = os.environ.get("WMR_TEST_DOMAINS", "1-200")
    try:
        lo, hi = (int(v) for v in text.split("-"))
    except ValueError:
        raise RuntimeError(f"WMR_TEST_DOMAINS: expected 'lo-hi', got {text!r}") from None
    if not 1 <= lo <= hi <= 232:  # Fast DDS ports overflow above domain 232
        raise RuntimeError(f"WMR_TEST_DOMAINS: need 1 <= lo <= hi <= 232, got {text!r}")
    return lo, hi


_cycle: list[int] = []


def fresh_domain_id() -> int:
    """The next domain of a shuffled cycle through the range: a test never gets the domain of
    the tests just before it, whose processes may still be winding down."""
    if not _cycle:
        lo, hi = _domain_range()
        _cycle.extend(_rng.sample(range(lo, hi + 1), hi - lo + 1))
    return _cycle.pop()


@pytest.fixture
def ros_context():
    """An initialised rclpy Context on a fresh domain, shut down after the test."""
    rclpy = pytest.importorskip("rclpy")
    context = rclpy.context.Context()
    domain_id = fresh_domain_id()
    rclpy.init(context=context, domain_id=domain_id)
    context.test_domain_id = domain_id
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


@pytest.fixture
def processes(ros_context, tmp_path):
    """Node processes on the test's domain, all stopped at the end (process_harness.py)."""
    from process_harness import Processes, domain_env  # noqa: PLC0415 - needs rclpy

    procs = Processes(tmp_path, domain_env(ros_context.test_domain_id))
    try:
        yield procs
    finally:
        procs.stop_all()
