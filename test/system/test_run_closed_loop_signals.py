"""scripts/run_closed_loop.sh under the signals a terminal sends: SIGHUP (the terminal closed)
stops the run as Ctrl-C does, and a second Ctrl-C while it stops still leaves a closed bag
and a one-line verdict. Each bag is read by rosbags' own reader, as the recorder left it."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import fresh_domain_id

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "run_closed_loop.sh"
INSTALL = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller"
# exec argv[1:] with SIGINT, SIGHUP (and what Python ignores) at the default, as a terminal runs
# it: a suite run under nohup hands SIGHUP down ignored, and bash cannot trap a signal ignored
# at its start
DEFAULT_SIGNALS_EXEC = (
    "import os, signal as s, sys\n"
    "for n in (s.SIGINT, s.SIGHUP, s.SIGPIPE, s.SIGXFSZ): s.signal(n, s.SIG_DFL)\n"
    "os.execvp(sys.argv[1], sys.argv[1:])"
)

pytestmark = pytest.mark.skipif(
    not (INSTALL / "plant_sim").exists(), reason="no colcon install: run scripts/setup.sh"
)


def start_run(run: Path) -> subprocess.Popen:
    """A recorded realtime run of a minute in a session of its own (its process group is a
    terminal's foreground group), once its plant is under way."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    command = [sys.executable, "-c", DEFAULT_SIGNALS_EXEC, "bash", str(SCRIPT)]
    command += ["--output", str(run), "--clock", "realtime", "--duration", "60"]
    proc = subprocess.Popen(
        command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    log = run / "logs" / "plant_sim.log"
    deadline = time.monotonic() + 90
    while not (log.exists() and "robot time starts" in log.read_text()):
        assert time.monotonic() < deadline and proc.poll() is None, "the run never started"
        time.sleep(0.2)
    time.sleep(2.0)  # samples to record
    return proc


def finished(proc, run: Path) -> tuple[str, str]:
    stdout, stderr = (b.decode() for b in proc.communicate(timeout=120))
    leftovers = subprocess.run(
        ["pgrep", "-f", f"params-file {run}/params.yaml"], capture_output=True, text=True
    ).stdout.split()
    assert not leftovers, f"orphan processes {leftovers}"
    return stdout, stderr


def read_with_rosbags(bag: Path) -> int:
    """Messages rosbags' reader reads from the bag, all of them (its summary's count)."""
    from rosbags.rosbag2 import Reader  # noqa: PLC0415

    with Reader(bag) as reader:
        n = sum(1 for _ in reader.messages())
        assert n == reader.message_count
    return n


@pytest.mark.timeout(240)
@pytest.mark.parametrize("to", ["group", "script"])
def test_sighup_stops_the_run_in_order_with_its_verdict_and_a_closed_bag(tmp_path, to):
    """``group``: a closed terminal hangs up the whole foreground group (the nodes stop by
    themselves too); ``script``: the script alone, which stops the nodes in order."""
    run = tmp_path / "run"
    proc = start_run(run)
    if to == "group":
        os.killpg(proc.pid, signal.SIGHUP)
    else:
        proc.send_signal(signal.SIGHUP)
    stdout, stderr = finished(proc, run)
    assert proc.returncode == 130, stdout + stderr
    assert "run_closed_loop: interrupted; stopping the nodes" in stderr
    assert "run_closed_loop: interrupted: the metrics below cover what ran" in stdout + stderr
    assert "controller: " in stdout and "max|e|" in stdout  # the report of what ran
    assert "repaired" not in stdout + stderr  # the recorder closed its bag itself
    assert (run / "controller_metrics.json").stat().st_size > 0
    assert read_with_rosbags(run / "bag") > 100


@pytest.mark.timeout(240)
def test_a_second_ctrl_c_still_leaves_a_closed_bag_and_a_one_line_verdict(tmp_path):
    run = tmp_path / "run"
    proc = start_run(run)
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.3)  # stopping: the nodes are on their way out, the recorder drains
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = finished(proc, run)
    assert proc.returncode == 130, stdout + stderr
    assert "already stopping" in stderr
    last = stdout.strip().splitlines()[-1]
    assert last.startswith("run_closed_loop: interrupted, report skipped (stopped twice): ")
    assert " recorder=0" in last and last.endswith(f"the bag {run}/bag is closed"), last
    assert read_with_rosbags(run / "bag") > 100
