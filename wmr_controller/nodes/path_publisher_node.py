"""``path_publisher``: the navigation interface. Publishes the desired trajectory.

Sources: an analytic trajectory from the ``trajectory.*`` parameters (the paper's families,
line, circle, figure-eight, waypoints, hold), replaced by each planner's nav_msgs/Path on
/plan: smoothed within ``plan.corridor``, timed under the ``plan.*`` limits and joined to the
reference being tracked without a jump (runtime/path_plans.py over reference/planned.py). The
robot's state comes from /odom (joins from the robot, the rejoin of a robot far from its
reference). Each plan is answered on /plan_status.

Publishes /desired_trajectory (trajectory_msgs/JointTrajectory windows: points every
``point_spacing`` over ``horizon``, republished every ``publish_period``, transient local) and
/desired_path (nav_msgs/Path of the whole reference, transient local, for display).
Parameters: runtime/path_params.py; the reference and its windows: runtime/path.py.
In lockstep it is finished through a sample once it has handled that sample's /odom (its
checks run there) and its windows cover it; its windows are then due every ``publish_period``
of robot time and published as the /odom of that time is handled, not by a timer.
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.task import Future
from trajectory_msgs.msg import JointTrajectory

from wmr_controller.common import topics
from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.robot_file import robot_from_parameters
from wmr_controller.nodes.lockstep import LockstepParticipant, node_now_ns, start_gate
from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.messages import stamp_to_ns
from wmr_controller.nodes.plan_msgs import poses_from_path, status_msg
from wmr_controller.nodes.qos import contract_qos, publishers_on
from wmr_controller.nodes.reference_msgs import path_msg
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.reference.registry import make_trajectory
from wmr_controller.runtime.path import ReferencePublisher
from wmr_controller.runtime.path_params import path_spec, trajectory_mapping
from wmr_controller.runtime.path_plans import (
    PlanInterface,
    outside_planners,
    robot_from_odometry,
)
from wmr_controller.runtime.warnings import ThrottledWarnings
from wmr_controller.wire.cdr import CdrError, read_odometry
from wmr_controller.wire.reference_cdr import window_cdr

MAX_PATH_POSES = 2_000  # /desired_path is for display: a longer reference gets sparser poses


class PathPublisherNode(Node):
    spec = staticmethod(path_spec)

    def __init__(self, **kwargs):
        super().__init__("path_publisher", **kwargs)
        self.params = DeclaredParameters(self, path_spec())
        v = self.params.values
        self.cg_offset = v["robot.cg_offset"]
        trajectory = make_trajectory(trajectory_mapping(v), self.cg_offset)
        self.reference = ReferencePublisher(
            trajectory,
            self.get_clock().now().nanoseconds,
            int(round(v["point_spacing"] * NS)),
            int(round(v["horizon"] * NS)),
        )
        self.plans = PlanInterface(self.reference, DiffDriveModel(robot_from_parameters(v)), v)
        self.warnings = ThrottledWarnings(self.get_logger())
        self.traj_pub = self.create_publisher(
            JointTrajectory, topics.DESIRED_TRAJECTORY, contract_qos(topics.DESIRED_TRAJECTORY)
        )
        self.path_pub = self.create_publisher(
            Path, topics.DESIRED_PATH, contract_qos(topics.DESIRED_PATH)
        )
        self.status_pub = self.create_publisher(
            DiagnosticStatus, topics.PLAN_STATUS, contract_qos(topics.PLAN_STATUS)
        )
        self.robot = None  # the robot's state from the last usable /odom
        self.odom_ns = None  # its stamp
        # lockstep: robot time may run this far ahead of the /odom handled while no plan has
        # come (its checks change nothing then: only the windows' cover matters)
        self._lag_ns = int(round(v["lockstep.lag"] * NS)) if v["lockstep.participate"] else 0
        self._lag_unchecked = bool(self._lag_ns)  # against the sample period, at the 2nd /odom
        odom_qos = contract_qos(topics.ODOM)
        if self._lag_ns:  # every /odom of the lag kept: a window is due at one of them
            odom_qos.depth = topics.RECORDER_DEPTH
        # taken raw: only the fields robot_from_odometry needs are read (wire/cdr.py)
        self.create_subscription(Odometry, topics.ODOM, self._on_odom, odom_qos, raw=True)
        self.create_subscription(Path, topics.PLAN, self._on_plan, contract_qos(topics.PLAN))
        # on sim time the robot's time starts at 0 with this reference already; on the wall
        # clock the reference waits for the robot
        self._waiting_for_robot = v["start_on_odometry"] and not v["use_sim_time"]
        self.params.on_change(self._on_params_set)
        self.windows_published = 0
        self.plan_events = []  # (robot time ns, PlanEvent) of every plan and check, in order
        self.exit_code = 0
        self.done = Future()  # completes when a lockstep run cannot go on
        self._covered_ns = None  # the last instant of the last window published
        self.lockstep = None
        if v["lockstep.participate"]:
            self.lockstep = LockstepParticipant(
                self,
                lambda: True,
                self._lockstep_failed,
                v["lockstep.silence_timeout"],
                allow_at_start=lambda: -1,  # not even t = 0 before its /odom is handled
                matched=self._matched,
                publishers=(self.traj_pub, self.path_pub, self.status_pub),
                readers=v["lockstep.readers"],
            )
        self.start_gate = start_gate(
            self,
            self.lockstep,
            (self.traj_pub, self.path_pub, self.status_pub),
            v["lockstep.readers"],
            self._matched,
        )
        self._publish_display()
        self._window_due_ns = 0  # lockstep: the robot time of the next window
        self._publish_window()
        # lockstep: each window is due at a robot time, published as the /odom of that time is
        # handled (a timer on /clock can fire late under load, and the plant would wait for it)
        self.timer = None
        if self.lockstep is None:
            self.timer = self.create_timer(v["publish_period"], self._publish_window)
        every = "at the samples' robot times" if self.lockstep else f"every {v['publish_period']} s"
        self.get_logger().info(
            f"{v['trajectory.type']} reference, windows of {v['horizon']:g} s (points "
            f"{v['point_spacing'] * 1e3:g} ms apart) {every}"
        )

    def _now_ns(self) -> int:
        return node_now_ns(self, self.lockstep)

    def _matched(self) -> bool:
        """Ready for t = 0: the plant's odometry seen, our windows matched to a reader."""
        return publishers_on(self, topics.ODOM) >= 1 and self.traj_pub.get_subscription_count() >= 1

    @property
    def trajectory(self):
        return self.reference.trajectory

    @property
    def origin_ns(self) -> int:
        return self.reference.origin_ns

    def _publish_display(self):
        trajectory = self.reference.trajectory
        duration = trajectory.duration or self.params.values["display_duration"]
        self.path_pub.publish(
            path_msg(
                trajectory,
                self.reference.origin_ns,
                duration,
                max(0.1, duration / MAX_PATH_POSES),
                self.params.values["frame_id"],
            )
        )

    def _publish_window(self, now_ns: int | None = None):
        if self._waiting_for_robot:  # a window now would be timed from the wrong origin
            return
        now_ns = self._now_ns() if now_ns is None else now_ns
        self._window_due_ns = now_ns + int(round(self.params.values["publish_period"] * NS))
        grid, q, dq, d2q = self.reference.window(now_ns)
        # as CDR bytes (wire/reference_cdr.py): rclpy's conversion of a window costs ~0.6 ms
        self.traj_pub.publish(window_cdr(grid, q, dq, d2q, self.params.values["frame_id"]))
        self.windows_published += 1
        # finished through the last sample the window covers with one point to spare
        self._covered_ns = int(grid[-2])
        self._allow()

    def _allow(self):
        """Lockstep: finished through the last /odom handled (plus lockstep.lag while no plan
        has come), as far as the windows cover. Nothing before the first /odom is handled: a
        window alone (the one at start-up) let robot time run on to its end while a starved
        node took none of those samples."""
        if self.lockstep is not None and self._covered_ns is not None and self.odom_ns is not None:
            self.lockstep.allow(min(self._covered_ns, self.odom_ns + self._lag_ns))

    def _check_lag(self, period_ns: int):
        """The lag in samples (lockstep samples are period_ns apart) against the /odom history:
        a longer one could drop an /odom a window is due at (its windows would then come at
        other robot times than in another run)."""
        self._lag_unchecked = False
        samples = min(self._lag_ns, int(round(self.params.values["horizon"] * NS))) / period_ns
        if samples > topics.MAX_LAG_SAMPLES:
            self.get_logger().warning(
                f"lockstep.lag is {samples:.0f} samples of {period_ns / NS:g} s, more than its "
                f"/odom history ({topics.RECORDER_DEPTH}) - 2: a window may come late"
            )

    def _on_odom(self, data: bytes):
        """A nav_msgs/Odometry, as CDR (taken raw: only the stamp, pose and twist are read)."""
        try:
            stamp, position, orientation, linear, angular = read_odometry(data)
        except CdrError as exc:
            robot = stamp = None
            self.warnings.warn("bad_odometry", f"/odom refused: not an Odometry: {exc}")
        else:
            robot = robot_from_odometry(
                position[0], position[1], orientation, linear[0], angular[2]
            )
            if robot is None:
                text = "/odom refused: not unit quaternion or not finite"
                self.warnings.warn("bad_odometry", text)
        if robot is not None:
            self.robot = robot
            if self.lockstep is not None:
                self.lockstep.robot_time(stamp)  # the node's clock: the sample's robot time
            elif self.start_gate is not None:
                self.start_gate.robot_time(stamp)  # robot time has started
            if self._waiting_for_robot:
                self._start_with_robot(stamp)
            if self._lag_unchecked and self.odom_ns is not None and stamp > self.odom_ns:
                self._check_lag(stamp - self.odom_ns)
            self.odom_ns = stamp if self.odom_ns is None else max(stamp, self.odom_ns)
            self._handle(self.plans.check(self._now_ns(), robot))
        if self.lockstep is not None and stamp is not None and stamp >= self._window_due_ns:
            self._publish_window(stamp)
        self._allow()

    def _start_with_robot(self, stamp_ns: int):
        """The robot's first usable odometry starts the analytic reference (start_on_odometry)."""
        self._waiting_for_robot = False
        if stamp_ns != self.reference.origin_ns:
            self.reference.restart(stamp_ns)
            self._publish_display()
        self._publish_window()

    def _on_plan(self, msg: Path):
        """A planner's path. Pose convention: each pose is the robot's AXLE MIDPOINT
        (Nav2's base_link of a diff-drive robot; the CG is robot.cg_offset ahead of it) in
        ``frame_id``, its yaw the robot's heading there (on a reverse segment, opposite to
        the motion); a plan whose poses all have the identity orientation carries no
        direction: driven forwards, only a non-zero last yaw is a goal yaw. Answered on
        /plan_status; joined from the robot's state (/odom) when it is far from its
        reference."""
        if self._lag_ns:  # from now on its checks can change the reference at any sample
            self._lag_ns = 0
            self.get_logger().warning(
                "lockstep: a plan came with lockstep.lag > 0: robot time may have run ahead "
                "of its first checks (this run may not be reproducible); each sample waits "
                "for this node from now on. Set lockstep.lag 0 when a planner takes part"
            )
        stamp = stamp_to_ns(msg.header.stamp)
        now = self._now_ns()
        if self.lockstep is not None:
            self._name_outside_planners()
        try:
            poses = poses_from_path(msg, self.params.values["plan.max_poses"])
        except (ConfigError, ValueError) as exc:
            event = self.plans.refuse(str(exc), now, self.robot, stamp)
        else:
            event = self.plans.plan(poses, now, self.robot, stamp, msg.header.frame_id)
        self._handle(event)
        if event.status == "accepted":
            self.get_logger().info(
                f"/plan: {len(poses)} poses, {event.info['duration']:.2f} s ({event.info['join']})"
            )

    def _name_outside_planners(self):
        """Lockstep: warn, naming it, of a node that publishes /plan without taking part in
        the handshake (no /lockstep/ack of its own): robot time does not wait for its plans."""
        graph = self.get_publishers_info_by_topic
        plans = [i.node_name for i in graph(topics.PLAN)]
        acks = [i.node_name for i in graph(topics.LOCKSTEP_ACK)]
        for name in outside_planners(plans, acks):
            self.warnings.warn(
                "outside_planner",
                f"lockstep: {name} publishes /plan without taking part in the handshake "
                "(docs/nodes.md): robot time does not wait for its plans, so when they take "
                "effect depends on the load",
                cause=name,
            )

    def _handle(self, event):
        """Log, republish and answer a PlanEvent (None: nothing happened)."""
        if event is None:
            return
        self.plan_events.append((self._now_ns(), event))
        for kind, text in event.warnings:
            self.warnings.warn(kind, text)
        if event.changed:
            self._waiting_for_robot = False  # the plan is the reference from now on
            self._publish_display()
            self._publish_window()
        self.status_pub.publish(status_msg(event.status, event.reason, event.stamp_ns, event.info))

    def _on_params_set(self, names: set[str]):
        v = self.params.values
        self.reference.horizon_ns = int(round(v["horizon"] * NS))
        if "publish_period" in names and self.timer is not None:
            self.timer.timer_period_ns = int(round(v["publish_period"] * NS))  # in place
            self.timer.reset()
        if any(n.startswith("plan.") for n in names):
            self.plans.configure(v)  # for the next plan

    def _lockstep_failed(self, reason: str):
        self.get_logger().error(reason)
        self.exit_code = 3
        self.done.set_result(None)


def main(args=None):
    return run_node(PathPublisherNode, args)


if __name__ == "__main__":
    sys.exit(main())
