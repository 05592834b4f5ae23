"""A clone under a path with spaces sets up, builds, runs a closed loop and the tools.

One test (a fresh .venv from the pinned requirements, then a colcon build: a minute or two):
the launchers' shebang cannot name an interpreter whose path has a space, so they start
through /bin/sh (as pip's do); the scripts quote every path.
"""

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import fresh_domain_id

pytestmark = pytest.mark.process("builds a fresh .venv and install/ under a path with spaces")
REPO = Path(__file__).resolve().parents[2]


def copy_repository(target: Path) -> None:
    """The repository's files (tracked and new, not ignored), as a clone would have them."""
    names = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO, capture_output=True, check=True,
    ).stdout.decode().split("\0")  # fmt: skip
    for name in filter(None, names):
        if (REPO / name).is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, target / name)


@pytest.mark.timeout(1200)
def test_setup_closed_loop_and_tools_in_a_path_with_spaces(tmp_path):
    root = tmp_path / "with space" / "wmr controller"
    copy_repository(root)
    keep = ("HOME", "LANG", "LC_ALL", "TMPDIR", "USER")
    env = {k: v for k, v in os.environ.items() if k in keep or k.startswith("PIP_")}
    env.update(PATH="/usr/local/bin:/usr/bin:/bin", ROS_DOMAIN_ID=str(fresh_domain_id()))

    def bash(script: str, timeout=600):
        proc = subprocess.run(
            ["bash", "-c", script], cwd=root, env=env, capture_output=True, text=True,
            timeout=timeout,
        )  # fmt: skip
        assert proc.returncode == 0, f"{script}\n{proc.stdout}\n{proc.stderr}"
        return proc.stdout

    out = bash("bash scripts/setup.sh", timeout=900)
    # a cold set-up says each phase as it starts it; a second run, with nothing to do, one line
    pinned = [line for line in (root / "requirements.txt").read_text().splitlines()
              if line.strip() and not line.lstrip().startswith("#")]  # fmt: skip
    phases = iter(line for line in out.splitlines() if line.startswith("setup: "))
    for phase in (
        "setup: creating .venv (Python 3.11",
        f"setup: installing the pinned requirements ({len(pinned)} packages",
        "setup: building wmr_controller with colcon",
        "setup: compiling bytecode",
        "setup: ready (.venv, install/wmr_controller) in ",
    ):
        assert any(line.startswith(phase) for line in phases), f"no {phase!r} in order:\n{out}"
    again = bash("bash scripts/setup.sh")
    assert again.splitlines() == [again.strip()] and "nothing changed" in again, again
    launcher = root / "install/wmr_controller/lib/wmr_controller/plant_sim"
    assert launcher.read_text().startswith(f"#!/bin/sh\n'''exec' \"{root}/.venv/bin/python\"")

    out = bash(
        'bash scripts/run_closed_loop.sh --scenario pd_digital_case1 --duration 1 '
        '--output "runs/short loop"', timeout=300,
    )  # fmt: skip
    assert "tracking error from the bag" in out
    assert (root / "runs" / "short loop" / "bag" / "metadata.yaml").is_file()

    out = bash(
        "source scripts/env.sh && "
        'experiment paper/pd_digital_case1 --duration 1 --no-plots --output "runs/off line" && '
        f'replay_check "runs/short loop/bag" --domain-id {fresh_domain_id()}'
    )
    assert "same torques" in out and (root / "runs" / "off line" / "metrics.json").is_file()
    # colcon's own environment puts the same executables on PATH
    out = bash("source install/setup.bash && command -v ct_controller && ct_controller --help")
    assert out.splitlines()[0] == str(launcher.with_name("ct_controller"))
