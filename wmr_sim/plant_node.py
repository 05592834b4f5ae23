"""``plant_sim``: integrates Bearcat III under the latest wheel-effort command.

Subscribes /wheel_effort_controller/commands (std_msgs/Float64MultiArray [left, right] N m) and,
in lockstep, /lockstep/ack; publishes /odom (nav_msgs/Odometry of the CG, twist in base_link),
/joint_states (the two wheels: angle, rate, applied effort) and, in ``fast`` and ``lockstep``,
/clock. Robot time starts once every participant is ready (wmr_sim/plant.py, ``Lockstep``).

Clock modes: ``realtime`` (wall clock), ``fast`` (own sim clock at real_time_factor), and
``lockstep``: publish /odom and /clock at t_k, wait for the controller's answer and every
participant, hold the command over [t_k, t_k + T), advance, repeat. Lockstep is deterministic.
In realtime and fast a command labelled ``<node>@<t ns>`` is checked against that stamp
(``command_stamps``; wmr_sim/plant.py): too old on arrival, or not newer than its sender's last,
it is refused and counted.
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
from wmr_controller.common.angles import yaw_quaternion
from wmr_controller.common.constants import NS
from wmr_controller.common.topics import parse_command_label
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameters
from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.qos import contract_qos, publishers_on, readers_unmatched
from wmr_controller.nodes.ros_params import DeclaredParameters, declaring
from wmr_controller.runtime.lockstep import READY
from wmr_controller.runtime.tick_stats import COMMAND_AGE_LOG, ROUND_TRIP_LOG, LatencyStats
from wmr_controller.runtime.warnings import ThrottledWarnings
from wmr_controller.wire.cdr import (
    CdrError,
    JointStateWriter,
    OdometryWriter,
    clock_cdr,
    read_command,
    read_time_reference,
)
from wmr_sim.plant import UNNAMED, Lockstep, PlantSimulator, rival_publishers
from wmr_sim.plant_params import STATE_UNITS, plant_spec

WATCH_PERIOD = 0.05  # s of wall time between checks of the start, the stalls, the graph
GRAPH_PERIOD = 1.0  # s of wall time between looks at who publishes commands
STALL_WARNING = 1.0  # s of waiting before the first "waiting for" warning


class PlantNode(Node):
    spec = staticmethod(plant_spec)

    def __init__(self, **kwargs):
        super().__init__("plant_sim", **declaring(kwargs))
        self.params = DeclaredParameters(self, plant_spec())
        v = self.params.values
        state = RobotState(*(v[f"initial_state.{n}"] for n in STATE_UNITS))
        self.mode = v["clock_mode"]
        self.period_ns = int(round(v["publish_period"] * NS))
        self.controller = v["lockstep.controller"]
        # a recording participant reads all we publish, matched, before t = 0 (nothing lost)
        recorder = v["lockstep.recorder"]
        self.readers = (recorder,) if recorder in v["lockstep.participants"] else ()
        self.sim = PlantSimulator(
            DiffDriveModel(robot_from_parameters(v)),
            state,
            v["integration_step"],
            v["command_timeout"],
        )
        self.handshake = Lockstep(
            self.controller,
            tuple(v["lockstep.participants"]),
            v["lockstep.timeout"],
            v["lockstep.start_timeout"],
            v["lockstep_settle"],
            # the recorder does not affect the result: it may lag (plant_params.RECORDER_LAG)
            lag={v["lockstep.recorder"]: v["lockstep.recorder_lag"] * self.period_ns},
        )
        self.warnings = ThrottledWarnings(self.get_logger())
        self._created = time.monotonic()
        self.started = False
        self.finished = False
        self.done = Future()  # completes when the run ends (duration reached, or failed)
        self.exit_code = 0
        self.failure: str | None = None
        self.samples_published = 0
        self._command_sources: dict[str, float] = {}  # realtime: source -> wall time last seen
        # lockstep: an /odom's publication to the taking of the command answering it, what
        # robot time waits for on the controller (rclpy's EventsExecutor gives no message info,
        # so not the command's source time: this round trip bounds that latency from above)
        self.round_trip = LatencyStats()
        self.command_age = LatencyStats()  # realtime: each stamped command's, when taken
        self._odom_sent_ns = 0
        # published as CDR bytes (wire/cdr.py): rclpy's conversions are most of a sample's cost
        self._odom = OdometryWriter(v["odom_frame"], v["base_frame"])
        self._joints = JointStateWriter("", [v["left_wheel_joint"], v["right_wheel_joint"]])
        self.odom_pub = self.create_publisher(Odometry, topics.ODOM, 10)
        self.joint_pub = self.create_publisher(JointState, topics.JOINT_STATES, 10)
        self.clock_pub = (
            self.create_publisher(ClockMsg, topics.CLOCK, 10) if self.mode != "realtime" else None
        )
        self.command_sub = self.create_subscription(
            Float64MultiArray, topics.WHEEL_COMMANDS, self._on_command, 10, raw=True
        )
        self.create_subscription(
            TimeReference,
            topics.LOCKSTEP_ACK,
            self._on_ack,
            contract_qos(topics.LOCKSTEP_ACK),
            raw=True,
        )
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(WATCH_PERIOD, self._watch, clock=wall)
        self.create_timer(GRAPH_PERIOD, self._watch_graph, clock=wall)
        self.timer = None  # the fast / realtime tick, created when robot time starts
        self.get_logger().info(
            f"{self.mode} clock, step {v['integration_step']} s, "
            f"odometry every {v['publish_period']} s"
        )

    # ---- inputs ----------------------------------------------------------------------------
    def _on_command(self, data: bytes):
        """A std_msgs/Float64MultiArray, as CDR: its first dimension's label and the data."""
        try:
            label, values = read_command(data)
        except CdrError as exc:
            self.warnings.warn("bad_command", f"command refused: not a Float64MultiArray: {exc}")
            return
        if self.mode == "lockstep":
            self._on_lockstep_command(values, label)
            return
        now = self.get_clock().now().nanoseconds if self.mode == "realtime" else self.sim.time_ns
        if self.mode == "realtime" and self.started:
            self.sim.advance_to(now)  # the old command held up to this instant
        elif self.mode == "realtime":
            self.sim.time_ns = now  # robot time has not started: the robot does not move
        source, stamp_ns = parse_command_label(label)
        self._note_source(source)
        if not self.params.values["command_stamps"]:
            stamp_ns = None
        reason = self.sim.set_command(values, now, source, stamp_ns)
        if reason is None and stamp_ns is not None and self.mode == "realtime":
            self.command_age.add(stamp_ns, now)
        elif reason and self.sim.check_command(values):
            self.warnings.warn("bad_command", f"command refused: {reason}")
        elif reason:  # late or out of order (PlantSimulator.check_stamp)
            self.warnings.warn("stale_command", f"command refused: {reason}", source)

    def _on_lockstep_command(self, values, label: str):
        taken_ns = time.monotonic_ns()
        refused_from = self.handshake.command(label)
        if refused_from is not None:
            self.warnings.warn(
                "foreign_command",
                f"lockstep: refused a command from {refused_from}: not {self.controller}'s "
                "answer to the current sample",
                refused_from,
            )
            return
        self.round_trip.add(self._odom_sent_ns, taken_ns)
        if self.sim.set_command(values, self.sim.time_ns):
            self.warnings.warn("bad_command", "command refused: malformed (zero torque)")
            self.sim.drop_command()  # the controller answered, badly: this sample gets zero
        self._step_when_complete()

    def _on_ack(self, data: bytes):
        """A sensor_msgs/TimeReference, as CDR (nodes/lockstep.py: the participants' side)."""
        try:
            _, kind, allowed, source = read_time_reference(data)
        except CdrError as exc:
            self.warnings.warn("bad_ack", f"{topics.LOCKSTEP_ACK}: refused: {exc}")
            return
        if kind == READY:
            self.handshake.participant_ready(source, allowed)
        else:
            self.handshake.acknowledged(source, allowed)
            if self.mode == "lockstep":
                self._step_when_complete()

    def _note_source(self, source: str):
        """Realtime and fast take any publisher's command, as ros2_control does; two
        publishing at once is worth a warning (the last one wins each time)."""
        source = source or "an unlabelled publisher"
        now = time.monotonic()
        others = [s for s, t in self._command_sources.items() if s != source and now - t < 1.0]
        self._command_sources[source] = now
        if others:
            self.warnings.warn(
                "two_command_sources",
                f"commands from {source} and {others[0]} at once: each overrides the other",
                "/".join(sorted((source, others[0]))),
            )

    # ---- time ------------------------------------------------------------------------------
    def _watch(self):
        if self.finished:
            return
        now = time.monotonic()
        if not self.started:
            if self.mode != "lockstep":  # robot time does not wait for them later
                # on the graph is enough unless a recorder takes part: then it is enough for the
                # recorder only (it reads ours, matched: below), and the others say "ready"
                # once it reads what they write (nodes/lockstep.py StartAnnouncer)
                present = set(self.get_node_names())
                for name in self.handshake.not_ready():
                    if name in present and (not self.readers or name in self.readers):
                        self.handshake.participant_ready(name)
            readers = self.odom_pub.get_subscription_count()
            need = self.params.values["min_odom_subscribers"]
            commanders = publishers_on(self, topics.WHEEL_COMMANDS)
            own = [p for p in (self.odom_pub, self.joint_pub, self.clock_pub) if p is not None]
            unread = readers_unmatched(self, own, self.readers)
            if self.handshake.start_due(now, readers >= need and commanders >= 1 and not unread):
                self._start()
            elif self.handshake.start_overdue(now):
                waiting = list(self.handshake.not_ready()) + unread
                if readers < need:
                    topic = self.odom_pub.topic_name
                    waiting.append(f"{need} matched subscribers on {topic} ({readers} so far)")
                if commanders < 1:
                    waiting.append(f"a publisher of {self.command_sub.topic_name}")
                self._fail(f"{self.mode}: never got ready: {', '.join(waiting)} (start_timeout)")
            return
        if self.mode == "lockstep":
            stall = self.handshake.stall(now)
            if stall and stall.final:
                self._fail(stall.text())
            elif stall and stall.waited > STALL_WARNING:
                self.warnings.warn("lockstep_stall", stall.text(), ",".join(stall.missing))

    def _watch_graph(self):
        """Who else publishes on the plant's topics, as remapped (each endpoint's own name)."""
        commands = self.command_sub.topic_name
        commanders = self.get_publishers_info_by_topic(commands)
        others = sorted(
            {
                f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                for info in commanders
                if info.node_name not in (self.controller, UNNAMED)  # UNNAMED: see rival_publishers
            }
        )
        if others:
            self.warnings.warn(
                "foreign_publishers",
                f"{commands} also has publishers {', '.join(others)}"
                + (" (refused in lockstep)" if self.mode == "lockstep" else ""),
                ",".join(others),
            )
        own = self.get_name()
        allowed = {self.odom_pub.topic_name: {own}}
        if self.clock_pub is not None:
            allowed[self.clock_pub.topic_name] = {own}
        if self.mode == "lockstep":  # the loop's reference comes from its path publisher only
            allowed[topics.DESIRED_TRAJECTORY] = set(self.handshake.allowing()) | {own}
        for topic, owners in allowed.items():
            publishers = self.get_publishers_info_by_topic(topic)
            rivals = rival_publishers([i.node_name for i in publishers], owners)
            if rivals and self.mode == "lockstep" and not self.finished:
                self._fail(
                    f"lockstep: {', '.join(rivals)} also publishes {topic}: another run on this "
                    "ROS_DOMAIN_ID would corrupt this one"
                )
                return
            if rivals:
                self.warnings.warn(
                    "rival_publishers", f"{', '.join(rivals)} also publishes {topic}", topic
                )
        if self.mode == "lockstep" and self.started and not self.finished:
            controllers = [i for i in commanders if i.node_name == self.controller]
            if len(controllers) > 1:
                self._fail(
                    f"lockstep: {len(controllers)} nodes named {self.controller} publish "
                    "commands: a configuration error (one controller per loop)"
                )

    def _start(self):
        self._watch_graph()  # who else publishes commands, odometry or /clock: said at t = 0
        if self.finished:
            return
        self.started = True
        v = self.params.values
        self.get_logger().info(
            f"robot time starts: {len(self.handshake.participants)} participants ready, "
            f"{time.monotonic() - self._created:.2f} s after start-up"
        )
        if self.mode == "realtime":
            self.sim.time_ns = self.get_clock().now().nanoseconds
        self.start_ns = self.sim.time_ns
        if self.mode == "fast":
            period = v["publish_period"] / v["real_time_factor"]
            self.timer = self.create_timer(
                period, self._fast_tick, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )
        elif self.mode == "realtime":
            self.timer = self.create_timer(v["publish_period"], self._realtime_tick)
        self._publish()  # t = 0, the initial state

    def _fast_tick(self):
        if not self.finished:
            self._step()

    def _realtime_tick(self):
        if not self.finished:
            self.sim.advance_to(self.get_clock().now().nanoseconds)
            self._publish()

    def _step_when_complete(self):
        if self.started and not self.finished and self.handshake.complete():
            if self._duration_reached():
                self._finish()
            else:
                self._step()

    def _step(self):
        self.sim.advance_to(self.sim.time_ns + self.period_ns)
        self._publish()

    def _duration_reached(self) -> bool:
        duration = self.params.values["duration"]
        return duration > 0.0 and self.sim.time_ns - self.start_ns >= int(round(duration * NS))

    def _publish(self):
        """/odom first (the controller answers it), then /clock and /joint_states (only when
        someone subscribes), each as CDR bytes written here (wire/cdr.py): this is the
        lockstep critical path."""
        t_ns = self.sim.time_ns
        x, y, theta, v, omega, phi_left, phi_right = self.sim.plant.values
        model = self.sim.model
        if self.mode == "lockstep":  # after the last sample every participant is waited for
            self.handshake.published(t_ns, time.monotonic(), self._duration_reached())
        vx, vy, wz = model.body_twist(v, omega)
        odom = self._odom.encode(
            t_ns, (x, y, 0.0), yaw_quaternion(theta), (vx, vy, 0.0), (0.0, 0.0, wz)
        )
        self._odom_sent_ns = time.monotonic_ns()
        self.odom_pub.publish(odom)
        # /clock and /joint_states are volatile: with no matched reader (the writer's count,
        # read each time, ~1 us) a publish reaches nobody, so the message is not even built
        if self.clock_pub is not None and self.clock_pub.get_subscription_count():
            self.clock_pub.publish(clock_cdr(t_ns))
        if self.joint_pub.get_subscription_count():
            self.joint_pub.publish(
                self._joints.encode(
                    t_ns,
                    (phi_left, phi_right),
                    model.wheel_rates(v, omega),
                    self.sim.applied_command(t_ns),
                )
            )
        self.samples_published += 1
        if self.mode != "lockstep" and self._duration_reached():
            self._finish()

    def _finish(self):
        self.finished = True
        if self.timer is not None:
            self.timer.cancel()
        self.get_logger().info(f"finished at t = {(self.sim.time_ns - self.start_ns) / NS:.3f} s")
        for kind, stats in ((ROUND_TRIP_LOG, self.round_trip), (COMMAND_AGE_LOG, self.command_age)):
            if stats.values_s:
                self.get_logger().info(f"{kind} {stats.text()}")
        if self.sim.stale:
            self.get_logger().warning(
                "refused stamped commands, late or out of order: "
                + ", ".join(f"{n} from {who}" for who, n in sorted(self.sim.stale.items()))
            )
        refused = self.handshake.refused
        if refused:
            self.get_logger().warning(
                "lockstep: refused commands: "
                + ", ".join(f"{n} from {who}" for who, n in sorted(refused.items()))
            )
        self.done.set_result(self.sim.time_ns)

    def _fail(self, reason: str):
        self.failure, self.exit_code = reason, 3
        self.get_logger().error(reason)
        self.finished = True
        if self.timer is not None:
            self.timer.cancel()
        self.done.set_result(None)


def main(args=None):
    return run_node(PlantNode, args)


if __name__ == "__main__":
    sys.exit(main())
