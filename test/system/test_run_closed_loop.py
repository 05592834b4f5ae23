"""scripts/run_closed_loop.sh: three processes (plus the recorder), clean stop, metrics.

The digital PD cases of the paper run through the nodes in lockstep, recorded to a bag; the
bag report's numbers equal the offline simulator's at the sample instants.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import fresh_domain_id

from wmr_controller.common.topics import parse_command_label
from wmr_controller.recording.bag_reader import BagReader
from wmr_controller.runtime.tick_stats import TickStats
from wmr_controller.sim.closed_loop import run_scenario
from wmr_controller.sim.metrics import tracking_metrics
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.wire.cdr import read_command

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "run_closed_loop.sh"
DEFAULT_SIGINT_EXEC = (  # exec argv[1:] with SIGINT (and what Python ignores) at the default
    "import os, signal as s, sys\n"
    "for n in (s.SIGINT, s.SIGHUP, s.SIGPIPE, s.SIGXFSZ): s.signal(n, s.SIG_DFL)\n"
    "os.execvp(sys.argv[1], sys.argv[1:])"
)
INSTALL = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller"

pytestmark = pytest.mark.skipif(
    not (INSTALL / "plant_sim").exists(), reason="no colcon install: run scripts/setup.sh"
)


def run_script(tmp_path, *args, timeout=120, env=None):
    """The script on a fresh domain, its temporary folder under ``<tmp_path>.tmp``: when it
    has exited, no process of it is left (the nodes, the report started before validation)
    and its staging folder is gone."""
    scratch = tmp_path.with_name(tmp_path.name + ".tmp")
    scratch.mkdir(exist_ok=True)
    env = dict(env or os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()), TMPDIR=str(scratch))
    proc = subprocess.run(
        ["bash", str(SCRIPT), "--output", str(tmp_path), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    for pattern in (f"params-file {tmp_path}/params.yaml", str(scratch)):
        leftovers = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True)
        assert not leftovers.stdout.split(), f"orphan processes {leftovers.stdout.split()}"
    assert not list(scratch.iterdir()), "the staging folder was left behind"
    return proc


def offline_sample_metrics(scenario_file, duration):
    scenario = load_scenario(scenario_file)
    result = run_scenario(scenario, duration)
    ratio = round(result.control_period / result.integration_step)
    return tracking_metrics(result.t[::ratio], result.error[::ratio])


@pytest.mark.timeout(180)
@pytest.mark.parametrize("scenario", ["pd_digital_case1.yaml", "pd_digital_case4.yaml"])
def test_lockstep_run_recorded_report_equals_offline(tmp_path, scenario):
    path = REPO / "config" / "paper" / scenario
    proc = run_script(tmp_path, "--scenario", str(path), "--duration", "4", "--clock", "lockstep")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "max|e|" in proc.stdout
    assert f"wrote {tmp_path}/report/metrics.json" in proc.stdout  # the run's folder, by name
    controller = json.loads((tmp_path / "controller_metrics.json").read_text())
    report = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert controller["samples"] == report["samples"] == 201
    assert controller["zero_torque_samples"] == 0
    expected = offline_sample_metrics(path, 4.0)
    for source in (controller["metrics"], report["metrics"]):
        for axis, values in expected.items():
            for key in ("max_abs", "min", "max", "rms"):
                assert source[axis][key] == pytest.approx(values[key], abs=1e-9), (axis, key)
    for png in ("tracking_errors.png", "desired_vs_actual.png", "xy_path.png"):
        assert (tmp_path / "report" / png).stat().st_size > 1000
    assert (tmp_path / "bag" / "metadata.yaml").exists()
    if scenario == "pd_digital_case1.yaml":
        check_replay(tmp_path / "bag")


def check_replay(bag):
    """Replay as regression: the same gains give the same torques; another gain does not."""
    from wmr_controller.tools.replay_check import main as replay_check  # noqa: PLC0415

    assert replay_check([str(bag)]) == 0
    assert replay_check([str(bag), "--set", "gains.y.p:=5.0"]) == 1


SPEED_MAX = 0.5  # m/s: the figure-eight's peak reference speed


@pytest.mark.timeout(180)
@pytest.mark.parametrize("clock", ["realtime", "fast"])
def test_realtime_and_fast_runs_finish_green_and_their_tables_agree(tmp_path, clock):
    """A recorded realtime or fast run exits 0 with its report; the controller's table and the
    bag's are computed at the same samples (each paired with the odometry it used) and agree
    exactly; against offline, the errors differ by at most what the odometry's age can add:
    the robot is where the reference was v_max (odometry age + command delay) ago."""
    path = REPO / "config" / "controllers" / "figure_eight_pd_digital.yaml"
    proc = run_script(tmp_path, "--scenario", str(path), "--duration", "6", "--clock", clock)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "tracking error from the bag, at the controller's samples" in proc.stdout
    controller = json.loads((tmp_path / "controller_metrics.json").read_text())
    report = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert report["samples"] == controller["samples"] - controller["zero_torque_samples"]
    assert set(report["metrics"]) == set(controller["metrics"])
    for axis in report["metrics"]:
        for key in ("max_abs", "rms", "min", "max"):
            assert report["metrics"][axis][key] == pytest.approx(
                controller["metrics"][axis][key], rel=1e-12, abs=1e-15
            ), (axis, key)
    check_skipped_instants(tmp_path / "bag", controller, proc.stdout)
    age_line = "plant_sim: realtime: a command's stamp to its taking p50 "
    assert (age_line in proc.stdout) == (clock == "realtime"), proc.stdout
    if clock == "fast":
        # fast mode's plant does not wait for the controller: on a loaded machine it skips
        # samples (the run says how many it ran), so no bound against offline holds there
        return
    # the controller sees q_d(t_k) - q(t_k - age), the odometry age at most its measured max,
    # and its command acts after a delay of the same DDS path back: the errors it sees differ
    # from offline by at most v_max (2 age_max + T), plus 2 mm of sampling phase
    scenario = load_scenario(path)
    offline = run_scenario(scenario, 6.0).sample_metrics(0.02, scenario.metrics_from)
    bound = SPEED_MAX * (2 * controller["odometry_age_max_s"] + 0.02) + 0.002
    for axis in ("x", "y"):
        measured = controller["metrics"][axis]["max_abs"]
        assert abs(measured - offline[axis]["max_abs"]) <= bound, (axis, measured, offline)


def check_skipped_instants(bag, controller, stdout):
    """The sample instants the controller's timer skipped from its first odometry on, read
    again from the recorded commands' labels (each names the instant it answers, on the
    controller's clock), are the count in its metrics, and the terminal says it whenever it
    is not zero; none of those commands is missing from the bag."""
    timing = controller["timing"]
    instants = []
    for m in BagReader(bag):
        if m.topic == "/wheel_effort_controller/commands":
            instants.append(parse_command_label(read_command(m.data)[0])[1])
    assert instants == sorted(instants)
    timed = [t for t in instants if t >= timing["from_ns"]]
    line = next(x for x in stdout.splitlines() if x.startswith("controller: "))
    assert (f"; {timing['missed_ticks']} sample instants skipped" in line) == (
        timing["missed_ticks"] > 0
    ), line
    if timed[0] == timing["from_ns"]:  # the recorder had matched the controller by then
        assert len(timed) == timing["samples"]
        again = TickStats(0.02)  # the instants as recorded, counted the node's way
        for t in timed:
            again.add(t, 0.0)
        assert timing["missed_ticks"] == again.missed()


def test_bad_option_is_one_line_and_exit_2(tmp_path):
    proc = subprocess.run(
        ["bash", str(SCRIPT), "--clock", "warp"], capture_output=True, text=True, timeout=30
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "--clock" in proc.stderr


@pytest.mark.timeout(300)
def test_bad_options_leave_the_previous_run_intact(tmp_path):
    """Each bad option is one line, exit 2, and touches nothing: the previous run's folder is
    byte for byte what it was; an existing run is only replaced with --force."""
    run = tmp_path / "run"
    first = run_script(run, "--duration", "1", "--no-record")
    assert first.returncode == 0, first.stdout + first.stderr
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    params = tmp_path / "params.yaml"
    params.write_text("ct_controller:\n  ros__parameters:\n    gains:\n      x:\n        p: abc\n")
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("teleop:\n  ros__parameters:\n    speed: 1.0\n")
    cases = [
        (["--duration", "-1"], "--duration"),
        (["--duration", "0"], "--duration"),
        (["--duration", "nan"], "--duration"),
        (["--duration", "inf"], "--duration"),
        (["--duration", "soon"], "--duration"),
        (["--duration"], "--duration needs a value"),
        (["--scenario", "no_such_scenario.yaml"], "no_such_scenario"),
        (["--clock", "warp"], "--clock"),
        (["--params-file", str(params)], "gains.x.p"),
        (["--params-file", str(tmp_path / "missing.yaml")], "missing.yaml"),
        (["--bogus"], "unknown option"),
        ([], "not empty"),  # the previous run, without --force
    ]
    for args, words in cases:
        proc = run_script(run, *args, timeout=60)
        assert proc.returncode == 2, (args, proc.stdout + proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], (args, proc.stderr)
        assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before, args
    # a node no run has, in a params file: one warning naming it (the run would go on), and
    # here the previous run's refusal
    proc = run_script(run, "--params-file", str(unknown), timeout=60)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 2, proc.stderr
    assert lines[0].startswith("scenario_params: warning: ") and "teleop: unknown node" in lines[0]
    assert "not empty" in lines[1]
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before
    again = run_script(run, "--duration", "1", "--no-record", "--force")
    assert again.returncode == 0, again.stdout + again.stderr


@pytest.mark.timeout(120)
def test_ctrl_c_prints_the_metrics_of_what_ran(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    # as a terminal runs it: SIGINT at its default (a shell cannot trap a signal ignored on
    # entry, and this suite may itself run in a background job, which ignores SIGINT)
    command = [sys.executable, "-c", DEFAULT_SIGINT_EXEC, "bash", str(SCRIPT)]
    command += ["--output", str(tmp_path / "run"), "--clock", "realtime"]
    command += ["--duration", "60", "--no-record"]
    # bash ignores SIGINT in background jobs it starts; a new session lets us send it as a
    # terminal would (to the whole foreground group)
    proc = subprocess.Popen(
        command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    log = tmp_path / "run" / "logs" / "plant_sim.log"
    deadline = time.monotonic() + 60
    while not (log.exists() and "realtime clock" in log.read_text()):
        assert time.monotonic() < deadline and proc.poll() is None, "the run never started"
        time.sleep(0.2)
    time.sleep(3.0)  # some seconds of control to report
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr.decode()
    assert "controller: " in stdout.decode() and "max|e|" in stdout.decode()
    leftovers = subprocess.run(
        ["pgrep", "-f", f"params-file {tmp_path}/run/params.yaml"], capture_output=True, text=True
    ).stdout.split()
    assert not leftovers


STUBBORN_NODE = """
import faulthandler, signal, time
signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a node whose stop never comes
faulthandler.register(signal.SIGUSR1, all_threads=True)
while True:
    time.sleep(0.1)
"""


@pytest.mark.timeout(180)
def test_a_node_that_does_not_stop_is_killed_and_named_with_its_stacks(tmp_path):
    """A path_publisher that ignores the stop: 5 s after SIGTERM the script has it write its
    threads' stacks into its log and kills it, and says so at the end of that log."""
    fake = tmp_path.with_name(tmp_path.name + ".bin")
    fake.mkdir()
    (fake / "stubborn.py").write_text(STUBBORN_NODE)
    ros2 = fake / "ros2"  # `ros2 run wmr_controller EXE ARGS...`: the install, but one node
    ros2.write_text(
        "#!/bin/bash\n"
        f"[[ $3 == path_publisher ]] && exec {sys.executable} {fake}/stubborn.py\n"
        f'exe=$3; shift 3; exec {INSTALL}/"$exe" "$@"\n'
    )
    ros2.chmod(0o755)
    env = dict(os.environ, PATH=f"{fake}:{os.environ['PATH']}", ROS_DISTRO="jazzy")
    quick = fake / "quick.yaml"  # the plant gives up on the missing reference after 1 s
    quick.write_text("plant_sim:\n  ros__parameters:\n    lockstep.start_timeout: 1.0\n")
    args = ("--clock", "realtime", "--duration", "1", "--no-record", "--params-file", str(quick))
    proc = run_script(tmp_path / "run", *args, env=env)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    # the plant ends the run naming the node it waited for, shown with the end of its log
    assert "plant_sim exited with 3: realtime: never got ready: path_publisher" in proc.stderr
    assert "path_publisher was killed by SIGKILL; the end of its log:" in proc.stderr
    assert "had not stopped 5 s after SIGTERM: killed" in proc.stderr.splitlines()[-1]
    log = (tmp_path / "run" / "logs" / "path_publisher.log").read_text()
    assert "most recent call first" in log and "stubborn.py" in log  # its stack, then why


@pytest.mark.timeout(180)
def test_live_serves_the_run_to_a_foxglove_client(tmp_path):
    """--live: a Foxglove WebSocket client connected while the robot runs gets /odom and the
    tracking errors; every /odom message it gets is, byte for byte, one the bag recorded."""
    pytest.importorskip("foxglove")
    pytest.importorskip("websockets")
    import re
    import socket

    from live_client import LiveClient
    from websockets.exceptions import ConnectionClosed

    from wmr_controller.recording.bag_reader import BagReader

    with socket.socket() as probe:  # a free port for this run's bridge
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    params = tmp_path / "bridge.yaml"
    params.write_text(f"foxglove_bridge:\n  ros__parameters:\n    port: {port}\n")
    run = tmp_path / "run"
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    command = ["bash", str(SCRIPT), "--output", str(run), "--clock", "realtime"]
    command += ["--duration", "8", "--live", "--params-file", str(params)]
    proc = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    log = run / "logs" / "foxglove_bridge.log"
    deadline = time.monotonic() + 60
    topics = ["/odom", "/tracking_error"]
    # connect once the bridge serves both topics (foxglove-sdk 0.x advertises a channel a
    # moment before it accepts subscriptions to it: "subscribe to unknown channel")
    served = [rf"serving ws://\S+:{port}", *(rf"serving {t} \[" for t in topics)]
    while not (log.exists() and all(re.search(s, log.read_text()) for s in served)):
        assert time.monotonic() < deadline and proc.poll() is None, "the bridge never served"
        time.sleep(0.2)
    with LiveClient(f"ws://127.0.0.1:{port}") as client:
        assert client.wait_for(lambda: all(client.channel_for(t) for t in topics), 20)
        client.subscribe(topics)
        try:  # until the run ends and the bridge with it
            while True:
                client.pump(timeout=0.05)
        except ConnectionClosed:
            pass
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stdout.decode() + stderr.decode()
    got = [data for _, data in client.messages["/odom"]]
    assert len(got) >= 50 and client.messages["/tracking_error"]  # seconds of a 50 Hz plant
    recorded = [m.data for m in BagReader(run / "bag") if m.topic == "/odom"]
    it = iter(recorded)
    assert all(data in it for data in got)  # in the bag, in the same order
    stamps = [client.decode("/odom", d).header.stamp for d in got]
    ns = [s.sec * 10**9 + s.nanosec for s in stamps]
    assert all(b > a for a, b in zip(ns, ns[1:], strict=False))  # wall-clock stamps, in order
