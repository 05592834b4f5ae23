"""``ct_controller``: samples a computed-torque law every ``sample_period`` on the node's clock.

Subscribes /odom (nav_msgs/Odometry) and /desired_trajectory (trajectory_msgs/JointTrajectory);
publishes /wheel_effort_controller/commands (std_msgs/Float64MultiArray [left, right] N m) and
/tracking_error (sensor_msgs/JointState: name [x, y, theta], position = e, velocity = de,
effort = tau3, stamped with the instant e is for: t_k, or with the prediction the instant the
command acts); with adaptive_ct /parameter_estimate (theta_hat, docs/nodes.md). Parameters:
runtime/controller_params.py; all the logic: TrackingController, its StatePredictor (runtime/).
"""

from __future__ import annotations

import json
import sys
import time

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from wmr_controller.common import topics
from wmr_controller.common.constants import AXES, NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.files import write_text_atomically
from wmr_controller.common.topics import command_label
from wmr_controller.laws.parameters import law_parameter_names
from wmr_controller.nodes.lockstep import RunRole
from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.qos import contract_qos, publishers_on
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.runtime.controller import Reference, TrackingController
from wmr_controller.runtime.controller_params import (
    build_law,
    build_predictor,
    controller_spec,
)
from wmr_controller.runtime.tick_stats import TickStats
from wmr_controller.runtime.warnings import ThrottledWarnings
from wmr_controller.wire.cdr import CdrError, JointStateWriter, command_cdr, read_odometry
from wmr_controller.wire.reference_cdr import sampled_from_cdr


class ControllerNode(Node):
    spec = staticmethod(controller_spec)

    def __init__(self, **kwargs):
        super().__init__("ct_controller", **kwargs)
        self._name = self.get_name()  # the label of each command
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self._error = JointStateWriter("", AXES)  # /tracking_error
        self.params = DeclaredParameters(self, controller_spec())
        values = self.params.values
        self.period = values["sample_period"]
        self.period_ns = int(round(self.period * NS))  # in each command's label
        self.core = TrackingController(
            build_law(values), values["input_timeout"], values["trigger"], values["metrics_from"]
        )
        self.core.set_predictor(build_predictor(values))
        self.warnings = ThrottledWarnings(self.get_logger())
        self.stats = TickStats(self.period)
        self.commands_published = 0
        self.timer_repeats = 0  # timer callbacks on an instant already sampled: skipped
        self.exit_code = 0
        self.done = Future()  # completes when a lockstep run cannot go on
        self.params.on_change(self._on_params_set)
        self.cmd_pub = self.create_publisher(Float64MultiArray, topics.WHEEL_COMMANDS, 10)
        self.err_pub = self.create_publisher(JointState, topics.TRACKING_ERROR, 10)
        self.estimate_pub = None  # once a law estimates the robot (adaptive_ct)
        self._estimating()
        # taken raw and published as CDR bytes (wire/cdr.py): the per-sample path
        self.create_subscription(Odometry, topics.ODOM, self._on_odom, 10, raw=True)
        self.create_subscription(
            JointTrajectory,
            topics.DESIRED_TRAJECTORY,
            self._on_reference,
            contract_qos(topics.DESIRED_TRAJECTORY),
            raw=True,
        )
        published = tuple(p for p in (self.cmd_pub, self.err_pub, self.estimate_pub) if p)
        self.role = RunRole(self, values, self._idle, published, self._matched)
        self.lockstep = self.role.lockstep
        self.timer = self.create_timer(self.period, self._on_timer)
        # lockstep on sample time: the clock moves only with the samples, so the input watch
        # runs as each one is handled (a timer would fire at every sample for it)
        self._watch_on_samples = (
            self.lockstep is not None
            and self.lockstep.samples_clock
            and self.core.trigger == "odom"
        )
        if self._watch_on_samples:
            self.timer.cancel()
        predicting = "off"
        if self.core.predicting():
            latency = values["prediction.actuation_latency"]
            predicting = f"to the odometry's age + {latency * 1e3:g} ms"
        self.get_logger().info(
            f"{values['controller_type']} every {self.period * 1e3:g} ms, trigger "
            f"{values['trigger']}, input_timeout {values['input_timeout']} s, prediction "
            f"{predicting}"
        )

    def _on_params_set(self, names: set[str]):
        values = self.params.values
        if names & law_parameter_names():
            try:
                self.core.set_law(build_law(values))  # used from the next sample
                self._estimating()
            except ConfigError as exc:  # refused at set time already; kept for safety
                self.get_logger().error(f"law not changed: {exc}")
        if "input_timeout" in names:
            self.core.set_input_timeout(values["input_timeout"])
        predictor = self.core.predictor  # changes keep the commands it has learnt
        predictor.enabled = values["prediction.enabled"]
        predictor.set_actuation_latency(values["prediction.actuation_latency"])

    def _estimating(self):  # /parameter_estimate, once a law has an estimate (adaptive_ct)
        if self.estimate_pub is None and hasattr(self.core.law, "estimated_model"):
            self._estimate = JointStateWriter("", tuple(self.core.law.estimate))  # THETA_NAMES
            self.estimate_pub = self.create_publisher(JointState, topics.PARAMETER_ESTIMATE, 10)

    # ---- inputs ----------------------------------------------------------------------------
    def _on_odom(self, data: bytes):
        """A nav_msgs/Odometry, as CDR: only the stamp, the pose and the twist are read."""
        try:
            stamp, position, orientation, linear, angular = read_odometry(data)
        except CdrError as exc:
            self.warnings.warn("bad_odometry", f"odometry refused: not an Odometry: {exc}")
            return
        refused = self.core.accept_odometry(
            stamp,
            position[0],
            position[1],
            orientation,
            linear[0],
            linear[1],
            angular[2],
            self._now_ns(),
        )
        if refused:
            self.warnings.warn(refused.kind, str(refused))
            return
        self.role.robot_time(stamp)
        if self.core.trigger == "odom":
            self._answer_pending()
            if self._watch_on_samples and not self._idle():  # it waits: say why
                self._watch_inputs(self._now_ns())

    def _on_reference(self, data: bytes):
        """A trajectory_msgs/JointTrajectory window, as CDR (wire/reference_cdr.py)."""
        try:
            stamp, traj = sampled_from_cdr(data)
        except (ConfigError, ValueError) as exc:
            self.warnings.warn("bad_reference", f"reference refused: {exc}")
            return
        self.core.accept_reference(Reference(stamp, traj))
        if self.core.trigger == "odom":
            self._answer_pending()  # a sample that waited for its reference

    # ---- sampling --------------------------------------------------------------------------
    def _answer_pending(self):
        stamp = self.core.pending_sample()
        if stamp is not None:
            self._sample(stamp)

    def _now_ns(self) -> int:
        return self.role.now_ns()

    def _on_timer(self):
        now = self._now_ns()
        if self.core.trigger == "timer":
            if self.core.sampled_already(now):  # fired again on the same /clock reading
                self.timer_repeats += 1
                return
            self._sample(now)
            return
        self._watch_inputs(now)  # the odom trigger: the timer only watches the inputs

    def _watch_inputs(self, now: int):
        reason = self.core.fault(now)
        if reason and self.core.odometry is not None:
            self.warnings.warn("input", f"waiting: {reason}", reason.kind)

    def _sample(self, now_ns: int):
        start = time.perf_counter()
        result = self.core.sample(now_ns, self.period)
        if result.fault:
            self.warnings.warn("input", f"zero torque: {result.fault}", result.fault.kind)
        if result.notice:
            self.get_logger().warning(result.notice)
        # the label ties a command to its sample: lockstep refuses any other (plant.Lockstep)
        tau = (float(result.tau_wheels[0]), float(result.tau_wheels[1]))
        self.cmd_pub.publish(command_cdr(command_label(self._name, now_ns, self.period_ns), tau))
        self.commands_published += 1
        # after the command: off the loop's critical path; volatile, so with no matched reader
        # (the writer's count, ~1 us) it would reach nobody: not even built then
        if result.output is not None and self.err_pub.get_subscription_count():
            out = result.output
            # stamped t_k, or when the command acts (prediction)
            err = self._error.encode(result.error_ns, out.error, out.error_rate, out.tau3)
            self.err_pub.publish(err)
        if result.estimate is not None and self.estimate_pub.get_subscription_count():
            self.estimate_pub.publish(self._estimate.encode(now_ns, result.estimate, (), ()))
        if self.core.odometry is not None:  # timed from the loop's start, not its wait
            self.stats.add(now_ns, time.perf_counter() - start)

    def _matched(self) -> bool:
        """Ready for t = 0: the plant's odometry (on sim time, its clock) seen, our commands
        matched to it."""
        return (
            publishers_on(self, topics.ODOM) >= 1
            and (not self._sim_time or publishers_on(self, topics.CLOCK) >= 1)
            and self.cmd_pub.get_subscription_count() >= 1
        )

    def _idle(self) -> bool:
        """Nothing to answer: the last odometry is answered (the plant's move)."""
        odom = self.core.odometry
        return odom is None or odom.stamp_ns == self.core.answered_ns

    def write_metrics(self):
        path = self.params.values["metrics_file"]
        if not path:
            return
        payload = {
            "metrics": self.core.metrics.as_dict(),
            "metrics_window": f", from {self.params.values['metrics_from']:g} s after the first",
            "samples": self.core.samples,
            "last_sample_s": None if self.core.answered_ns is None else self.core.answered_ns / NS,
            "zero_torque_samples": self.core.zero_samples,
            "odometry_age_max_s": self.core.odometry_age_max_ns / NS,
            "timing": self.stats.summary(),
            "timer_repeats": self.timer_repeats,
            "warnings": dict(self.warnings.counts),
        }
        try:  # never a partial or empty file (a full disk): the old one or none
            write_text_atomically(path, json.dumps(payload, indent=2) + "\n")
        except OSError as exc:
            self.get_logger().error(f"metrics_file: cannot write {path}: {exc.strerror or exc}")
            self.exit_code = 1


def main(args=None):
    return run_node(ControllerNode, args, on_exit=lambda node: node.write_metrics())


if __name__ == "__main__":
    sys.exit(main())
