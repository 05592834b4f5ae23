"""``plant_sim``: integrates Bearcat III under the latest wheel-effort command.

Subscribes /wheel_effort_controller/commands (std_msgs/Float64MultiArray [left, right] N m);
publishes /odom (nav_msgs/Odometry of the CG, twist in base_link), /joint_states (the two
wheels: angle, rate, applied effort) and, in ``fast`` and ``lockstep``, /clock.

Clock modes: ``realtime`` (wall clock), ``fast`` (own sim clock at real_time_factor), and
``lockstep``: publish /clock and /odom at t_k, wait for the command that answers it, hold it
over [t_k, t_k + publish_period), advance, repeat. Lockstep is deterministic.
"""

from __future__ import annotations

import sys
import time

from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.messages import ns_to_stamp, yaw_to_quaternion
from wmr_controller.nodes.ros_params import Param, declare, robot_params
from wmr_controller.runtime.warnings import ThrottledWarnings
from wmr_sim.integrator import RobotState
from wmr_sim.model import DiffDriveModel, RobotParameters
from wmr_sim.plant import NS, PlantSimulator
from wmr_sim.robot_file import robot_from_parameter_file

CLOCK_MODES = ("realtime", "fast", "lockstep")


def plant_params() -> list[Param]:
    params = [
        Param(
            "clock_mode",
            "realtime",
            "realtime: wall clock; fast: own /clock at "
            "real_time_factor; lockstep: advance one period per command.",
            choices=CLOCK_MODES,
            read_only=True,
        ),
        Param("integration_step", 0.001, "RK4 step [s].", 1e-6, 0.1, read_only=True),
        Param(
            "publish_period",
            0.02,
            "Odometry period; in lockstep the sample period T [s].",
            1e-4,
            10.0,
            read_only=True,
        ),
        Param("real_time_factor", 10.0, "Sim seconds per wall second in fast mode.", 1e-3, 1e4),
        Param(
            "command_timeout",
            0.5,
            "Zero torque after this long without a valid command [s].",
            1e-3,
            60.0,
        ),
        Param("duration", 0.0, "Stop after this much robot time, 0 for never [s].", 0.0, 1e7),
        Param(
            "min_odom_subscribers",
            1,
            "Lockstep starts once /odom has this many subscribers (2 with a recorder).",
            0,
            100,
        ),
        Param(
            "lockstep_settle",
            0.3,
            "Lockstep: wall time between seeing the subscribers and "
            "publishing t = 0, for discovery to complete on their side [s].",
            0.0,
            60.0,
        ),
        Param("odom_frame", "odom", "Odometry frame id."),
        Param("base_frame", "base_link", "Body frame id (at the CG)."),
        Param("left_wheel_joint", "left_wheel_joint", "Joint name of the left wheel."),
        Param("right_wheel_joint", "right_wheel_joint", "Joint name of the right wheel."),
    ]
    for name in ("x", "y", "theta", "v", "omega"):
        unit = {"x": "m", "y": "m", "theta": "rad", "v": "m/s", "omega": "rad/s"}[name]
        params.append(
            Param(
                f"initial_state.{name}", 0.0, f"Initial {name} of the CG [{unit}].", read_only=True
            )
        )
    return params + robot_params(robot_from_parameter_file())


class PlantNode(Node):
    def __init__(self, **kwargs):
        super().__init__("plant_sim", **kwargs)
        v = declare(self, plant_params())
        self.values = v
        robot = RobotParameters.from_mapping(
            {k.split(".", 1)[1]: x for k, x in v.items() if k.startswith("robot.")}
        )
        state = RobotState(*(v[f"initial_state.{n}"] for n in ("x", "y", "theta", "v", "omega")))
        self.mode = v["clock_mode"]
        self.period_ns = int(round(v["publish_period"] * NS))
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        start = 0 if self.mode != "realtime" else self.get_clock().now().nanoseconds
        self.start_ns = start
        self.sim = PlantSimulator(
            DiffDriveModel(robot), state, v["integration_step"], v["command_timeout"], start
        )
        self.warnings = ThrottledWarnings(self.get_logger())
        self.finished = False
        self.done = Future()  # completes when ``duration`` of sim time has run
        self.exit_code = 0
        self.samples_published = 0
        self._odom = Odometry()
        self._odom.header.frame_id = v["odom_frame"]
        self._odom.child_frame_id = v["base_frame"]
        self._joints = JointState(name=[v["left_wheel_joint"], v["right_wheel_joint"]])
        self.odom_pub = self.create_publisher(Odometry, "/odom", 10)
        self.joint_pub = self.create_publisher(JointState, "/joint_states", 10)
        self.clock_pub = (
            self.create_publisher(ClockMsg, "/clock", 10) if self.mode != "realtime" else None
        )
        self.create_subscription(
            Float64MultiArray, "/wheel_effort_controller/commands", self._on_command, 10
        )
        self._waiting = False  # lockstep: published t_k, waiting for its command
        self._waiting_since = 0.0
        self._ready_since = None
        if self.mode == "lockstep":
            self.timer = self.create_timer(0.05, self._lockstep_watch, clock=self.wall)
        elif self.mode == "fast":
            self.timer = self.create_timer(
                v["publish_period"] / v["real_time_factor"], self._fast_tick, clock=self.wall
            )
        else:
            self.timer = self.create_timer(v["publish_period"], self._realtime_tick)
        self.get_logger().info(
            f"{self.mode} clock, step {v['integration_step']} s, "
            f"odometry every {v['publish_period']} s"
        )

    # ---- commands --------------------------------------------------------------------------
    def _on_command(self, msg: Float64MultiArray):
        now = self.sim.time_ns if self.mode != "realtime" else self.get_clock().now().nanoseconds
        if self.mode == "realtime":
            self.sim.advance_to(now)  # the old command held up to this instant
        reason = self.sim.set_command(list(msg.data), now)
        if reason:
            self.warnings.warn("bad_command", f"command refused: {reason}")
        if self.mode == "lockstep" and self._waiting:
            if reason:  # the controller answered, badly: this sample gets zero torque
                self.sim.command_ns = None
            self._waiting = False
            self._step(self.period_ns)

    # ---- clock modes -----------------------------------------------------------------------
    def _lockstep_watch(self):
        if self.finished:
            return
        if not self._waiting and self.samples_published == 0:
            ready = (
                self.odom_pub.get_subscription_count() >= self.values["min_odom_subscribers"]
                and self.count_publishers("/wheel_effort_controller/commands") >= 1
            )
            if ready and self._ready_since is None:
                self._ready_since = time.monotonic()
            # DDS matches each side separately: give the subscribers a moment to match us
            if ready and time.monotonic() - self._ready_since >= self.values["lockstep_settle"]:
                self._publish()  # t = 0, the initial state
        elif self._waiting and time.monotonic() - self._waiting_since > 2.0:
            self.warnings.warn(
                "lockstep_stall",
                f"lockstep: waiting for the command answering t = {self.sim.time_ns / NS:.3f} s",
            )

    def _fast_tick(self):
        if not self.finished:
            self._step(self.period_ns)

    def _realtime_tick(self):
        if not self.finished:
            self.sim.advance_to(self.get_clock().now().nanoseconds)
            self._publish()

    def _step(self, dt_ns: int):
        self.sim.advance_to(self.sim.time_ns + dt_ns)
        self._publish()

    def _publish(self):
        """/odom first (the controller answers it), then /clock and /joint_states. The
        messages are built once and updated in place: this is the lockstep critical path."""
        t_ns = self.sim.time_ns
        stamp = ns_to_stamp(t_ns)
        s = self.sim.plant.state
        model = self.sim.model
        odom = self._odom
        odom.header.stamp = stamp
        odom.pose.pose.position.x, odom.pose.pose.position.y = s.x, s.y
        odom.pose.pose.orientation = yaw_to_quaternion(s.theta)
        twist = odom.twist.twist
        twist.linear.x = s.v
        twist.linear.y = model.d * s.omega  # the CG is ahead of the axle
        twist.angular.z = s.omega
        self.odom_pub.publish(odom)
        if self.clock_pub is not None:
            self.clock_pub.publish(ClockMsg(clock=stamp))
        joints = self._joints
        joints.header.stamp = stamp
        joints.position = [s.phi_left, s.phi_right]
        joints.velocity = list(model.wheel_rates(s.v, s.omega))
        joints.effort = list(self.sim.applied_command(t_ns))
        self.joint_pub.publish(joints)
        self.samples_published += 1
        duration = self.values["duration"]
        if duration > 0.0 and t_ns - self.start_ns >= int(round(duration * NS)):
            self.finished = True
            self.done.set_result(t_ns)
            self.get_logger().info(f"finished at t = {(t_ns - self.start_ns) / NS:.3f} s")
            return
        if self.mode == "lockstep":
            self._waiting = True
            self._waiting_since = time.monotonic()


def main(args=None):
    return run_node(PlantNode, args)


if __name__ == "__main__":
    sys.exit(main())
