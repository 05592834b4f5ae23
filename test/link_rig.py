"""The realtime link rig: plant, controller and path publisher in-process, a ``lossy_link`` node in
each direction, and an observer of the true tracking error (test/system/test_faults_links.py,
bench/bench_latency.py).

plant_sim publishes /odom_raw -> odom link -> /odom -> ct_controller, which publishes /cmd_raw ->
command link -> /wheel_effort_controller/commands -> plant_sim. The true error is the plant's
own state (/odom_raw, before the link) against the analytic reference at the same stamp.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
from nav_msgs.msg import Odometry
from nodes_harness import executor_with, overrides, spin_until
from process_harness import sent
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from wmr_controller.nodes.controller_node import ControllerNode
from wmr_controller.nodes.link_node import LinkNode
from wmr_controller.nodes.messages import stamp_to_ns
from wmr_controller.nodes.path_publisher_node import PathPublisherNode
from wmr_controller.sim.scenario import Scenario, parse_scenario
from wmr_controller.study.latency_rig import CIRCLE, TIMEOUT, T  # noqa: F401 (T for the tests)
from wmr_controller.tools.scenario_params import node_parameters
from wmr_sim.plant_node import PlantNode

NS = 1_000_000_000
INPUT_TIMEOUT = COMMAND_TIMEOUT = TIMEOUT  # the virtual rig's (study/latency_rig.py)
CMD = "/wheel_effort_controller/commands"
NEUTRAL = {"delay": 0.0, "jitter": 0.0, "drop_rate": 0.0, "duplicate_rate": 0.0}
NEUTRAL |= {"reorder_rate": 0.0, "jitter_distribution": "uniform"}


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
        trajectory, origin_ns = self.path.trajectory, self.path.origin_ns
        t_ns = stamp_to_ns(msg.header.stamp)
        q_d = trajectory.evaluate((t_ns - origin_ns) / NS)[0]
        p = msg.pose.pose.position
        self.truth.append((t_ns, math.hypot(q_d[0] - p.x, q_d[1] - p.y)))

    def position_errors(self, start_ns, end_ns):
        return np.array([e for t, e in self.truth if start_ns <= t < end_ns])


def closed_loop(context, odom_link=None, command_link=None, scenario=None, controller=None):
    """The rig on ``scenario`` (a Scenario or its mapping; default the circle), running and
    closed: {name: node}, the observer, the executor. ``controller``: ct_controller parameter
    overrides."""
    scenario = scenario or CIRCLE
    if not isinstance(scenario, Scenario):
        scenario = parse_scenario(scenario)
    params = node_parameters(scenario, "realtime")
    params["ct_controller"]["input_timeout"] = INPUT_TIMEOUT
    params["ct_controller"].update(controller or {})
    params["plant_sim"].update(command_timeout=COMMAND_TIMEOUT, duration=0.0)

    def link(name, topic_in, topic_out, message_type, extra):
        values = {"input_topic": topic_in, "output_topic": topic_out}
        values.update(
            message_type=message_type, seed=zlib.crc32(name.encode()) % 1000, **(extra or {})
        )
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


def spin_through(executor, observer, t_ns, timeout=30.0) -> int:
    """Spin until the observer has the plant's state stamped ``t_ns`` or later (on a loaded
    machine a wall-clock spin can end before the callbacks of its last second ran); t_ns."""
    seen = lambda: observer.truth and observer.truth[-1][0] >= t_ns  # noqa: E731
    assert spin_until(executor, seen, timeout), "the plant's odometry stopped arriving"
    return t_ns


def set_params(node, **values):
    results = node.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    assert all(r.successful for r in results), results


set_link = set_params


def measure(nodes, obs, executor, settle, seconds):
    """Spin ``settle`` s, then measure over ``seconds``: the true error and the counts. The
    gaps cover the whole segment (a stall in the settling also moves the robot off the path);
    a segment in which the plant published nothing has infinite gaps and errors."""
    ctrl = nodes["ct_controller"]
    segment_start, ticks = obs.now(), len(ctrl.stats.intervals)
    ctrl.core.odometry_arrival_age_max_ns = 0  # a running max: this segment's from here
    spin_for(executor, settle)
    start, samples, zeros = obs.now(), ctrl.core.samples, ctrl.core.zero_samples
    backwards = ctrl.warnings.counts["odometry_backwards"]
    spin_for(executor, seconds)
    end = obs.now()
    errors = obs.position_errors(start, end)
    efforts = [e for t, e in obs.efforts if start <= t < end]
    plant_stamps = [t for t, _ in obs.truth if segment_start <= t < end]
    plant_ticks = np.diff(plant_stamps) / NS
    starved = len(errors) < 2
    return {
        # how late the nodes ran (a loaded machine): the longest gaps between their ticks [ms]
        "controller_gap_max_ms": 1e3 * max(ctrl.stats.intervals[ticks:], default=math.inf),
        "plant_gap_max_ms": math.inf if starved else 1e3 * float(plant_ticks.max()),
        "plant_stamps_ns": plant_stamps,  # of its odometry, before the link
        # the age of each odometry when the controller took it: link delay, transport, and
        # how late the link and the controller's callback ran
        "odometry_arrival_age_max_ms": 1e-6 * ctrl.core.odometry_arrival_age_max_ns,
        "rms_mm": math.inf if starved else 1e3 * float(np.sqrt(np.mean(errors**2))),
        "max_mm": math.inf if starved else 1e3 * float(errors.max()),
        "zero_torque_samples": (ctrl.core.zero_samples - zeros)
        / max(1, ctrl.core.samples - samples),
        "samples": ctrl.core.samples - samples,
        "plant_zero_effort": sum(e == (0.0, 0.0) for e in efforts) / max(1, len(efforts)),
        "odometry_refused": ctrl.warnings.counts["odometry_backwards"] - backwards,
        "start_ns": start,
        "end_ns": end,
    }
