"""The reference on the wire: trajectory_msgs/JointTrajectory windows and nav_msgs/Path.

A window holds points on a fixed grid (``spacing`` apart, counted from the trajectory's time
origin). Its header stamp is the first point's instant and ``time_from_start`` counts from it,
so a grid instant is stamp + time_from_start in exact integer nanoseconds: a controller
sampling on the grid evaluates the reference at the knots, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.topics import JOINT_NAMES, MAX_INPUT_MAGNITUDE, MAX_WINDOW_POINTS
from wmr_controller.nodes.messages import ns_to_stamp, stamp_to_ns, yaw_to_quaternion
from wmr_controller.reference.sampled import SampledTrajectory

MAX_PLAN_POSES = 10_000  # a 500 m Nav2 plan at 5 cm resolution; a WaypointTrajectory through
# them takes about 1 s to build


def window_msg(grid, q, dq, d2q, frame_id="odom") -> JointTrajectory:
    """A JointTrajectory of reference points at the grid instants (ns)."""
    msg = JointTrajectory()
    msg.header.stamp = ns_to_stamp(int(grid[0]))
    msg.header.frame_id = frame_id
    msg.joint_names = JOINT_NAMES
    points = []
    for j, offset in enumerate((grid - grid[0]).tolist()):
        p = JointTrajectoryPoint()
        p.positions = q[j].tolist()
        p.velocities = dq[j].tolist()
        p.accelerations = d2q[j].tolist()
        sec, nanosec = divmod(offset, NS)
        p.time_from_start = Duration(sec=sec, nanosec=nanosec)
        points.append(p)
    msg.points = points
    return msg


def sampled_from_msg(msg: JointTrajectory) -> tuple[int, SampledTrajectory]:
    """(header stamp ns, SampledTrajectory with times from the stamp), or ConfigError."""
    if list(msg.joint_names) != JOINT_NAMES:
        raise ConfigError(f"joint_names: expected {JOINT_NAMES}, got {list(msg.joint_names)}")
    if not msg.points:
        raise ConfigError("points: empty trajectory")
    n = len(msg.points)
    if n > MAX_WINDOW_POINTS:
        raise ConfigError(f"points: {n} points, more than {MAX_WINDOW_POINTS}")
    q, dq, d2q = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    times = np.empty(n)
    for i, p in enumerate(msg.points):
        for name, dest in (("positions", q), ("velocities", dq), ("accelerations", d2q)):
            values = getattr(p, name)
            if len(values) != 3:
                raise ConfigError(f"points[{i}].{name}: expected 3 values, got {len(values)}")
            if not all(abs(v) <= MAX_INPUT_MAGNITUDE for v in values):  # False for NaN
                raise ConfigError(
                    f"points[{i}].{name}: {list(values)} not finite or above "
                    f"{MAX_INPUT_MAGNITUDE:g} in magnitude"
                )
            dest[i] = values
        d = p.time_from_start
        times[i] = (int(d.sec) * NS + int(d.nanosec)) / NS
    return stamp_to_ns(msg.header.stamp), SampledTrajectory(times, q, dq, d2q)


def path_msg(trajectory, stamp_ns: int, duration: float, step: float, frame_id="odom") -> Path:
    """nav_msgs/Path of the CG reference over [0, duration] every ``step`` s (display)."""
    n = max(2, int(math.ceil(duration / step)) + 1)
    t = np.linspace(0.0, duration, n)
    q, _, _ = trajectory.evaluate(t)
    msg = Path()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    poses = []
    for j in range(n):
        ps = PoseStamped()
        ps.header.stamp = ns_to_stamp(stamp_ns + int(round(t[j] * NS)))
        ps.header.frame_id = frame_id
        ps.pose.position.x, ps.pose.position.y = float(q[j, 0]), float(q[j, 1])
        ps.pose.orientation = yaw_to_quaternion(float(q[j, 2]))
        poses.append(ps)
    msg.poses = poses
    return msg


def waypoints_from_path(msg: Path) -> list[tuple[float, float]]:
    """(x, y) of a planner's Path, consecutive duplicates dropped; ConfigError if unusable."""
    if len(msg.poses) > MAX_PLAN_POSES:
        raise ConfigError(f"poses: {len(msg.poses)} poses, more than {MAX_PLAN_POSES}")
    points = []
    for i, ps in enumerate(msg.poses):
        x, y = ps.pose.position.x, ps.pose.position.y
        if not (abs(x) <= MAX_INPUT_MAGNITUDE and abs(y) <= MAX_INPUT_MAGNITUDE):
            raise ConfigError(
                f"poses[{i}].pose.position: ({x}, {y}) not finite or above "
                f"{MAX_INPUT_MAGNITUDE:g} m in magnitude"
            )
        if not points or math.hypot(x - points[-1][0], y - points[-1][1]) > 1e-6:
            points.append((x, y))
    if len(points) < 2:
        raise ConfigError("poses: need at least two distinct positions")
    return points
