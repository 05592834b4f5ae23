"""replay_check on real recordings made by scripts/run_closed_loop.sh: a lockstep recording
replays to the same torques (the verdict is the handshake's, not the machine's speed), a
gain change is seen, bad input is one line, a realtime recording is refused in one line."""

import os
import subprocess
from pathlib import Path

import pytest
from conftest import fresh_domain_id

pytest.importorskip("rclpy")

from wmr_controller.tools.replay_check import main as replay_check  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "run_closed_loop.sh"
pytestmark = pytest.mark.skipif(
    not (REPO / "install/wmr_controller/lib/wmr_controller/plant_sim").exists(),
    reason="no colcon install: run scripts/setup.sh",
)


def record(folder: Path, *args) -> Path:
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    proc = subprocess.run(
        ["bash", str(SCRIPT), "--output", str(folder), "--scenario", "pd_digital_case1", *args],
        env=env, capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return folder / "bag"


@pytest.fixture(scope="module")
def lockstep_bag(tmp_path_factory):
    return record(tmp_path_factory.mktemp("lockstep"), "--duration", "3")


@pytest.fixture(scope="module")
def realtime_bag(tmp_path_factory):
    return record(tmp_path_factory.mktemp("realtime"), "--duration", "1.5", "--clock", "realtime")


def check(bag, *args):
    return replay_check([str(bag), "--domain-id", str(fresh_domain_id()), *args])


@pytest.mark.timeout(240)
def test_same_gains_same_torques_every_time_and_a_gain_change_is_seen(lockstep_bag, capsys):
    for _ in range(2):
        assert check(lockstep_bag) == 0
        out = capsys.readouterr().out
        assert "151 samples answered; replayed 151" in out and "same torques" in out
    assert check(lockstep_bag, "--set", "gains.y.p:=5.0") == 1
    out = capsys.readouterr().out
    assert "torques differ" in out and "first difference at sample" in out
    # an override equal to the recorded value changes nothing
    assert check(lockstep_bag, "--set", "gains.y.p:=2.0") == 0


@pytest.mark.parametrize(
    "args, message",
    [
        (["--set", "nonexistent:=3"], "--set nonexistent: not a parameter of ct_controller"),
        (["--set", "gains.x.p:=abc"], "gains.x.p: expected a number, got 'abc'"),
        (["--set", "gains.x.p:=-1"], "gains.x.p: must be >= 0"),
        (["--set", "gains.x.p"], "--set: expected NAME:=VALUE"),
        (["--set", "trigger:=timer"], "--set trigger: replay_check sets it itself"),
        (["--tolerance", "-1"], "--tolerance: must be >= 0, got -1.0"),
        (["--tolerance", "nan"], "--tolerance: must be finite"),
        (["--rate", "20"], "unrecognized arguments: --rate 20"),
        (["--params-file", "/nonexistent.yaml"], "--params-file: /nonexistent.yaml not found"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(lockstep_bag, capsys, args, message):
    assert check(lockstep_bag, *args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("replay_check: ") and message in err, err


def test_a_realtime_recording_is_refused_in_one_line(realtime_bag, capsys):
    assert check(realtime_bag) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and "is not a lockstep recording" in captured.err
    assert "--clock lockstep" in captured.err and captured.out == ""


def test_a_replay_is_invisible_to_other_participants_on_its_domain(ros_context):
    """The replay's context discovers no one and no one discovers it (a run of the same domain
    beside it, as a suite beside another had, corrupted nothing); the environment is kept."""
    import rclpy  # noqa: PLC0415
    from nodes_harness import spin_until  # noqa: PLC0415

    from wmr_controller.tools.replay_check import _no_discovery  # noqa: PLC0415

    before = dict(os.environ)
    hidden = rclpy.context.Context()
    with _no_discovery():
        rclpy.init(context=hidden, domain_id=ros_context.test_domain_id)
    assert dict(os.environ) == before
    seen = rclpy.context.Context()
    rclpy.init(context=seen, domain_id=ros_context.test_domain_id)
    nodes = [
        rclpy.create_node("hidden_node", context=hidden),
        rclpy.create_node("control_node", context=seen),
    ]
    observer = rclpy.create_node("observer", context=ros_context)
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(observer)
    try:
        names = lambda: observer.get_node_names()  # noqa: E731
        # discovery works on this domain: the control node, started with it, is seen
        assert spin_until(executor, lambda: "control_node" in names(), 30.0)
        spin_until(executor, lambda: False, 1.0)
        assert "hidden_node" not in names()
        assert nodes[0].get_node_names() == ["hidden_node"]  # it sees no one either
    finally:
        executor.shutdown()
        for node in [*nodes, observer]:
            node.destroy_node()
        rclpy.shutdown(context=hidden)
        rclpy.shutdown(context=seen)
