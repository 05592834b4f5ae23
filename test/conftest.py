"""Shared fixtures. ROS tests get their own rclpy Context on their own DDS domain."""

import itertools
import math
import os
import random
import subprocess
import time
import weakref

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


# A domain is handed out again only QUARANTINE_S after a test that started a process (or
# failed) ended: a node a test killed stays on the graph until its DDS lease (Fast DDS: 20 s)
# runs out, one that is still exiting still publishes, and a failed test's in-process nodes
# live on in its traceback. Suites reusing domains within that time saw a third
# "ct_controller" on a loop of two, and a replay that stalled. After an in-process test that
# passed, its participants are deleted with its context: IN_PROCESS_QUARANTINE_S is enough,
# and a narrow WMR_TEST_DOMAINS range does not make every ROS test wait.
QUARANTINE_S = 25.0
IN_PROCESS_QUARANTINE_S = 1.0
_free: list[int] = []  # the range's domains not held by the running test
_ready: dict[int, tuple[float, int]] = {}  # domain -> (when it may be used again, release order)
_in_use: list[int] = []  # handed out during the running test
_started_process = [False]  # the running test started a process (subprocess.Popen)
_releases = itertools.count()


def fresh_domain_id() -> int:
    """The domain of the range that is ready first (shuffled at first; the least recently
    released of those ready alike), waiting for its quarantine to end if needed: a test never
    meets the nodes of an earlier one."""
    if not _free and not _ready:
        lo, hi = _domain_range()
        _free.extend(_rng.sample(range(lo, hi + 1), hi - lo + 1))
        _ready.update((d, (-math.inf, k)) for k, d in enumerate(_free))
    if not _free:  # every domain of the range is held by the running test
        lo, hi = _domain_range()
        raise RuntimeError(
            f"WMR_TEST_DOMAINS={lo}-{hi}: this test holds all {hi - lo + 1} domains at once and "
            "asks for another; give the run a wider range"
        )
    domain = min(_free, key=_ready.__getitem__)
    _free.remove(domain)
    wait = _ready[domain][0] - time.monotonic()
    if wait > 0:
        time.sleep(wait)
    _in_use.append(domain)
    return domain


_popen_init = subprocess.Popen.__init__


def _noting_popen_init(self, *args, **kwargs):
    _started_process[0] = True
    _popen_init(self, *args, **kwargs)


subprocess.Popen.__init__ = _noting_popen_init  # which tests start processes: their quarantine
_FAILED = pytest.StashKey[bool]()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):  # noqa: ARG001 - pytest's hook signature
    report = (yield).get_result()
    if report.failed:
        item.stash[_FAILED] = True


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item):  # noqa: ARG001 - pytest's hook signature
    _started_process[0] = False
    yield


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item, nextitem):  # noqa: ARG001 - pytest's hook signature
    """After each test and its fixtures (its processes stopped), its domains are released: in
    quarantine for QUARANTINE_S if it started a process or failed, else for
    IN_PROCESS_QUARANTINE_S."""
    yield
    quarantine = QUARANTINE_S
    if not _started_process[0] and not item.stash.get(_FAILED, False):
        quarantine = IN_PROCESS_QUARANTINE_S
    now = time.monotonic()
    while _in_use:
        domain = _in_use.pop()
        _ready[domain] = (now + quarantine, next(_releases))
        _free.append(domain)


_nodes_made: "weakref.WeakSet" = weakref.WeakSet()  # every rclpy Node a test built


def _track_nodes(node_class) -> None:
    """Note every Node built from now on, so that a test's context ends with its nodes
    destroyed: a node left to the garbage collector keeps its DDS participant, and the next
    test on that domain a second later met its plant_sim."""
    if getattr(node_class, "_wmr_tracked", False):
        return
    init = node_class.__init__

    def tracking_init(self, *args, **kwargs):
        init(self, *args, **kwargs)
        _nodes_made.add(self)

    node_class.__init__ = tracking_init
    node_class._wmr_tracked = True


@pytest.fixture
def ros_context():
    """An initialised rclpy Context on a fresh domain; after the test, every node built on it
    destroyed and the context shut down."""
    rclpy = pytest.importorskip("rclpy")
    _track_nodes(pytest.importorskip("rclpy.node").Node)
    context = rclpy.context.Context()
    domain_id = fresh_domain_id()
    rclpy.init(context=context, domain_id=domain_id)
    context.test_domain_id = domain_id
    try:
        yield context
    finally:
        for node in [n for n in list(_nodes_made) if n.context is context]:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001, S110 - destroyed already, or its handle gone
                pass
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
