"""``ct_controller``: samples a computed-torque law every ``sample_period`` on the node's clock.

Subscribes /odom (nav_msgs/Odometry) and /desired_trajectory (trajectory_msgs/JointTrajectory);
publishes /wheel_effort_controller/commands (std_msgs/Float64MultiArray [left, right] N m) and
/tracking_error (sensor_msgs/JointState: name [x, y, theta], position = e, velocity = de,
effort = tau3). All the mathematics is in TrackingController and the law objects.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError
from wmr_controller.laws.registry import LAW_TYPES, make_law
from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.messages import ns_to_stamp, quaternion_to_yaw, stamp_to_ns
from wmr_controller.nodes.reference_msgs import sampled_from_msg
from wmr_controller.nodes.ros_params import Param, declare, robot_params
from wmr_controller.runtime.controller import (
    NS,
    Reference,
    TrackingController,
    odometry_from_body_twist,
)
from wmr_controller.runtime.tick_stats import TickStats
from wmr_controller.runtime.warnings import ThrottledWarnings
from wmr_sim.model import DiffDriveModel, RobotParameters
from wmr_sim.robot_file import robot_from_parameter_file

GAIN_TERMS = {"p": "kp", "d": "kv", "i": "ki"}
TRIGGERS = ("timer", "odom")
REFERENCE_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


def controller_params() -> list[Param]:
    params = [
        Param("controller_type", "pd_digital", "Control law.", choices=tuple(LAW_TYPES)),
        Param("sample_period", 0.02, "Sample period T of the law [s].", 1e-4, 10.0, read_only=True),
        Param(
            "input_timeout",
            0.5,
            "Odometry or reference older than this gives zero torque [s].",
            1e-3,
            60.0,
        ),
        Param(
            "integral_limit",
            0.0,
            "Bound on each axis' error integral, 0 for none [m s | rad s].",
            0.0,
            1e6,
        ),
        Param(
            "trigger",
            "timer",
            "What starts a sample: the timer, or (lockstep) each new odometry sample.",
            choices=TRIGGERS,
            read_only=True,
        ),
        Param("metrics_file", "", "Write the tracking metrics as JSON here at shutdown."),
    ]
    for axis in AXES:
        for term, (default, unit) in {
            "p": (2.0, "1/s^2"),
            "d": (1.0, "1/s"),
            "i": (0.0, "1/s^3"),
        }.items():
            params.append(
                Param(
                    f"gains.{axis}.{term}",
                    default,
                    f"{GAIN_TERMS[term]} of axis {axis} [{unit}].",
                    0.0,
                    1e6,
                )
            )
    for kind, cls in LAW_TYPES.items():
        for st in cls.settings:
            params.append(
                Param(f"{kind}.{st.key}", float(st.default), st.description, st.minimum, st.maximum)
            )
    return params + robot_params(robot_from_parameter_file())


def law_parameter_names() -> set[str]:
    """Parameters whose change rebuilds the law (at the next sample)."""
    names = {"controller_type", "integral_limit"}
    names |= {f"gains.{a}.{t}" for a in AXES for t in GAIN_TERMS}
    names |= {f"{kind}.{st.key}" for kind, cls in LAW_TYPES.items() for st in cls.settings}
    return names


class ControllerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("ct_controller", **kwargs)
        values = declare(self, controller_params(), extra_check=self._law_problem)
        self.model = DiffDriveModel(
            RobotParameters.from_mapping(
                {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("robot.")}
            )
        )
        self.period = values["sample_period"]
        self.core = TrackingController(self._make_law(values), values["input_timeout"])
        self.warnings = ThrottledWarnings(self.get_logger())
        self.stats = TickStats(self.period)
        self.commands_published = 0
        self._pending = dict(values)
        self.add_post_set_parameters_callback(self._on_params_set)
        self.cmd_pub = self.create_publisher(
            Float64MultiArray, "/wheel_effort_controller/commands", 10
        )
        self.err_pub = self.create_publisher(JointState, "/tracking_error", 10)
        self.create_subscription(Odometry, "/odom", self._on_odom, 10)
        self.create_subscription(
            JointTrajectory, "/desired_trajectory", self._on_reference, REFERENCE_QOS
        )
        self.trigger = values["trigger"]
        self._answered_ns = None
        self._told_infeasible = False
        self._cmd = Float64MultiArray()
        self._error_msg = JointState(name=list(AXES))
        self.timer = self.create_timer(self.period, self._on_timer)
        self.get_logger().info(
            f"{values['controller_type']} every {self.period * 1e3:g} ms, trigger "
            f"{self.trigger}, input_timeout {values['input_timeout']} s"
        )

    # ---- parameters ------------------------------------------------------------------------
    def _make_law(self, values):
        kind = values["controller_type"]
        cls = LAW_TYPES[kind]
        spec = {"type": kind, "sample_period": self.period}
        for term, key in GAIN_TERMS.items():
            if key in cls.spec_keys:
                spec[key] = [values[f"gains.{axis}.{term}"] for axis in AXES]
        if "integral_limit" in cls.spec_keys and values["integral_limit"] > 0.0:
            spec["integral_limit"] = values["integral_limit"]
        for setting in cls.settings:
            spec[setting.key] = values[f"{kind}.{setting.key}"]
        return make_law(spec, self.model)

    def _law_problem(self, changes: dict) -> str | None:
        """Why the law cannot be built with these changes (the set is refused), or None."""
        if not hasattr(self, "_pending") or not set(changes) & law_parameter_names():
            return None  # at declaration the constructor builds the law, or says why not
        try:
            self._make_law({**self._pending, **changes})
        except ConfigError as exc:
            return f"law not changed: {exc}"
        return None

    def _on_params_set(self, params):
        for p in params:
            self._pending[p.name] = p.value
        names = {p.name for p in params}
        if names & law_parameter_names():
            try:
                self.core.set_law(self._make_law(self._pending))  # used from the next sample
            except ConfigError as exc:
                self.get_logger().error(f"law not changed: {exc}")
        if "input_timeout" in names:
            self.core.set_input_timeout(self._pending["input_timeout"])

    # ---- inputs ----------------------------------------------------------------------------
    def _on_odom(self, msg: Odometry):
        p, o, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        yaw = quaternion_to_yaw(o)
        if yaw is None:
            self.warnings.warn(
                "bad_odometry", "odometry refused: orientation is not a unit quaternion"
            )
            return
        odom = odometry_from_body_twist(
            stamp_to_ns(msg.header.stamp), p.x, p.y, yaw, tw.linear.x, tw.linear.y, tw.angular.z
        )
        if odom is None:
            self.warnings.warn(
                "bad_odometry", "odometry refused: pose or twist not finite or above 1e9"
            )
            return
        last = self.core.odometry
        # Never usable, and every later (correct) stamp would look older than it. Lockstep:
        # the odometry drives the clock, which may lag it by a sample or two.
        now = self.get_clock().now().nanoseconds
        if self.trigger == "odom" and last is not None:
            now = max(now, last.stamp_ns)
        if odom.stamp_ns - now > self.core.input_timeout_ns:
            self.warnings.warn(
                "odometry_future",
                f"odometry refused: stamped {(odom.stamp_ns - now) / NS:.3f} s ahead of the clock",
            )
            return
        if last is not None and odom.stamp_ns < last.stamp_ns:
            self.warnings.warn(
                "odometry_backwards", "odometry refused: stamp older than the previous one"
            )
            return
        self.core.set_odometry(odom)
        if self.trigger == "odom":
            self._sample(odom.stamp_ns)

    def _on_reference(self, msg: JointTrajectory):
        try:
            stamp, traj = sampled_from_msg(msg)
        except (ConfigError, ValueError) as exc:
            self.warnings.warn("bad_reference", f"reference refused: {exc}")
            return
        self.core.set_reference(Reference(stamp, traj))
        odom = self.core.odometry
        if self.trigger == "odom" and odom is not None and odom.stamp_ns != self._answered_ns:
            self._sample(odom.stamp_ns)  # a sample that waited for its reference

    # ---- sampling --------------------------------------------------------------------------
    def _on_timer(self):
        now = self.get_clock().now().nanoseconds
        if self.trigger == "timer":
            self._sample(now)
        else:  # lockstep: the timer only watches the inputs
            reason = self.core.fault(now)
            if reason and self.core.odometry is not None:
                self.warnings.warn("input", f"waiting: {reason}", reason.kind)

    def _sample(self, now_ns: int):
        if self.trigger == "odom":
            if now_ns == self._answered_ns:
                return
            if self.core.reference is None:
                return  # lockstep start: answer once the reference is here
        start = time.perf_counter()
        result = self.core.sample(now_ns, self.period)
        if result.fault:
            self.warnings.warn("input", f"zero torque: {result.fault}", result.fault.kind)
        infeasible = getattr(self.core.law, "infeasible_reference_seen", False)
        if infeasible and not self._told_infeasible:
            self.get_logger().warning(
                "the reference asks for sideways motion the robot cannot make (lateral axle "
                "speed not ~0): following the nearest feasible one, heading from the path tangent"
            )
        self._told_infeasible = infeasible
        self._answered_ns = now_ns
        cmd = self._cmd  # messages built once, updated in place (the per-sample path)
        cmd.data = [float(result.tau_wheels[0]), float(result.tau_wheels[1])]
        self.cmd_pub.publish(cmd)
        self.commands_published += 1
        if result.output is not None:
            out = result.output
            err = self._error_msg
            err.header.stamp = ns_to_stamp(now_ns)
            err.position = [float(v) for v in out.error]
            err.velocity = [float(v) for v in out.error_rate]
            err.effort = [float(v) for v in out.tau3]
            self.err_pub.publish(err)
        self.stats.add(start, time.perf_counter() - start)

    def write_metrics(self):
        path = self.get_parameter("metrics_file").value
        if not path:
            return
        payload = {
            "metrics": self.core.metrics.as_dict(),
            "samples": self.core.samples,
            "zero_torque_samples": self.core.zero_samples,
            "timing": self.stats.summary(),
            "warnings": dict(self.warnings.counts),
        }
        try:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Path(path).write_text(json.dumps(payload, indent=2) + "\n")
        except OSError as exc:
            self.get_logger().error(f"metrics_file: cannot write {path}: {exc.strerror or exc}")
            self.exit_code = 1


def main(args=None):
    return run_node(ControllerNode, args, on_exit=lambda node: node.write_metrics())


if __name__ == "__main__":
    sys.exit(main())
