"""Load: the loop at 10x the default rate (T = 2 ms for controller and plant) with the recorder
on, as separate processes. The controller's TickStats count missed ticks and overruns; the
recorded bag shows which odometry every published sample was computed from.

Which odometry: the controller (prediction off) publishes e = q_d(t_k) - q on /tracking_error
stamped with the sample instant t_k, so q = q_d(t_k) - e, with q_d from the recorded reference
windows; the robot moves 0.6 mm per period, so q names exactly one recorded /odom message.
"""

import json
import signal
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry  # noqa: E402
from nodes_harness import executor_with, spin_until  # noqa: E402
from process_harness import (  # noqa: E402
    CMD,
    NS,
    ReferenceWindows,
    write_params,
)
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from wmr_controller.laws.parameters import axis_gains  # noqa: E402
from wmr_controller.nodes.messages import stamp_to_ns  # noqa: E402
from wmr_controller.recording.bag_reader import BagReader  # noqa: E402
from wmr_controller.runtime.tick_stats import TickStats  # noqa: E402

T = 0.002
INPUT_TIMEOUT = 0.02  # 10 periods
RUN = 6.0  # s of wall time after the loop closed
CIRCLE_FAST = {
    "trajectory": {"type": "circle", "radius": 1.0, "speed": 0.3},
    "controller": {"type": "pd_digital", "gains": axis_gains(kp=9.0, kv=6.0), "sample_period": T},
    "duration": 60.0,
}


@pytest.mark.parametrize("keep", [100, 3])
def test_tick_stats_count_missed_ticks_and_overruns(keep):
    """Sample instants (ns on the node's clock) on a 2 ms grid with 4 of its 11 instants
    skipped, some late by up to 0.1 ms, counted past ``keep`` too; an overrun is a
    computation longer than the period."""
    stats = TickStats(0.002, keep=keep)
    instants_ms = [0.0, 2.0, 6.1, 12.0, 14.1, 17.9, 20.1]  # 0, 2, 6, 12, 14, 18, 20 answered
    compute = [0.0001, 0.0025, 0.001, 0.002, 0.0020001, 0.0001, 0.0001]
    for t_ms, c in zip(instants_ms, compute, strict=True):
        stats.add(round(t_ms * 1e6), c)
    summary = stats.summary()
    assert summary["missed_ticks"] == 4  # 4, 8, 10, 16
    assert summary["overruns"] == (2 if keep == 100 else 1)
    assert summary["jitter"]["n"] == min(keep, 6)
    assert summary["jitter"]["max_ms"] == pytest.approx(5.9 - 2.0)


def test_tick_stats_a_late_tick_then_one_on_time_skips_nothing():
    """rcl keeps a timer's ticks on its grid: a tick 1.2 periods late and the next one on
    time answer every instant (an interval of 2.2 periods, then one of 0.8)."""
    stats = TickStats(0.02)
    for t_ms in (0.0, 20.0, 64.0, 80.0, 100.0):  # 40 or 60 ms answered at 64 ms
        stats.add(round(t_ms * 1e6), 0.001)
    assert stats.summary()["missed_ticks"] == 1  # the other one
    stats = TickStats(0.02)
    for t_ms in (0.0, 20.0, 52.0, 60.0, 80.0):  # 40 ms answered 12 ms late, 60 on time
        stats.add(round(t_ms * 1e6), 0.001)
    assert stats.summary()["missed_ticks"] == 0
    stats = TickStats(0.02)
    for t_ms in (12.0, 40.0, 60.0, 80.0, 100.0):  # 0 answered 12 ms late, 20 skipped
        stats.add(round(t_ms * 1e6), 0.001)
    assert stats.summary()["missed_ticks"] == 1


def odometry_sources(messages):
    """For each published sample (t_k, e): the stamp of the odometry q = q_d(t_k) - e."""
    reference = ReferenceWindows()
    odom_t, odom_q = [], []
    samples = []
    for m in messages:
        if m.topic == "/desired_trajectory":
            reference.add(deserialize_message(m.data, JointTrajectory))
        elif m.topic == "/odom":
            o = deserialize_message(m.data, Odometry)
            odom_t.append(stamp_to_ns(o.header.stamp))
            odom_q.append((o.pose.pose.position.x, o.pose.pose.position.y))
        elif m.topic == "/tracking_error":
            e = deserialize_message(m.data, JointState)
            samples.append((stamp_to_ns(e.header.stamp), list(e.position)))
    order = np.argsort(odom_t)
    odom_t, odom_q = np.array(odom_t)[order], np.array(odom_q)[order]
    sources = []
    for t_k, e in samples:
        ref = reference.evaluate(t_k)
        if ref is None:
            sources.append((t_k, None, None))
            continue
        q = np.array([ref[0][0] - e[0], ref[0][1] - e[1]])
        distance = np.hypot(*(odom_q - q).T)
        i = int(np.argmin(distance))
        sources.append((t_k, int(odom_t[i]), float(distance[i])))
    return sources


@pytest.mark.timeout(90)
def test_loop_at_2_ms_with_recorder_never_uses_stale_odometry(
    ros_context,
    processes,
    tmp_path,
):
    metrics = tmp_path / "controller_metrics.json"
    params_path, _ = write_params(
        tmp_path,
        CIRCLE_FAST,
        # without the prediction: e is then against the odometry itself, which is how this
        # test tells which odometry a sample used (the watchdog is the same either way)
        ct_controller={
            "input_timeout": INPUT_TIMEOUT,
            "metrics_file": str(metrics),
            "prediction.enabled": False,
        },
        plant_sim={"command_timeout": 10 * T},
    )
    bag = tmp_path / "bag"
    params = ["--params-file", str(params_path)]
    processes.start("recorder", "-p", f"output:={bag}")
    processes.start("path_publisher", *params)
    processes.start("ct_controller", *params)
    # the plant comes last, once the recorder and the controller have seen each other, so the
    # bag holds every sample the controller computes
    watcher = rclpy.create_node("watcher", context=ros_context)
    first = []
    watcher.create_subscription(JointState, "/tracking_error", first.append, 10)
    executor = executor_with(ros_context, [watcher])
    both = lambda: watcher.count_publishers(CMD) and watcher.count_subscribers(CMD)  # noqa: E731
    assert spin_until(executor, both, 30.0), "controller or recorder missing"
    spin_until(executor, lambda: False, 1.0)
    processes.start("plant_sim", *params)
    assert spin_until(executor, lambda: first, 30.0), "the loop never closed"
    executor.shutdown()
    watcher.destroy_node()  # the test process adds no load from here on
    time.sleep(RUN)
    processes.kill("plant_sim", signal.SIGINT)
    for name in ("ct_controller", "recorder", "path_publisher"):
        assert processes.kill(name, signal.SIGINT) == 0, processes.log(name)[-800:]
    data = json.loads(metrics.read_text())
    timing = data["timing"]
    messages = list(BagReader(bag))
    sources = odometry_sources(messages)
    matched = [(t, s, d) for t, s, d in sources if s is not None]
    exact = [(t, s) for t, s, d in matched if d < 1e-6]
    ages = np.array([(t - s) / NS for t, s in exact])
    odom_stamps = [
        stamp_to_ns(deserialize_message(m.data, Odometry).header.stamp)
        for m in messages
        if m.topic == "/odom"
    ]
    errors_at = [m.log_time_ns for m in messages if m.topic == "/tracking_error"]
    commands_after = sum(m.topic == CMD and m.log_time_ns > errors_at[0] for m in messages)
    report = {
        "samples": data["samples"],
        "zero_torque_samples": data["zero_torque_samples"],
        "zero_torque_while_running": commands_after - (len(errors_at) - 1),
        "missed_ticks": timing["missed_ticks"],
        "overruns": timing["overruns"],
        "jitter_p99_ms": timing["jitter"]["p99_ms"],
        "compute_p99_ms": timing["compute"]["p99_ms"],
        "compute_max_ms": timing["compute"]["max_ms"],
        "samples_checked": len(exact),
        "odometry_age_max_ms": 1e3 * float(ages.max()),
        "odometry_age_p99_ms": 1e3 * float(np.percentile(ages, 99)),
    }
    print("\nload at T = 2 ms:", json.dumps(report, indent=1))
    # the recorder kept up: every sample the controller says it published with a law output
    assert len(errors_at) == data["samples"] - data["zero_torque_samples"]
    # each names one recorded odometry exactly (0.6 mm between neighbours); one that names
    # none used odometry from before the bag's first, so only samples input_timeout after it
    # must, else their odometry was older than input_timeout
    assert len(matched) == len(sources)
    first_odom = int(min(odom_stamps))
    checked = [d for t, _, d in matched if t >= first_odom + INPUT_TIMEOUT * NS]
    # (how many samples the loaded machine ran is not the point: each one it ran is checked)
    assert len(checked) >= len(matched) - INPUT_TIMEOUT / T - 1 and len(checked) > 100
    assert max(checked) < 1e-6
    # and none was computed from odometry older than input_timeout
    assert ages.min() >= 0.0 and ages.max() <= INPUT_TIMEOUT
