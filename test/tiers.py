"""The test tiers, and what a run left out (a pytest plugin, loaded by test/conftest.py).

- The full suite (``scripts/test.sh``, ``.ci/run``): every test.
- The fast tier (``scripts/test.sh --fast``, ``pytest --fast``): the pure cores and the nodes
  spun in-process. It leaves out, each with its reason: test/system/ (the nodes as processes
  under faults, load and stress), tests that start node processes (the ``processes``
  fixture), tests marked ``process(reason)`` (Dask workers, which no hook sees start) or
  ``slow(reason)`` (in-process, but tens of seconds), and every test at the moment it starts a
  process (an executable, a module, a build, the documented commands: subprocess.Popen from
  the test's thread, which ends the test as skipped in this tier). Starting the interpreter on
  a snippet (``python -c``: the layering's import checks) is allowed.

Every run ends with what it skipped and why, and what the tier left out. A run in which rclpy
imports fails when a test was skipped for lack of ROS (a ROS package that does not import):
ROS present means the ROS tests run.
"""

from __future__ import annotations

import collections
import importlib
import re
import subprocess
import sys
import threading
from pathlib import Path

import pytest

SYSTEM = "test/system/: the nodes as processes under faults, load and stress"
PROCESSES = "starts node processes (the processes fixture)"
STARTS = "the fast tier starts no process; this test starts"
STARTED = "started a process, and ended there (skipped)"
# A skip for lack of ROS: pytest.importorskip of a ROS package
ROS_SKIP = re.compile(
    r"could not import '((?:rclpy|rcl\w*|rosidl\w*|rosbag2\w*|ament\w*|builtin_interfaces"
    r"|rosgraph_msgs|\w+_msgs|\w+_interfaces)(?:\.[\w.]+)?)'"
)


def pytest_addoption(parser):
    parser.addoption(
        "--fast",
        action="store_true",
        help="the fast tier: pure cores and in-process nodes; leaves out test/system/, the "
        "processes fixture's tests and those marked process or slow (test/tiers.py)",
    )


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "process(reason): starts executables, workers or builds: not in the fast tier"
    )
    config.addinivalue_line(
        "markers", "slow(reason): in-process but long (tens of seconds): not in the fast tier"
    )
    config.pluginmanager.register(Tiers(config), "wmr_tiers")


def full_suite_reason(item) -> str | None:
    """Why ``item`` belongs to the full suite only (None: it is in the fast tier)."""
    relative = Path(item.path).resolve().relative_to(item.config.rootpath.resolve())
    if relative.parts[:2] == ("test", "system"):
        return SYSTEM
    if "processes" in getattr(item, "fixturenames", ()):
        return PROCESSES
    for name in ("process", "slow"):
        marker = item.get_closest_marker(name)
        if marker is not None:
            if not marker.args:
                raise pytest.UsageError(f"{item.nodeid}: @pytest.mark.{name} needs its reason")
            return f"{marker.args[0]} ({name})"
    return None


def ros_importable() -> bool:
    try:
        importlib.import_module("rclpy")
    except ImportError:
        return False
    return True


class Tiers:
    """The run's tier, what it left out and what its tests skipped."""

    def __init__(self, config):
        self.fast = config.getoption("fast")
        self.left_out: list[tuple[str, str]] = []  # (reason, nodeid) the tier left out
        self.skipped: list[tuple[str, str]] = []  # (reason, nodeid) the tests skipped
        self.ros_skips: list[tuple[str, str]] = []  # the part of them for lack of ROS
        self.ran = 0
        self.running: list[str] = []  # the test whose setup, call or teardown runs now
        if self.fast:
            self._guard_processes(config)

    def pytest_collection_modifyitems(self, config, items):
        reasons = [(item, full_suite_reason(item)) for item in items]  # every marker checked
        if self.fast:
            left = [item for item, reason in reasons if reason]
            self.left_out += [(reason, item.nodeid) for item, reason in reasons if reason]
            items[:] = [item for item, reason in reasons if not reason]
            config.hook.pytest_deselected(items=left)
        self.ran = len(items)

    def _guard_processes(self, config):
        """In the fast tier, a test that starts a process from its own thread (other than
        ``python -c``) ends there, skipped: it belongs to the full suite."""
        original = subprocess.Popen.__init__
        running = self.running

        def guarded(popen, args, *rest, **kwargs):
            argv = [args] if isinstance(args, (str, bytes)) else list(args)
            snippet = len(argv) > 1 and argv[0] == sys.executable and argv[1] == "-c"
            # the test's own thread only: a library's thread (Dask's `uname -p`) must not
            # see the skip, which would end that thread, not the test
            own = threading.current_thread() is threading.main_thread()
            if running and own and not snippet:
                name = Path(str(argv[0])).name
                if name.startswith("python") and len(argv) > 2 and argv[1] == "-m":
                    name = f"python -m {argv[2]}"
                raise pytest.skip.Exception(f"{STARTS} {name}")
            original(popen, args, *rest, **kwargs)

        subprocess.Popen.__init__ = guarded
        config.add_cleanup(lambda: setattr(subprocess.Popen, "__init__", original))

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(self, item, nextitem):  # noqa: ARG002 - pytest's signature
        self.running.append(item.nodeid)
        try:
            yield
        finally:
            self.running.pop()

    def _record_skip(self, report):
        if not report.skipped or hasattr(report, "wasxfail"):
            return
        longrepr = report.longrepr
        reason = str(longrepr[2] if isinstance(longrepr, tuple) else longrepr)
        reason = reason.removeprefix("Skipped: ")
        if reason.startswith(STARTS):
            started = reason.removeprefix(STARTS).strip()
            self.left_out.append((STARTED, f"{report.nodeid} ({started})"))
            return
        self.skipped.append((reason, report.nodeid))
        if ROS_SKIP.search(reason):
            self.ros_skips.append((reason, report.nodeid))

    def pytest_collectreport(self, report):
        self._record_skip(report)  # a whole file: pytest.importorskip at its top

    def pytest_runtest_logreport(self, report):
        if report.when in ("setup", "call"):
            self._record_skip(report)

    def pytest_sessionfinish(self, session):
        """With rclpy importable, a test skipped for lack of ROS fails the run."""
        if self.ros_skips and ros_importable():
            session.exitstatus = pytest.ExitCode.TESTS_FAILED

    def pytest_terminal_summary(self, terminalreporter):
        write = terminalreporter.write_line
        if self.left_out:
            terminalreporter.section("left out by the fast tier (the full suite runs them)")
            started = sum(reason == STARTED for reason, _ in self.left_out)
            write(
                f"{self.ran - started} tests ran in the fast tier; {len(self.left_out)} left out "
                f"({started} of them skipped as they started a process):"
            )
            for reason, rows in _by_reason(self.left_out):
                write(f"  {reason}:")
                for count, where in rows:
                    write(f"    {count:4d} {where}")
        if self.skipped:
            terminalreporter.section("skipped, and why")
            for reason, rows in _by_reason(self.skipped):
                for count, where in rows:
                    write(f"{count:4d} {where}: {reason}")
        if self.ros_skips and ros_importable():
            terminalreporter.section("FAILED: skipped for lack of ROS, but rclpy imports")
            for reason, rows in _by_reason(self.ros_skips):
                for count, where in rows:
                    write(f"{count:4d} {where}: {reason}", red=True)
        elif self.ros_skips:
            write(
                f"rclpy does not import: {len(self.ros_skips)} tests or files of ROS skipped "
                "(set up with scripts/setup.sh, then source scripts/env.sh)",
                yellow=True,
            )


def _by_reason(entries) -> list[tuple[str, list[tuple[int, str]]]]:
    """[(reason, [(count, file)])], entries of one reason and one file counted together; a
    test that started a process names it ("nodeid (exe)"): its file lists what was started."""
    counts = collections.Counter()
    started = collections.defaultdict(set)
    for reason, nodeid in entries:
        where, _, rest = nodeid.partition("::")
        counts[reason, where] += 1
        if rest.endswith(")") and " (" in rest:
            started[reason, where].add(rest.rsplit(" (", 1)[1][:-1])
    out = collections.defaultdict(list)
    for (reason, where), count in sorted(counts.items()):
        names = sorted(started[reason, where])
        out[reason].append((count, f"{where} ({', '.join(names)})" if names else where))
    return sorted(out.items())
