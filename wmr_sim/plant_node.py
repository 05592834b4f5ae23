"""``plant_sim``: integrates Bearcat III under the latest wheel-effort command.

Subscribes /wheel_effort_controller/commands (std_msgs/Float64MultiArray [left, right] N m) and,
in lockstep, /lockstep/ack; publishes /odom (nav_msgs/Odometry of the CG, twist in base_link),
/joint_states (the two wheels: angle, rate, applied effort) and, in ``fast`` and ``lockstep``,
/clock. Clock modes, the start of robot time, the rival publishers, step, duration and the
report: wmr_sim/plant_loop.py (``PlantLoop``); the simulator and the lockstep handshake:
wmr_sim/plant.py. This shell declares, wires and calls.
"""

from __future__ import annotations

import sys
import time

from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64MultiArray

from wmr_controller.common import topics
from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.qos import contract_qos, publishers_on, readers_unmatched
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.runtime.warnings import ThrottledWarnings
from wmr_controller.wire.cdr import (
    CdrError,
    JointStateWriter,
    OdometryWriter,
    clock_cdr,
    read_command,
    read_time_reference,
)
from wmr_sim.plant_loop import START, End, Note, PlantLoop, RivalGraph, Sample, StartGraph
from wmr_sim.plant_params import plant_spec

WATCH_PERIOD = 0.05  # s of wall time between checks of the start, the stalls, the graph
GRAPH_PERIOD = 1.0  # s of wall time between looks at who publishes commands


def _of_core(name: str) -> property:
    return property(lambda self: getattr(self.core, name))


class PlantNode(Node):
    spec = staticmethod(plant_spec)
    # what tests and run_node read of the run
    started, finished, failure, exit_code = map(
        _of_core, ("started", "finished", "failure", "exit_code")
    )
    samples_published, round_trip, command_age = map(
        _of_core, ("samples_published", "round_trip", "command_age")
    )

    def __init__(self, **kwargs):
        super().__init__("plant_sim", **kwargs)
        self.params = DeclaredParameters(self, plant_spec())
        v = self.params.values
        self.core = PlantLoop(v, lambda: self.get_clock().now().nanoseconds, time.monotonic_ns)
        self.sim, self.handshake = self.core.sim, self.core.handshake
        self.params.on_change(lambda _: self.core.configure(self.params.values))
        self.warnings = ThrottledWarnings(self.get_logger())
        self.done = Future()  # completes when the run ends (duration reached, or failed)
        # published as CDR bytes (wire/cdr.py): rclpy's conversions are most of a sample's cost
        self._odom = OdometryWriter(v["odom_frame"], v["base_frame"])
        self._joints = JointStateWriter("", [v["left_wheel_joint"], v["right_wheel_joint"]])
        self.odom_pub = self.create_publisher(Odometry, topics.ODOM, 10)
        self.joint_pub = self.create_publisher(JointState, topics.JOINT_STATES, 10)
        self.clock_pub = None
        if self.core.mode != "realtime":
            self.clock_pub = self.create_publisher(ClockMsg, topics.CLOCK, 10)
        self.command_sub = self.create_subscription(
            Float64MultiArray, topics.WHEEL_COMMANDS, self._on_command, 10, raw=True
        )
        ack_qos = contract_qos(topics.LOCKSTEP_ACK)
        self.create_subscription(
            TimeReference, topics.LOCKSTEP_ACK, self._on_ack, ack_qos, raw=True
        )
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(WATCH_PERIOD, self._watch, clock=self._steady)
        self.create_timer(GRAPH_PERIOD, self._watch_graph, clock=self._steady)
        self.timer = None  # the fast / realtime tick, created when robot time starts
        self.get_logger().info(
            f"{self.core.mode} clock, step {v['integration_step']} s, "
            f"odometry every {v['sample_period']} s"
        )

    # ---- what the core asks for ------------------------------------------------------------
    def _do(self, items) -> None:
        for item in items:
            if isinstance(item, Sample):
                self._publish(item)
            elif isinstance(item, Note):
                self.warnings.warn(item.kind, item.text, item.cause)
            elif isinstance(item, End):
                self._end(item)
            elif item == START:
                self._start()

    def _publish(self, sample: Sample):
        """/odom first (the controller answers it), then /clock and /joint_states (only when
        someone subscribes), each as CDR bytes written here (wire/cdr.py): this is the
        lockstep critical path."""
        t_ns, (x, y, *_), (vx, vy, wz) = sample.t_ns, sample.state, sample.twist
        odom = self._odom.encode(
            t_ns, (x, y, 0.0), sample.orientation, (vx, vy, 0.0), (0.0, 0.0, wz)
        )
        self.core.odom_sent()
        self.odom_pub.publish(odom)
        # /clock and /joint_states are volatile: with no matched reader (the writer's count,
        # read each time, ~1 us) a publish reaches nobody, so the message is not even built
        if self.clock_pub is not None and self.clock_pub.get_subscription_count():
            self.clock_pub.publish(clock_cdr(t_ns))
        if self.joint_pub.get_subscription_count():
            self.joint_pub.publish(self._joints.encode(t_ns, *self.core.joints(sample)))

    def _start(self):
        self._watch_graph()  # who else publishes commands, odometry or /clock: said at t = 0
        if self.core.finished:
            return
        samples = self.core.start()
        self.get_logger().info(self.core.start_text())
        period = self.core.tick_period
        if period is not None:  # fast: on wall time; realtime: on the node's (wall) ROS clock
            clock = self._steady if self.core.mode == "fast" else None
            self.timer = self.create_timer(period, self._tick, clock=clock)
        self._do(samples)  # t = 0, the initial state

    def _tick(self):
        self._do(self.core.tick())

    def _end(self, end: End):
        if self.timer is not None:
            self.timer.cancel()
        log = self.get_logger()  # one call site per severity (rclpy's logger insists)
        for level, text in end.lines:
            if level == "error":
                log.error(text)
            elif level == "warning":
                log.warning(text)
            else:
                log.info(text)
        if not self.done.done():
            self.done.set_result(end.result)

    # ---- inputs ----------------------------------------------------------------------------
    def _on_command(self, data: bytes):
        """A std_msgs/Float64MultiArray, as CDR: its first dimension's label and the data."""
        try:
            label, values = read_command(data)
        except CdrError as exc:
            self.warnings.warn("bad_command", f"command refused: not a Float64MultiArray: {exc}")
            return
        self._do(self.core.command(label, values))

    def _on_ack(self, data: bytes):
        """A sensor_msgs/TimeReference, as CDR (nodes/lockstep.py: the participants' side)."""
        try:
            _, kind, allowed, source = read_time_reference(data)
        except CdrError as exc:
            self.warnings.warn("bad_ack", f"{topics.LOCKSTEP_ACK}: refused: {exc}")
            return
        self._do(self.core.ack(kind, source, allowed))

    # ---- the graph -------------------------------------------------------------------------
    def _watch(self):
        if self.core.started or self.core.finished:
            self._do(self.core.watch_run())
            return
        own = [p for p in (self.odom_pub, self.joint_pub, self.clock_pub) if p is not None]
        graph = StartGraph(
            frozenset(self.get_node_names()),
            self.odom_pub.get_subscription_count(),
            publishers_on(self, topics.WHEEL_COMMANDS),
            tuple(readers_unmatched(self, own, self.core.readers)),
            self.odom_pub.topic_name,
            self.command_sub.topic_name,
        )
        self._do(self.core.watch_start(graph))

    def _watch_graph(self):
        """Who else publishes on the plant's topics, as remapped (each endpoint's own name)."""
        commands = self.command_sub.topic_name
        clock = self.clock_pub.topic_name if self.clock_pub is not None else None
        owners = self.core.owners(self.get_name(), self.odom_pub.topic_name, clock)
        publishers = {
            t: tuple(i.node_name for i in self.get_publishers_info_by_topic(t)) for t in owners
        }
        commanders = tuple(
            (i.node_namespace, i.node_name) for i in self.get_publishers_info_by_topic(commands)
        )
        self._do(self.core.judge_graph(RivalGraph(commands, commanders, publishers, owners)))


def main(args=None):
    return run_node(PlantNode, args)


if __name__ == "__main__":
    sys.exit(main())
