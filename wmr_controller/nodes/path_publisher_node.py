"""``path_publisher``: the navigation interface. Publishes the desired trajectory.

Sources: an analytic trajectory from the ``trajectory.*`` parameters (the paper's families,
line, circle, figure-eight, waypoints, hold), replaced by each planner's nav_msgs/Path on
/plan: smoothed within ``plan.corridor``, timed under the ``plan.*`` limits and joined to the
reference being tracked without a jump (runtime/path_plans.py over reference/planned.py). The
robot's state comes from /odom (joins from the robot, the rejoin of a robot far from its
reference). Each plan is answered on /plan_status.

Publishes /desired_trajectory (trajectory_msgs/JointTrajectory windows: points every
``sample_period`` over ``horizon``, republished every ``publish_period``, transient local) and
/desired_path (nav_msgs/Path of the whole reference, transient local, for display).
Parameters: runtime/path_params.py; when a window is due, the start on the robot and the
lockstep acknowledgements: runtime/path_publisher.py; the reference and its windows:
runtime/path.py. In lockstep its windows are due every ``publish_period`` of robot time and
published as the /odom of that time is handled, not by a timer.
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.task import Future
from trajectory_msgs.msg import JointTrajectory

from wmr_controller.common import topics
from wmr_controller.common.errors import ConfigError
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.robot_file import robot_from_parameters
from wmr_controller.nodes.follow_path_lifecycle import FollowPathLifecycle
from wmr_controller.nodes.lockstep import RunRole, lockstep_failed
from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.messages import stamp_to_ns
from wmr_controller.nodes.plan_msgs import outside_planners_named, poses_from_path, status_msg
from wmr_controller.nodes.qos import contract_qos, publishers_on
from wmr_controller.nodes.reference_msgs import path_msg
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.reference.registry import make_trajectory
from wmr_controller.runtime.follow_path import UNKNOWN
from wmr_controller.runtime.path_params import path_spec, trajectory_mapping
from wmr_controller.runtime.path_plans import PlanInterface, robot_from_odometry
from wmr_controller.runtime.path_publisher import DISPLAY, PathPublisherCore
from wmr_controller.runtime.warnings import ThrottledWarnings
from wmr_controller.wire.cdr import CdrError, read_odometry
from wmr_controller.wire.reference_cdr import window_cdr

MAX_PATH_POSES = 2_000  # /desired_path is for display: a longer reference gets sparser poses


class PathPublisherNode(FollowPathLifecycle, Node):
    spec = staticmethod(path_spec)

    def __init__(self, **kwargs):
        Node.__init__(self, "path_publisher", **kwargs)
        self.params = DeclaredParameters(self, path_spec())
        v = self.params.values
        self.cg_offset = v["robot.cg_offset"]
        trajectory = make_trajectory(trajectory_mapping(v), self.cg_offset)
        self.core = PathPublisherCore.from_values(trajectory, self.get_clock().now().nanoseconds, v)
        self.reference = self.core.reference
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
        odom_qos = contract_qos(topics.ODOM)
        if self.core.lag_ns:  # lockstep: every /odom of the lag kept (a window is due at one)
            odom_qos.depth = topics.RECORDER_DEPTH
        # taken raw: only the fields robot_from_odometry needs are read (wire/cdr.py)
        self.create_subscription(Odometry, topics.ODOM, self._on_odom, odom_qos, raw=True)
        self.create_subscription(Path, topics.PLAN, self._on_plan, contract_qos(topics.PLAN))
        self.params.on_change(self._on_params_set)
        self.plan_events = []  # (robot time ns, PlanEvent) of every plan and check, in order
        self.exit_code = 0
        self.done = Future()  # completes when a lockstep run cannot go on
        publishers = (self.traj_pub, self.path_pub, self.status_pub)
        # lockstep: not even t = 0 is allowed before its /odom is handled
        self.role = RunRole(
            self, v, lambda: True, publishers, self._matched, lambda: -1, on_failure=self._failed
        )
        self.lockstep = self.role.lockstep
        self.start_lifecycle(v)  # the follow_path action (self.follow_path), lifecycle:=true
        self._do([DISPLAY, *self.core.window(self._now_ns())])
        # lockstep: each window is due at a robot time, published as the /odom of that time is
        # handled (a timer on /clock can fire late under load, and the plant would wait for it)
        self.timer = None
        if self.lockstep is None:
            self.timer = self.create_timer(v["publish_period"], self._on_timer)
        every = "at the samples' robot times" if self.lockstep else f"every {v['publish_period']} s"
        self.get_logger().info(
            f"{v['trajectory.type']} reference, windows of {v['horizon']:g} s (points "
            f"{v['sample_period'] * 1e3:g} ms apart) {every}"
        )

    def _now_ns(self) -> int:
        return self.role.now_ns()

    def _matched(self) -> bool:
        """Ready for t = 0: the plant's odometry seen, our windows matched to a reader."""
        return publishers_on(self, topics.ODOM) >= 1 and self.traj_pub.get_subscription_count() >= 1

    # what tests and the follow_path server read
    trajectory = property(lambda self: self.reference.trajectory)
    origin_ns = property(lambda self: self.reference.origin_ns)
    odom_ns = property(lambda self: self.core.odom_ns)  # the last usable /odom's stamp
    windows_published = property(lambda self: self.core.windows_published)

    # ---- what the core asks for ------------------------------------------------------------
    def _do(self, actions) -> None:
        """Republish the reference (DISPLAY), publish a window, or log a warning's text."""
        for action in actions:
            if action == DISPLAY:
                self._publish_display()
            elif isinstance(action, str):
                self.get_logger().warning(action)
            else:  # a Window, as CDR bytes: rclpy's conversion of a window costs ~0.6 ms
                self.traj_pub.publish(window_cdr(*action, self.params.values["frame_id"]))
                self._allow()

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

    def _allow(self):
        allowed = self.core.allowed()
        if allowed is not None:
            self.lockstep.allow(allowed)

    def _on_timer(self):
        self._do(self.core.window(self._now_ns()))

    # ---- inputs ----------------------------------------------------------------------------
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
            self.role.robot_time(stamp)  # lockstep: the node's clock is the sample's robot time
            self._do(self.core.odometry(stamp, self._now_ns()))
            self._handle(self.plans.check(self._now_ns(), robot))
            if self.follow_path is not None:
                self.follow_path.on_odom(stamp, robot)
        if stamp is not None:
            self._do(self.core.sample(stamp))
        self._allow()

    def _on_plan(self, msg: Path):
        """A planner's path. Pose convention: each pose is the robot's AXLE MIDPOINT
        (Nav2's base_link of a diff-drive robot; the CG is robot.cg_offset ahead of it) in
        ``frame_id``, its yaw the robot's heading there (on a reverse segment, opposite to
        the motion); a plan whose poses all have the identity orientation carries no
        direction: driven forwards, only a non-zero last yaw is a goal yaw. Answered on
        /plan_status; joined from the robot's state (/odom) when it is far from its
        reference."""
        self._do(self.core.plan_arrived())
        self.take_plan(msg)

    def take_plan(self, msg: Path, source: str = "/plan"):
        """A planner's path into the plan core, from /plan or a follow_path goal (``source``):
        validated, joined, logged and answered on /plan_status; its PlanEvent."""
        stamp = stamp_to_ns(msg.header.stamp)
        now = self._now_ns()
        if self.lockstep is not None:  # a node that publishes /plan outside the handshake
            for name, text in outside_planners_named(self).items():
                self.warnings.warn("outside_planner", text, cause=name)
        try:
            poses = poses_from_path(msg, self.params.values["plan.max_poses"])
        except (ConfigError, ValueError) as exc:
            event = self.plans.refuse(str(exc), now, self.robot, stamp)
        else:
            event = self.plans.plan(poses, now, self.robot, stamp, msg.header.frame_id)
        self._handle(event)
        if event.status == "accepted":
            self.get_logger().info(
                f"{source}: {len(poses)} poses, {event.info['duration']:.2f} s "
                f"({event.info['join']})"
            )
        return event

    def _handle(self, event):
        """Log, republish and answer a PlanEvent (None: nothing happened)."""
        if event is None:
            return
        self.plan_events.append((self._now_ns(), event))
        if self.follow_path is not None:
            self.follow_path.plan_event(event)
        for kind, text in event.warnings:
            self.warnings.warn(kind, text)
        if event.changed:  # the plan is the reference from now on
            self._do(self.core.replaced(self._now_ns()))
        self.status_pub.publish(status_msg(event.status, event.reason, event.stamp_ns, event.info))

    def _on_params_set(self, names: set[str]):
        v = self.params.values
        self.core.configure(v)
        if "publish_period" in names and self.timer is not None:
            self.timer.timer_period_ns = self.core.publish_period_ns  # in place
            self.timer.reset()
        if any(n.startswith("plan.") for n in names):
            self.plans.configure(v)  # for the next plan

    def _failed(self, reason: str):
        """The lockstep run cannot go on: a follow_path goal ends too."""
        if self.follow_path is not None:
            self.follow_path.fault(UNKNOWN, reason)
        lockstep_failed(self, reason)


def main(args=None):
    return run_node(PathPublisherNode, args)


if __name__ == "__main__":
    sys.exit(main())
