"""Shared fixtures. ROS tests get their own rclpy Context on their own DDS domain."""

import collections
import math
import os
import random
import time

import pytest

pytest_plugins = ["tiers"]  # the fast tier, and what a run skipped (test/tiers.py)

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


# A domain is handed out again only QUARANTINE_S after the test that used it ended: a node a
# test killed stays on the graph until its DDS lease (Fast DDS: 20 s) runs out, and one that
# is still exiting still publishes. Suites reusing domains within that time saw a third
# "ct_controller" on a loop of two, and a replay that stalled.
QUARANTINE_S = 25.0
_queue: collections.deque[int] = collections.deque()  # least recently released first
_released: dict[int, float] = {}  # domain -> when the test that had it ended (monotonic)
_in_use: list[int] = []  # handed out during the running test


def fresh_domain_id() -> int:
    """The least recently released domain of the range (shuffled at first), waiting for its
    quarantine to end if needed: a test never meets the nodes of an earlier one."""
    if not _queue and not _released:
        lo, hi = _domain_range()
        _queue.extend(_rng.sample(range(lo, hi + 1), hi - lo + 1))
    if not _queue:  # every domain of the range is held by the running test
        lo, hi = _domain_range()
        raise RuntimeError(
            f"WMR_TEST_DOMAINS={lo}-{hi}: this test holds all {hi - lo + 1} domains at once and "
            "asks for another; give the run a wider range"
        )
    domain = _queue.popleft()
    wait = _released.get(domain, -math.inf) + QUARANTINE_S - time.monotonic()
    if wait > 0:
        time.sleep(wait)
    _in_use.append(domain)
    return domain


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item, nextitem):  # noqa: ARG001 - pytest's hook signature
    """After each test and its fixtures (its processes stopped), its domains go to the back of
    the queue, released now."""
    yield
    now = time.monotonic()
    while _in_use:
        domain = _in_use.pop()
        _released[domain] = now
        _queue.append(domain)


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
