"""Lossy, late links between plant and controller (in-process, realtime clock).

plant_sim publishes /odom_raw -> odom link -> /odom -> ct_controller, which publishes /cmd_raw ->
command link -> /wheel_effort_controller/commands -> plant_sim. Realtime, because lockstep
waits for the command answering each odometry sample: one dropped message stalls it forever,
and a delay costs no robot time at all; fast mode runs the robot on the plant's /clock, which
a wall-clock delay cannot be expressed in.

``python -m pytest test/test_faults_links.py -s`` prints the measured sweep table that
docs/reliability.md quotes.
"""

import math
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry  # noqa: E402
from nodes_harness import executor_with, overrides, spin_until  # noqa: E402
from process_harness import max_gap, sent  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from wmr_controller.nodes.controller_node import ControllerNode  # noqa: E402
from wmr_controller.nodes.link_node import LinkNode  # noqa: E402
from wmr_controller.nodes.messages import stamp_to_ns  # noqa: E402
from wmr_controller.nodes.path_publisher_node import PathPublisherNode  # noqa: E402
from wmr_controller.runtime.link import LinkCore, LinkSettings  # noqa: E402
from wmr_controller.sim.scenario import parse_scenario  # noqa: E402
from wmr_controller.tools.scenario_params import node_parameters  # noqa: E402
from wmr_sim.plant_node import PlantNode  # noqa: E402

NS = 1_000_000_000
T = 0.02
INPUT_TIMEOUT = 0.2
COMMAND_TIMEOUT = 0.2
SLACK = 0.05  # executor and DDS latency on a loaded 2-core machine [s]
CMD = "/wheel_effort_controller/commands"
CIRCLE = {
    "trajectory": {"type": "circle", "radius": 1.0, "speed": 0.3},
    "controller": {"type": "pd_digital", "kp": 9.0, "kv": 6.0, "sample_period": T},
    "duration": 60.0,
}


class Observer:
    """Everything the test sees, with the ROS (wall) time it arrived. The true tracking error
    is the plant's own state (/odom_raw, before the link) against the analytic reference."""

    def __init__(self, context):
        self.node = Node("observer", context=context)
        self.odom, self.commands, self.efforts, self.truth = [], [], [], []
        self.path = None  # the path publisher, once it exists: its reference, read at each stamp
        sub = self.node.create_subscription
        sub(Odometry, "/odom", lambda m, i: self.odom.append(sent(i)), 1000)
        sub(Odometry, "/odom_raw", self._on_truth, 1000)
        sub(
            Float64MultiArray,
            CMD,
            lambda m, i: self.commands.append((sent(i), tuple(m.data))),
            1000,
        )
        sub(
            JointState,
            "/joint_states",
            lambda m: self.efforts.append((stamp_to_ns(m.header.stamp), tuple(m.effort))),
            1000,
        )

    def now(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def _on_truth(self, msg):
        if self.path is None:
            return
        # on the wall clock the reference restarts at the robot's first odometry: its origin
        # is read now, not when the path publisher was made
        t_ns = stamp_to_ns(msg.header.stamp)
        q_d = self.path.trajectory.evaluate((t_ns - self.path.origin_ns) / NS)[0]
        p = msg.pose.pose.position
        self.truth.append((t_ns, math.hypot(q_d[0] - p.x, q_d[1] - p.y)))

    def position_errors(self, start_ns, end_ns):
        return np.array([e for t, e in self.truth if start_ns <= t < end_ns])


def closed_loop(context, odom_link=None, command_link=None):
    params = node_parameters(parse_scenario(CIRCLE), "realtime")
    params["ct_controller"]["input_timeout"] = INPUT_TIMEOUT
    params["plant_sim"].update(command_timeout=COMMAND_TIMEOUT, duration=0.0)

    def link(name, topic_in, topic_out, message_type, extra):
        values = {"input_topic": topic_in, "output_topic": topic_out}
        values.update(message_type=message_type, seed=hash(name) % 1000, **(extra or {}))
        return LinkNode(name, context=context, parameter_overrides=overrides(values))

    nodes = {
        "odom_link": link("odom_link", "/odom_raw", "/odom", "nav_msgs/msg/Odometry", odom_link),
        "command_link": link(
            "command_link", "/cmd_raw", CMD, "std_msgs/msg/Float64MultiArray", command_link
        ),
        "plant_sim": PlantNode(
            context=context,
            parameter_overrides=overrides(params["plant_sim"]),
            cli_args=["--ros-args", "-r", "/odom:=/odom_raw"],
        ),
        "ct_controller": ControllerNode(
            context=context,
            parameter_overrides=overrides(params["ct_controller"]),
            cli_args=["--ros-args", "-r", f"{CMD}:=/cmd_raw"],
        ),
    }
    observer = Observer(context)
    nodes["path_publisher"] = PathPublisherNode(
        context=context, parameter_overrides=overrides(params["path_publisher"])
    )
    path = nodes["path_publisher"]
    observer.path = path
    # single-threaded: the observer's callbacks take message info (source timestamps), which
    # rclpy's EventsExecutor refuses
    executor = executor_with(context, [*nodes.values(), observer.node], kind="single")
    ctrl = nodes["ct_controller"]
    closed = spin_until(executor, lambda: ctrl.core.samples - ctrl.core.zero_samples > 10, 10.0)
    assert closed, "loop never closed"
    return nodes, observer, executor


def spin_for(executor, seconds):
    spin_until(executor, lambda: False, seconds)


def set_link(node, **values):
    results = node.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    assert all(r.successful for r in results), results


@pytest.mark.timeout(60)
def test_link_outages_give_zero_torque_in_time_and_control_resumes(ros_context):
    nodes, obs, executor = closed_loop(ros_context)
    plant, ctrl = nodes["plant_sim"], nodes["ct_controller"]
    spin_for(executor, 2.0)
    t0 = obs.now()
    spin_for(executor, 1.0)
    before = obs.position_errors(t0, obs.now())
    assert len(before) > 30 and before.max() < 0.05, "no good tracking to start from"

    # odometry cut: the controller's watchdog zeroes the command input_timeout after the last
    # odometry it got, and the plant applies those zeros
    set_link(nodes["odom_link"], drop_rate=1.0)
    cut = obs.now()
    spin_for(executor, 0.8)
    last_odom = max(t for t in obs.odom if t <= cut + int(SLACK * NS))
    zero_cmd = next(t for t, c in obs.commands if t > last_odom and c == (0.0, 0.0))
    odom_to_safe = (zero_cmd - last_odom) / NS
    # the nodes act at their ticks; on a loaded machine a tick can be late: its gap is measured
    tick = max_gap([t for t, _ in obs.commands], last_odom, zero_cmd)
    assert odom_to_safe <= INPUT_TIMEOUT + max(tick, T) + SLACK
    assert all(c == (0.0, 0.0) for t, c in obs.commands if t > zero_cmd)
    # the plant applies the zeros from its first tick after it took them
    applied = zero_cmd + int(
        (max(max_gap([t for t, _ in obs.efforts], zero_cmd, obs.now()), T) + SLACK) * NS
    )
    assert all(e == (0.0, 0.0) for t, e in obs.efforts if t > applied)
    assert ctrl.warnings.counts["input"] > 0
    set_link(nodes["odom_link"], drop_rate=0.0)
    restored = obs.now()
    spin_for(executor, 2.5)
    resumed = next(t for t, c in obs.commands if t > restored and c != (0.0, 0.0))
    tick = max_gap([t for t, _ in obs.commands], restored, resumed)
    assert (resumed - restored) / NS <= 2 * max(tick, T) + SLACK
    after_odom = obs.position_errors(restored + int(1.5 * NS), obs.now())
    dip_odom = obs.position_errors(cut, restored + int(1.5 * NS)).max()

    # command cut: the plant's own timeout zeroes the torque command_timeout after the last
    # command it got, while the controller goes on computing
    set_link(nodes["command_link"], drop_rate=1.0)
    cut = obs.now()
    spin_for(executor, 0.8)
    last_cmd = max(t for t, _ in obs.commands if t <= cut + int(SLACK * NS))
    zero_effort = next(t for t, e in obs.efforts if t > last_cmd and e == (0.0, 0.0))
    command_to_safe = (zero_effort - last_cmd) / NS
    tick = max_gap([t for t, _ in obs.efforts], last_cmd, zero_effort)
    assert command_to_safe <= COMMAND_TIMEOUT + max(tick, T) + SLACK
    assert all(e == (0.0, 0.0) for t, e in obs.efforts if t > zero_effort)
    assert plant.sim.timed_out(plant.sim.time_ns)
    set_link(nodes["command_link"], drop_rate=0.0)
    restored = obs.now()
    spin_for(executor, 2.5)
    back = next(t for t, e in obs.efforts if t > restored and e != (0.0, 0.0))
    tick = max_gap([t for t, _ in obs.efforts], restored, back)
    assert (back - restored) / NS <= 2 * max(tick, T) + SLACK
    after_cmd = obs.position_errors(restored + int(1.5 * NS), obs.now())
    dip_cmd = obs.position_errors(cut, restored + int(1.5 * NS)).max()
    print(
        f"\nodometry cut: safe torque {odom_to_safe * 1e3:.0f} ms after the last odometry, "
        f"worst error {dip_odom * 1e3:.1f} mm; command cut: safe torque "
        f"{command_to_safe * 1e3:.0f} ms after the last command, worst {dip_cmd * 1e3:.1f} mm; "
        f"before {before.max() * 1e3:.1f} mm, after {after_odom.max() * 1e3:.1f} / "
        f"{after_cmd.max() * 1e3:.1f} mm"
    )
    # graceful: the outage costs what coasting for the outage costs, and tracking comes back
    for after in (after_odom, after_cmd):
        assert len(after) > 30 and after.max() < 2 * max(before.max(), 0.005)
    executor.shutdown()


SWEEP = [  # (label, settings of both links)
    ("ideal link", {}),
    ("drop 20 %", {"drop_rate": 0.2}),
    ("drop 50 %", {"drop_rate": 0.5}),
    ("drop 80 %", {"drop_rate": 0.8}),
    ("delay 20 ms", {"delay": 0.02}),
    ("delay 50 ms", {"delay": 0.05}),
    ("delay 100 ms", {"delay": 0.1}),
    (
        "delay 20 ms + gaussian jitter 20 ms, drop/dup/reorder 10 %",
        {"delay": 0.02, "jitter": 0.02, "jitter_distribution": "gaussian", "drop_rate": 0.1}
        | {"duplicate_rate": 0.1, "reorder_rate": 0.1},
    ),
]
NEUTRAL = {"delay": 0.0, "jitter": 0.0, "drop_rate": 0.0, "duplicate_rate": 0.0}
NEUTRAL |= {"reorder_rate": 0.0, "jitter_distribution": "uniform"}
SETTLE, MEASURE = 1.0, 2.0  # s per segment


@pytest.mark.timeout(90)
def test_tracking_degrades_gracefully_with_drop_rate_and_delay(ros_context):
    """One running loop, the links reconfigured segment by segment; each row measured over the
    last MEASURE seconds of its segment. Both directions get the same settings."""
    nodes, obs, executor = closed_loop(ros_context)
    ctrl, plant = nodes["ct_controller"], nodes["plant_sim"]
    links = (nodes["odom_link"], nodes["command_link"])
    rows = []
    for label, settings in SWEEP:
        for link in links:
            set_link(link, **(NEUTRAL | settings))
        spin_for(executor, SETTLE)
        start, samples, zeros = obs.now(), ctrl.core.samples, ctrl.core.zero_samples
        backwards = ctrl.warnings.counts["odometry_backwards"]
        spin_for(executor, MEASURE)
        end = obs.now()
        errors = obs.position_errors(start, end)
        efforts = [e for t, e in obs.efforts if start <= t < end]
        rows.append(
            {
                "label": label,
                "rms_mm": 1e3 * float(np.sqrt(np.mean(errors**2))),
                "max_mm": 1e3 * float(errors.max()),
                "zero_torque_samples": (ctrl.core.zero_samples - zeros)
                / (ctrl.core.samples - samples),
                "plant_zero_effort": sum(e == (0.0, 0.0) for e in efforts) / len(efforts),
                "odometry_refused": ctrl.warnings.counts["odometry_backwards"] - backwards,
            }
        )
        commands = [c for t, c in obs.commands if start <= t < end]
        limit = plant.sim.model.max_wheel_torque
        assert all(math.isfinite(v) and abs(v) <= limit for c in commands for v in c)
    executor.shutdown()
    print(
        "\n| link (both directions) | true position error RMS / max [mm] | controller samples "
        "at zero torque | plant ticks at zero effort | odometry refused (older) |"
        "\n|---|---|---|---|---|"
    )
    for r in rows:
        print(
            f"| {r['label']} | {r['rms_mm']:.1f} / {r['max_mm']:.1f} | "
            f"{100 * r['zero_torque_samples']:.1f} % | {100 * r['plant_zero_effort']:.1f} % | "
            f"{r['odometry_refused']} |"
        )
    by = {r["label"]: r for r in rows}
    # graceful: no configuration of the sweep loses the path. The controller acts on
    # odometry at most input_timeout old and the plant holds a command at most
    # command_timeout, so the robot leads the reference by at most v times their sum, plus
    # what the 20 ms of the period and the law's transient add (2 cm)
    speed = CIRCLE["trajectory"]["speed"]
    bound_mm = 1e3 * (speed * (INPUT_TIMEOUT + COMMAND_TIMEOUT + T) + 0.02)
    assert all(r["max_mm"] < bound_mm for r in rows), rows
    # the watchdogs trip only when input_timeout / T = 10 odometry samples in a row are lost:
    # at a drop rate p that is the fraction p^10 of the samples (0.1 % at 50 %, 11 % at 80 %)
    for label in ("ideal link", "drop 20 %", "drop 50 %", "delay 100 ms"):
        assert by[label]["zero_torque_samples"] < 0.02, by[label]
    # How the error grows with delay and loss (the robot leads the reference by v times the
    # odometry's age at use) is asserted on the seeded virtual-time loop
    # (test_virtual_loop.py), where the ages are exact: here they include how late each
    # node runs on the machine, which no margin bounds on a loaded one.
    # reordered/duplicated odometry is older than what the controller has: refused, counted
    assert by[SWEEP[-1][0]]["odometry_refused"] > 0
    assert by["ideal link"]["odometry_refused"] == 0


@pytest.mark.timeout(60)
def test_link_executable_drops_what_its_seeded_core_drops(ros_context, processes):
    settings = {"drop_rate": 0.5, "delay": 0.01, "seed": 3}
    args = ["-r", "__node:=test_link", "-p", "input_topic:=/link_in", "-p"]
    args += ["output_topic:=/link_out", "-p", "message_type:=std_msgs/msg/Float64MultiArray"]
    for key, value in settings.items():
        args += ["-p", f"{key}:={value}"]
    processes.start("link", *args)
    node = Node("link_client", context=ros_context)
    pub = node.create_publisher(Float64MultiArray, "/link_in", 10)
    got = []
    node.create_subscription(Float64MultiArray, "/link_out", lambda m: got.append(m.data[0]), 1000)
    executor = executor_with(ros_context, [node])
    linked = lambda: pub.get_subscription_count() and node.count_publishers("/link_out")  # noqa: E731
    assert spin_until(executor, linked, 30.0), processes.log("link")
    spin_until(executor, lambda: False, 0.5)  # both directions of the match
    count = 300
    for i in range(count):
        pub.publish(Float64MultiArray(data=[float(i)]))
        time.sleep(0.003)  # the link's reliable depth 10 is never overrun
    spin_until(executor, lambda: False, 1.0)
    core = LinkCore(LinkSettings(drop_rate=0.5, delay=0.01), seed=3)
    for i in range(count):
        core.offer(float(i), 0)
    assert got == core.release(10**18)  # the same messages pass, in order
    assert abs(len(got) - count / 2) <= 4.5 * math.sqrt(count / 4)
    executor.shutdown()
