"""scripts/env.sh gives a working environment whatever was sourced before it, in each order
(issue 32), and runs/closed_loop/latest links the last run that recorded a bag, which the
README's next command (`replay_check runs/closed_loop/latest/bag`) needs (issue 33)."""

import os
import subprocess
from pathlib import Path

import pytest
import yaml
from conftest import fresh_domain_id

REPO = Path(__file__).resolve().parents[2]
INSTALL = REPO / "install" / "wmr_controller"
pytestmark = pytest.mark.skipif(
    not (INSTALL / "lib/wmr_controller/plant_sim").exists(),
    reason="no colcon install: run scripts/setup.sh",
)
SOURCES = {
    "setup": "source install/setup.bash",
    "venv": "source .venv/bin/activate",
    "env": "source scripts/env.sh",
}
CHECK = r"""
set -u
printf 'python=%s\n' "$(command -v python)"
printf 'recorder=%s\n' "$(command -v recorder)"
printf 'ament=%s\n' "$AMENT_PREFIX_PATH"
printf 'pythonpath=%s\n' "$PYTHONPATH"
python -c 'from wmr_controller.recording import schemas as s
s.build_schema_text("nav_msgs/msg/Odometry"); print("schemas=ok")'
recorder --help >/dev/null && echo help=ok
"""


def bare_env(**extra) -> dict:
    """A new terminal's environment: no venv, no ROS, no PYTHONPATH."""
    keep = ("HOME", "LANG", "LC_ALL", "TMPDIR", "TERM", "USER")
    env = {k: v for k, v in os.environ.items() if k in keep}
    env.update(PATH="/usr/local/bin:/usr/bin:/bin", **extra)
    return env


def in_a_new_terminal(script: str, cwd=REPO, timeout=240, **extra):
    return subprocess.run(
        ["bash", "-c", script], cwd=cwd, env=bare_env(**extra), capture_output=True, text=True,
        timeout=timeout,
    )  # fmt: skip


@pytest.mark.parametrize(
    "order",
    [
        ["env"],
        ["env", "env"],
        ["venv", "env"],
        ["setup", "env"],
        ["setup", "venv", "env", "env"],
        ["env", "setup", "env"],
    ],
    ids="+".join,
)
def test_env_sh_works_whatever_was_sourced_before_it(order):
    result = in_a_new_terminal("; ".join(SOURCES[s] for s in order) + "\n" + CHECK)
    assert result.returncode == 0, result.stdout + result.stderr
    seen = dict(line.split("=", 1) for line in result.stdout.splitlines() if "=" in line)
    assert seen["python"] == str(REPO / ".venv/bin/python")
    assert seen["recorder"] == str(INSTALL / "lib/wmr_controller/recorder")
    ament = seen["ament"].split(":")
    ours = [str(REPO / "install" / "nav2_msgs"), str(INSTALL), str(REPO / ".venv")]
    assert ament[:3] == ours and len(set(ament)) == len(ament)
    site = str(INSTALL / "lib/python3.11/site-packages")
    assert seen["pythonpath"].split(":").count(site) == 1
    assert seen["schemas"] == "ok" and seen["help"] == "ok"


@pytest.mark.timeout(300)
def test_a_run_after_install_setup_bash_records_a_complete_bag(tmp_path):
    """The ROS habit: install/setup.bash first, then env.sh, then the run."""
    run = tmp_path / "run"
    script = (
        f"source install/setup.bash; source scripts/env.sh; "
        f"scripts/run_closed_loop.sh --duration 2 --output '{run}'"
    )
    result = in_a_new_terminal(script, ROS_DOMAIN_ID=str(fresh_domain_id()))
    assert result.returncode == 0, result.stdout + result.stderr
    info = yaml.safe_load((run / "bag" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    assert info["custom_data"]["run_verdict"] == "complete"
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
    }
    assert counts["/odom"] == counts["/tracking_error"] == 101  # every sample of 2 s at 20 ms
    assert "bag verdict: complete" in result.stdout


def scratch_root(tmp_path: Path) -> Path:
    """A tree laid out as the repository, for scripts that write under their own root (runs/):
    its scripts copied, the build, the venv and config/ linked."""
    root = tmp_path / "wmr"
    (root / "scripts").mkdir(parents=True)
    for name in ("run_closed_loop.sh", "env.sh"):
        (root / "scripts" / name).write_text((REPO / "scripts" / name).read_text())
    for name in ("install", ".venv", "config"):
        (root / name).symlink_to(REPO / name)
    return root


@pytest.mark.timeout(300)
def test_latest_links_the_last_run_that_recorded_a_bag(tmp_path):
    root = scratch_root(tmp_path)
    domain = str(fresh_domain_id())
    latest = root / "runs" / "closed_loop" / "latest"
    run = "bash scripts/run_closed_loop.sh --duration 1"
    first = in_a_new_terminal(run, cwd=root, ROS_DOMAIN_ID=domain)
    assert first.returncode == 0, first.stdout + first.stderr
    recorded = latest.resolve()
    assert (recorded / "bag" / "metadata.yaml").is_file()
    second = in_a_new_terminal(f"{run} --no-record", cwd=root, ROS_DOMAIN_ID=domain)
    assert second.returncode == 0, second.stdout + second.stderr
    runs = sorted(p for p in latest.parent.iterdir() if not p.is_symlink())
    assert len(runs) == 2 and latest.resolve() == recorded != runs[-1]
    replay = in_a_new_terminal(
        "source scripts/env.sh; replay_check runs/closed_loop/latest/bag", cwd=root,
        ROS_DOMAIN_ID=domain,
    )  # fmt: skip
    assert replay.returncode == 0, replay.stdout + replay.stderr
    assert replay.stdout.startswith(f"replaying {recorded / 'bag'}\n")
    assert "lockstep recording: 51 samples answered; replayed 51" in replay.stdout
