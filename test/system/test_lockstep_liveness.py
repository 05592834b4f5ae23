"""A lockstep run through scripts/run_closed_loop.sh whose participant dies (SIGKILL) or stalls
(SIGSTOP) ends within a bounded wall time, non-zero, with one line naming who is missing and
the robot time, and a bag that independent readers open.

The bound: the plant gives up on a missing answer after lockstep.timeout (3 s); participants
give up on a silent plant after lockstep.silence_timeout (6 s); stopping the nodes takes at
most 5 s more. So every case ends within 6 + 5 s of the fault, plus the time a loaded machine
adds (STOP_SLACK); it is measured, not assumed, in the printed figures.
"""

import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")

from conftest import fresh_domain_id  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from wmr_controller.tools.scenario_params import RUN_CHUNK_SIZE  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "run_closed_loop.sh"
SCENARIO = REPO / "config" / "controllers" / "figure_eight_backstepping_ct.yaml"
PLANT_TIMEOUT, SILENCE_TIMEOUT, STOP = 3.0, 6.0, 5.0
STOP_SLACK = 20.0  # start-up of the remaining work and reading logs on a loaded 2-core machine
NODES = ("ct_controller", "path_publisher", "recorder", "plant_sim")


def node_pid(output: Path, name: str) -> int:
    """The pid of node ``name`` of the run writing into ``output`` (its params file)."""
    found = subprocess.run(
        ["pgrep", "-f", f"{name} --ros-args --params-file {output}/params.yaml"],
        capture_output=True,
        text=True,
    ).stdout.split()
    assert len(found) == 1, (name, found)
    return int(found[0])


def bag_has_a_chunk(folder: Path, timeout: float) -> bool:
    """Wait until the bag's MCAP file holds at least one finished chunk (more bytes than the
    recorder's chunk size: the file's header and metadata are far smaller)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        files = list(folder.glob("*.mcap"))
        if files and files[0].stat().st_size > RUN_CHUNK_SIZE:
            return True
        time.sleep(0.1)
    return False


def robot_time_reaches(domain: int, seconds: float, timeout: float) -> bool:
    """Watch /clock on ``domain`` until robot time passes ``seconds``."""
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        node = rclpy.create_node("clock_watch", context=context)
        latest = [0]
        node.create_subscription(Clock, "/clock", lambda m: latest.append(m.clock.sec), 10)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and max(latest) < seconds:
            executor.spin_once(timeout_sec=0.1)
        executor.shutdown()
        node.destroy_node()
        return max(latest) >= seconds
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.timeout(240)
@pytest.mark.parametrize("how", ["SIGKILL", "SIGSTOP"])
@pytest.mark.parametrize("victim", NODES)
def test_a_dead_or_stalled_participant_ends_the_run_named(tmp_path, victim, how):
    domain = fresh_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    output = tmp_path / "run"
    command = ["bash", str(SCRIPT), "--scenario", str(SCENARIO), "--duration", "300"]
    command += ["--output", str(output)]
    run = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert robot_time_reaches(domain, 2, 90.0), "the run never got going"
        # the bag's first chunk is on disk before the kill: the recorder may lag robot time by
        # lockstep.recorder_lag samples (2 s here), and a chunk it has not finished is what a
        # SIGKILL loses (under load, at t = 2 s it had once written none)
        assert bag_has_a_chunk(output / "bag", 60.0), "the recorder wrote no chunk"
        pid = node_pid(output, victim)
        os.kill(pid, getattr(signal, how))
        faulted = time.monotonic()
        stdout, stderr = run.communicate(timeout=SILENCE_TIMEOUT + STOP + STOP_SLACK + 60)
        ended = time.monotonic() - faulted
    finally:
        if run.poll() is None:
            run.kill()
        subprocess.run(["pkill", "-KILL", "-f", f"params-file {output}/params.yaml"])
    stderr = stderr.decode()
    print(f"\n{victim} {how}: the run ended {ended:.1f} s after; {stderr.splitlines()[:1]}")
    assert run.returncode not in (0, None)
    assert ended < SILENCE_TIMEOUT + STOP + STOP_SLACK
    verdict = [line for line in stderr.splitlines() if line.startswith("run_closed_loop: ")]
    assert len(verdict) == 1, stderr
    # one line naming who is missing (the stalled or dead one) and the robot time
    assert victim in verdict[0] and re.search(r"t = \d+\.\d{3} s", verdict[0]), verdict[0]
    if how == "SIGSTOP":  # a stopped process can hold up another's answer (a stopped recorder
        # once did path_publisher's): the script names the stopped one whoever the plant missed
        assert f"{victim} was stopped" in verdict[0], verdict[0]
    # the bag is closed (or repaired): a reader of its own opens it with a summary
    with open(next((output / "bag").glob("*.mcap")), "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics.message_count > 0
    assert (output / "bag" / "metadata.yaml").exists()
    # the metrics of what ran (the scenario's window starts at 3 s: a run that ended before
    # has none, and says so)
    out = stdout.decode()
    assert "controller: " in out and ("max|e|" in out or "the run ended before" in out), out
