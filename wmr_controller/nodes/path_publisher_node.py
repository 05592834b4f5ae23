"""``path_publisher``: the navigation interface. Publishes the desired trajectory.

Sources: an analytic trajectory from the ``trajectory.*`` parameters (the paper's families,
line, circle, figure-eight, waypoints), replaced whenever a planner publishes a nav_msgs/Path on
/plan (turned into a smooth trajectory under ``plan.max_speed`` / ``plan.max_acceleration``,
starting at the time it arrives).

Publishes /desired_trajectory (trajectory_msgs/JointTrajectory windows: points every
``point_spacing`` over ``horizon``, republished every ``publish_period``, transient local) and
/desired_path (nav_msgs/Path of the whole reference, transient local, for display).
"""

from __future__ import annotations

import sys

from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from wmr_controller.common.errors import ConfigError
from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.reference_msgs import (
    MAX_WINDOW_POINTS,
    path_msg,
    trajectory_window,
    waypoints_from_path,
)
from wmr_controller.nodes.ros_params import Param, declare
from wmr_controller.reference.registry import TRAJECTORY_TYPES, make_trajectory, trajectory_keys
from wmr_controller.reference.waypoint_trajectory import WaypointTrajectory
from wmr_controller.runtime.warnings import ThrottledWarnings
from wmr_sim.robot_file import robot_from_parameter_file

NS = 1_000_000_000
MAX_PATH_POSES = 2_000  # /desired_path is for display: a longer reference gets sparser poses
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
NUMBER_KEYS = (
    "c",
    "c1",
    "c2",
    "c3",
    "speed",
    "heading",
    "radius",
    "size",
    "peak_speed",
    "max_speed",
    "max_acceleration",
)
ARRAY_KEYS = {
    "points": "[x0, y0, x1, y1, ...] m",
    "start": "[x, y] m",
    "center": "[x, y] m",
    "pose": "[x, y, theta]",
}


def path_publisher_params() -> list[Param]:
    params = [
        Param(
            "trajectory.type",
            "figure_eight",
            "Analytic reference.",
            choices=TRAJECTORY_TYPES,
            read_only=True,
        ),
        Param(
            "point_spacing",
            0.02,
            "Time between reference points; the controller's T [s].",
            1e-4,
            10.0,
            read_only=True,
        ),
        Param("horizon", 2.0, "Look-ahead of each window [s].", 0.01, 3600.0),
        Param("publish_period", 0.5, "Window republish period [s].", 1e-3, 60.0),
        Param("plan.max_speed", 0.5, "Speed limit for /plan paths [m/s].", 1e-3, 10.0),
        Param(
            "plan.max_acceleration", 0.5, "Acceleration limit for /plan paths [m/s^2].", 1e-3, 20.0
        ),
        Param("frame_id", "odom", "Frame of the reference."),
        Param(
            "display_duration",
            60.0,
            "Length of /desired_path for unbounded references [s].",
            0.1,
            3600.0,
        ),
        Param(
            "robot.cg_offset",
            robot_from_parameter_file().cg_offset,
            "CG ahead of the axle, for the feasible families [m].",
            read_only=True,
        ),
    ]
    params += [
        Param(f"trajectory.{k}", 0.0, f"trajectory parameter {k} (SI units).", read_only=True)
        for k in NUMBER_KEYS
    ]
    params += [
        Param(
            f"trajectory.{k}",
            [0.0] * (3 if k == "pose" else 2),
            f"trajectory parameter {k}: {unit}.",
            read_only=True,
        )
        for k, unit in ARRAY_KEYS.items()
    ]
    return params


def spec_from_params(values: dict) -> dict:
    """The scenario-style trajectory mapping for ``trajectory.type``'s own keys."""
    kind = values["trajectory.type"]
    spec = {"type": kind}
    for key in trajectory_keys(kind):
        value = values[f"trajectory.{key}"]
        if key == "points":
            flat = list(value)
            if len(flat) % 2:
                raise ConfigError("trajectory.points: expected [x0, y0, x1, y1, ...]")
            value = [flat[i : i + 2] for i in range(0, len(flat), 2)]
        elif key in ARRAY_KEYS:
            value = list(value)
        spec[key] = value
    return spec


class PathPublisherNode(Node):
    def __init__(self, **kwargs):
        super().__init__("path_publisher", **kwargs)
        self.values = declare(self, path_publisher_params(), extra_check=self._window_problem)
        v = self.values
        self.cg_offset = v["robot.cg_offset"]
        self.trajectory = make_trajectory(spec_from_params(v), self.cg_offset)
        self.spacing_ns = int(round(v["point_spacing"] * NS))
        self.warnings = ThrottledWarnings(self.get_logger())
        self.traj_pub = self.create_publisher(JointTrajectory, "/desired_trajectory", LATCHED)
        self.path_pub = self.create_publisher(Path, "/desired_path", LATCHED)
        self.create_subscription(Path, "/plan", self._on_plan, 10)
        self.add_post_set_parameters_callback(self._on_params_set)
        self.windows_published = 0
        self._start(self.trajectory, self.get_clock().now().nanoseconds)
        self.timer = self.create_timer(v["publish_period"], self._publish_window)

    def _start(self, trajectory, origin_ns: int):
        self.trajectory, self.origin_ns = trajectory, origin_ns
        duration = trajectory.duration or self.values["display_duration"]
        self.path_pub.publish(
            path_msg(
                trajectory,
                origin_ns,
                duration,
                max(0.1, duration / MAX_PATH_POSES),
                self.values["frame_id"],
            )
        )
        self._publish_window()

    def _publish_window(self):
        now = max(self.get_clock().now().nanoseconds, self.origin_ns)
        horizon_ns = int(round(self.values["horizon"] * NS))
        self.traj_pub.publish(
            trajectory_window(
                self.trajectory,
                self.origin_ns,
                now,
                self.spacing_ns,
                horizon_ns,
                self.values["frame_id"],
            )
        )
        self.windows_published += 1

    def _on_plan(self, msg: Path):
        try:
            points = waypoints_from_path(msg)
            traj = WaypointTrajectory(
                points,
                self.values["plan.max_speed"],
                self.values["plan.max_acceleration"],
                self.cg_offset,
            )
        except (ConfigError, ValueError) as exc:
            self.warnings.warn("bad_plan", f"/plan refused, keeping the current reference: {exc}")
            return
        now = self.get_clock().now().nanoseconds
        origin = now - now % self.spacing_ns  # keep the grid on multiples of the spacing
        self.get_logger().info(f"/plan: {len(points)} points, {traj.duration:.2f} s")
        self._start(traj, origin)

    def _window_problem(self, changes: dict) -> str | None:
        """Why horizon / point_spacing would give too many points per window, or None."""
        values = {**getattr(self, "values", {}), **changes}
        horizon, spacing = values["horizon"], values["point_spacing"]
        points = int(round(horizon * NS)) // int(round(spacing * NS)) + 2
        if points > MAX_WINDOW_POINTS:
            return (
                f"horizon: {horizon} s every point_spacing {spacing} s is {points} points per "
                f"window, more than {MAX_WINDOW_POINTS}"
            )
        return None

    def _on_params_set(self, params):
        for p in params:
            self.values[p.name] = p.value
        if any(p.name == "publish_period" for p in params):
            self.timer.cancel()
            self.timer = self.create_timer(self.values["publish_period"], self._publish_window)


def main(args=None):
    return run_node(PathPublisherNode, args)


if __name__ == "__main__":
    sys.exit(main())
