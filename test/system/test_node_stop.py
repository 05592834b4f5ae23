"""Every node stops within 2 s of SIGINT, SIGTERM and SIGHUP whatever its parameters, as a
process: ct_controller at the shortest sample period it accepts (its timer then floods the
executor, which never returns from a spin on its own) and at others, the other nodes idle;
a period below the floor is refused in one line naming the limit. SIGHUP stops every node
through its exit path, as Ctrl-C does."""

import signal
import time

import pytest

from wmr_controller.laws.base import MIN_SAMPLE_PERIOD

pytest.importorskip("rclpy")

STOP_BOUND_S = 2.0
SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]


def wait_for_log(processes, name, text, timeout=60.0) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        log = processes.log(name) if processes.logs[name].exists() else ""
        if text in log:
            return log
        assert processes.running[name].poll() is None, log
        time.sleep(0.05)
    raise AssertionError(f"{name} never logged {text!r}")


def stop_time(processes, name, sig) -> tuple[float, int]:
    """Seconds from ``sig`` to the process's exit, and its exit code."""
    proc = processes.running.pop(name)
    start = time.monotonic()
    proc.send_signal(sig)
    code = proc.wait(timeout=30)
    return time.monotonic() - start, code


@pytest.mark.timeout(180)
@pytest.mark.parametrize("period", [MIN_SAMPLE_PERIOD, 2e-4, 1e-3, 0.02, 10.0])
@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_ct_controller_stops_within_2_s_at_every_sample_period(processes, tmp_path, period, sig):
    metrics = tmp_path / "metrics.json"
    processes.start(
        "ct_controller", "-p", f"sample_period:={period}", "-p", f"metrics_file:={metrics}"
    )
    wait_for_log(processes, "ct_controller", "trigger timer")
    time.sleep(1.0)  # its timer at work (at 0.1 ms faster than its callbacks can keep)
    seconds, code = stop_time(processes, "ct_controller", sig)
    assert code == 0 and seconds <= STOP_BOUND_S, (seconds, code)
    assert metrics.exists()  # it ended through its exit path, not by the signal's default


@pytest.mark.timeout(60)
def test_a_sample_period_below_the_floor_is_refused_naming_it(processes):
    proc = processes.start("ct_controller", "-p", f"sample_period:={MIN_SAMPLE_PERIOD / 10}")
    assert proc.wait(timeout=30) == 2
    lines = processes.log("ct_controller").strip().splitlines()
    assert lines == [f"ct_controller: sample_period: must be >= {MIN_SAMPLE_PERIOD:g}, got 1e-05"]


@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    ("node", "args"),
    [
        (
            "plant_sim",
            [
                "-p",
                f"sample_period:={MIN_SAMPLE_PERIOD}",
                "-p",
                f"integration_step:={MIN_SAMPLE_PERIOD}",
            ],
        ),
        ("path_publisher", ["-p", f"sample_period:={MIN_SAMPLE_PERIOD}", "-p", "horizon:=0.9"]),
        ("recorder", []),
        ("lossy_link", []),
    ],
)
def test_every_node_stops_on_sighup_through_its_exit_path(processes, tmp_path, node, args):
    """SIGHUP (the terminal closed) stops a node as Ctrl-C does, within 2 s after what its
    exit path does by design (the recorder takes what is still arriving for up to DRAIN_S,
    then closes its bag: metadata.yaml written)."""
    from wmr_controller.nodes.recorder_node import DRAIN_S  # noqa: PLC0415 - needs rclpy

    drain = DRAIN_S if node == "recorder" else 0.0
    if node == "recorder":
        args = ["-p", f"output:={tmp_path / 'bag'}"]
    processes.start(node, *args)
    wait_for_log(processes, node, "INFO")
    time.sleep(0.5)
    seconds, code = stop_time(processes, node, signal.SIGHUP)
    assert code == 0 and seconds <= STOP_BOUND_S + drain, (
        seconds,
        code,
        processes.log(node)[-500:],
    )
    assert node != "recorder" or (tmp_path / "bag" / "metadata.yaml").is_file()
