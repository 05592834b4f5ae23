"""The test tiers (test/tiers.py), on a scratch suite run by pytest in a subprocess: what the
fast tier leaves out and why, what every run says it skipped, and the failure of a run that
skipped ROS tests while rclpy imports."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

RESULT = re.compile(r"^\d+ (passed|failed|skipped|deselected)")  # pytest -q's last line
TEST_DIR = Path(__file__).resolve().parent
SCRATCH = {
    "setup.cfg": "[tool:pytest]\ntestpaths = test\n",
    "test/conftest.py": """
import pytest

@pytest.fixture
def processes():
    yield "node processes"
""",
    "test/test_pure.py": """
import pytest

def test_pure_one():
    assert 1 + 1 == 2

@pytest.mark.parametrize("k", range(3))
def test_pure_many(k):
    assert k >= 0

def test_python_snippet_is_allowed():
    import subprocess, sys
    assert subprocess.run([sys.executable, "-c", "print(42)"], capture_output=True,
                          text=True).stdout == "42\\n"

def test_skipped_for_a_reason_of_its_own():
    pytest.skip("no netns here")
""",
    "test/test_starts.py": """
import subprocess
import pytest

def test_starts_an_executable():
    subprocess.run(["true"], check=True)

def test_uses_the_processes_fixture(processes):
    assert processes

@pytest.mark.process("starts Dask workers")
def test_marked_process():
    pass

@pytest.mark.slow("minutes of plans")
def test_marked_slow():
    pass
""",
    "test/system/test_system.py": "def test_in_the_system_folder():\n    pass\n",
}
ROS_SKIP = """
import pytest
pytest.importorskip("wmr_no_such_msgs")

def test_needs_ros():
    pass
"""


def run_scratch(root: Path, *args, files=None, hide_rclpy=False):
    for name, text in {**SCRATCH, **(files or {})}.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    if hide_rclpy:  # rclpy does not import in this run
        conftest = root / "test" / "conftest.py"
        conftest.write_text("import sys\nsys.modules['rclpy'] = None\n" + conftest.read_text())
    env = dict(os.environ, PYTHONPATH=f"{TEST_DIR}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    command = [sys.executable, "-m", "pytest", "-p", "tiers", "-p", "no:cacheprovider", *args]
    return subprocess.run(command, cwd=root, env=env, capture_output=True, text=True, timeout=120)


def summary(out: str, title: str) -> list[str]:
    """The lines of the terminal summary's section ``title``."""
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if title in line and line.startswith("="))
    ends = [
        i
        for i in range(start + 1, len(lines))
        if lines[i].startswith("=") or RESULT.match(lines[i])
    ]
    end = ends[0] if ends else len(lines)
    return lines[start + 1 : end]


def test_the_fast_tier_leaves_out_processes_system_and_slow_tests_each_with_its_reason(tmp_path):
    run = run_scratch(tmp_path, "--fast", "-rA")
    assert run.returncode == 0, run.stdout + run.stderr
    passed = {line.split("::")[-1] for line in run.stdout.splitlines() if line.startswith("PASSED")}
    assert passed == {"test_pure_one", "test_pure_many[0]", "test_pure_many[1]",
                      "test_pure_many[2]", "test_python_snippet_is_allowed"}  # fmt: skip
    left = "\n".join(summary(run.stdout, "left out by the fast tier"))
    assert (
        "6 tests ran in the fast tier; 5 left out (1 of them skipped as they started a process)"
        in left
    )
    for reason, where in [
        ("test/system/: the nodes as processes", "test/system/test_system.py"),
        ("starts node processes (the processes fixture)", "test/test_starts.py"),
        ("starts Dask workers (process)", "test/test_starts.py"),
        ("minutes of plans (slow)", "test/test_starts.py"),
        ("started a process, and ended there (skipped)", "test/test_starts.py (true)"),
    ]:
        assert reason in left and where in left, (reason, left)
    skipped = summary(run.stdout, "skipped, and why")
    assert skipped == ["   1 test/test_pure.py: no netns here"]


def test_the_full_suite_runs_every_test_and_says_what_it_skipped(tmp_path):
    run = run_scratch(tmp_path, "-q")
    assert run.returncode == 0, run.stdout + run.stderr
    assert "10 passed, 1 skipped" in run.stdout
    assert "left out by the fast tier" not in run.stdout
    assert summary(run.stdout, "skipped, and why") == ["   1 test/test_pure.py: no netns here"]


def test_a_ros_test_skipped_while_rclpy_imports_fails_the_run(tmp_path):
    pytest.importorskip("rclpy")
    run = run_scratch(tmp_path, "-q", files={"test/test_ros.py": ROS_SKIP})
    assert run.returncode == 1, run.stdout + run.stderr
    failed = summary(run.stdout, "FAILED: skipped for lack of ROS, but rclpy imports")
    assert len(failed) == 1 and "test/test_ros.py: could not import 'wmr_no_such_msgs'" in failed[0]


def test_without_rclpy_a_ros_skip_is_said_and_the_run_passes(tmp_path):
    run = run_scratch(tmp_path, "-q", files={"test/test_ros.py": ROS_SKIP}, hide_rclpy=True)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "rclpy does not import: 1 tests or files of ROS skipped" in run.stdout
    assert "test/test_ros.py: could not import 'wmr_no_such_msgs'" in run.stdout


def test_a_tier_marker_without_its_reason_is_a_usage_error(tmp_path):
    files = {"test/test_bad.py": "import pytest\n\n@pytest.mark.slow\ndef test_x():\n    pass\n"}
    run = run_scratch(tmp_path, "-q", files=files)
    assert run.returncode == 4, run.stdout + run.stderr
    assert "test_x: @pytest.mark.slow needs its reason" in run.stdout + run.stderr
