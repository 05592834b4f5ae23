"""``path_publisher``: the navigation interface. Publishes the desired trajectory.

Sources: an analytic trajectory from the ``trajectory.*`` parameters (the paper's families,
line, circle, figure-eight, waypoints), replaced whenever a planner publishes a nav_msgs/Path on
/plan (turned into a smooth trajectory under ``plan.max_speed`` / ``plan.max_acceleration``).

Publishes /desired_trajectory (trajectory_msgs/JointTrajectory windows: points every
``point_spacing`` over ``horizon``, republished every ``publish_period``, transient local) and
/desired_path (nav_msgs/Path of the whole reference, transient local, for display).
Parameters: runtime/path_params.py; the reference and its windows: runtime/path.py.
"""

from __future__ import annotations

import sys

from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.task import Future
from trajectory_msgs.msg import JointTrajectory

from wmr_controller.common import topics
from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.nodes.cdr import CdrError, read_stamp
from wmr_controller.nodes.lockstep import LockstepParticipant
from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.qos import contract_qos
from wmr_controller.nodes.reference_cdr import window_cdr
from wmr_controller.nodes.reference_msgs import path_msg, waypoints_from_path
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.reference.registry import make_trajectory
from wmr_controller.reference.waypoint_trajectory import WaypointTrajectory
from wmr_controller.runtime.path import ReferencePublisher
from wmr_controller.runtime.path_params import path_spec, trajectory_mapping
from wmr_controller.runtime.warnings import ThrottledWarnings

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
        self.warnings = ThrottledWarnings(self.get_logger())
        self.traj_pub = self.create_publisher(
            JointTrajectory, topics.DESIRED_TRAJECTORY, contract_qos(topics.DESIRED_TRAJECTORY)
        )
        self.path_pub = self.create_publisher(
            Path, topics.DESIRED_PATH, contract_qos(topics.DESIRED_PATH)
        )
        self.create_subscription(Path, topics.PLAN, self._on_plan, contract_qos(topics.PLAN))
        # on sim time the robot's time starts at 0 with this reference already; on the wall
        # clock the reference waits for the robot
        self._waiting_for_robot = v["start_on_odometry"] and not v["use_sim_time"]
        # on the wall clock only (raw: the bytes are not converted, only the stamp is read)
        self._odom_sub = (
            self.create_subscription(Odometry, topics.ODOM, self._on_odom, 1, raw=True)
            if self._waiting_for_robot
            else None
        )
        self.params.on_change(self._on_params_set)
        self.windows_published = 0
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
                allow_at_start=lambda: self._covered_ns,
                matched=lambda: (
                    self.count_publishers(topics.CLOCK) >= 1
                    and self.traj_pub.get_subscription_count() >= 1
                ),
            )
        self._publish_display()
        self._publish_window()
        self.timer = self.create_timer(v["publish_period"], self._publish_window)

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

    def _publish_window(self):
        grid, q, dq, d2q = self.reference.window(self.get_clock().now().nanoseconds)
        # as CDR bytes (nodes/reference_cdr.py): rclpy's conversion of a window costs ~0.6 ms
        self.traj_pub.publish(window_cdr(grid, q, dq, d2q, self.params.values["frame_id"]))
        self.windows_published += 1
        # finished through the last sample the window covers with one point to spare
        self._covered_ns = int(grid[-2])
        if self.lockstep is not None:
            self.lockstep.allow(self._covered_ns)

    def _on_odom(self, data: bytes):
        """The robot's first odometry starts the analytic reference (start_on_odometry)."""
        if not self._waiting_for_robot:
            return
        try:
            stamp = read_stamp(data)
        except CdrError:
            return  # not an odometry: still waiting for the robot's
        self._waiting_for_robot = False
        if stamp != self.reference.origin_ns:
            self.reference.restart(stamp)
            self._publish_display()
            self._publish_window()

    def _on_plan(self, msg: Path):
        """A planner's path: poses of the axle midpoint (base_link of a diff-drive robot)."""
        v = self.params.values
        try:
            points = waypoints_from_path(msg)
            traj = WaypointTrajectory(
                points, v["plan.max_speed"], v["plan.max_acceleration"], self.cg_offset
            )
        except (ConfigError, ValueError) as exc:
            self.warnings.warn("bad_plan", f"/plan refused, keeping the current reference: {exc}")
            return
        self.get_logger().info(f"/plan: {len(points)} points, {traj.duration:.2f} s")
        self._waiting_for_robot = False  # the plan is the reference from now on
        self.reference.replace(traj, self.get_clock().now().nanoseconds)
        self._publish_display()
        self._publish_window()

    def _on_params_set(self, names: set[str]):
        v = self.params.values
        self.reference.horizon_ns = int(round(v["horizon"] * NS))
        if "publish_period" in names:
            self.timer.timer_period_ns = int(round(v["publish_period"] * NS))  # in place
            self.timer.reset()

    def _lockstep_failed(self, reason: str):
        self.get_logger().error(reason)
        self.exit_code = 3
        self.done.set_result(None)


def main(args=None):
    return run_node(PathPublisherNode, args)


if __name__ == "__main__":
    sys.exit(main())
