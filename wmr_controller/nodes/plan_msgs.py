"""Plans on the wire: nav_msgs/Path <-> poses, the plan status (/plan_status), and who
publishes plans without taking part in a lockstep run.

A plan's poses are the AXLE MIDPOINT of the robot (Nav2's ``base_link`` of a diff-drive
robot), yaw its heading (a reverse segment has the yaw opposite to its motion); the CG is
``robot.cg_offset`` ahead of it. The status answers each plan (docs/navigation.md): a
diagnostic_msgs/DiagnosticStatus, ``name`` "path_publisher/plan", level OK (accepted,
unchanged, canceled, rejoined), WARN (deferred), ERROR (refused, stopped), ``message`` the
reason, and ``values``: status, stamp (the plan's header stamp, ns), duration (s), join, take
(s from the switch until the reference is within plan.corridor of the plan, for good).
"""

from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from wmr_controller.common import topics
from wmr_controller.common.errors import ConfigError
from wmr_controller.nodes.messages import ns_to_stamp
from wmr_controller.runtime.path_plans import outside_planners

STATUS_NAME = "path_publisher/plan"
LEVELS = {
    "accepted": DiagnosticStatus.OK,
    "unchanged": DiagnosticStatus.OK,
    "canceled": DiagnosticStatus.OK,
    "rejoined": DiagnosticStatus.OK,
    "deferred": DiagnosticStatus.WARN,
    "refused": DiagnosticStatus.ERROR,
    "stopped": DiagnosticStatus.ERROR,
}


def poses_from_path(msg: Path, max_poses: int) -> np.ndarray:
    """(n, 3) [x, y, yaw] of a Path's poses; ConfigError naming the first unusable one (a
    non-unit orientation) or a plan over max_poses. Finite values are checked downstream
    (reference.plan_geometry.plan_poses)."""
    n = len(msg.poses)
    if n > max_poses:
        raise ConfigError(f"poses: {n} poses, more than plan.max_poses {max_poses}")
    a = np.empty((n, 7))
    for i, ps in enumerate(msg.poses):
        p, o = ps.pose.position, ps.pose.orientation
        a[i] = (p.x, p.y, p.z, o.x, o.y, o.z, o.w)
    x, y, z, w = a[:, 3], a[:, 4], a[:, 5], a[:, 6]
    with np.errstate(invalid="ignore", over="ignore"):
        norm2 = x * x + y * y + z * z + w * w
        bad = ~(np.abs(norm2 - 1.0) <= 1e-3)  # NaN too
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise ConfigError(
            f"poses[{i}].pose.orientation: {a[i, 3:].tolist()} is not a unit quaternion"
        )
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.column_stack([a[:, 0], a[:, 1], yaw])


def path_from_poses(poses, stamp_ns: int, frame_id: str = "odom") -> Path:
    """A nav_msgs/Path of poses (n, 3) [x, y, yaw] (what a planner publishes)."""
    msg = Path()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    out = []
    for x, y, yaw in np.asarray(poses, dtype=float).tolist():
        ps = PoseStamped()
        ps.header = msg.header
        ps.pose.position.x, ps.pose.position.y = x, y
        ps.pose.orientation.z, ps.pose.orientation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
        out.append(ps)
    msg.poses = out
    return msg


def status_msg(status: str, reason: str, stamp_ns: int, info: dict) -> DiagnosticStatus:
    """The /plan_status answer to a plan (or to the node's own rejoin / stop)."""
    values = [KeyValue(key="status", value=status), KeyValue(key="stamp", value=str(stamp_ns))]
    if "duration" in info:
        values.append(KeyValue(key="duration", value=f"{info['duration']:.6f}"))
    if info.get("join"):
        values.append(KeyValue(key="join", value=str(info["join"])))
    if "take" in info:
        values.append(KeyValue(key="take", value=f"{info['take']:.3f}"))
    return DiagnosticStatus(
        level=LEVELS[status], name=STATUS_NAME, message=reason or status, values=values
    )


def status_fields(msg: DiagnosticStatus) -> dict:
    """{key: value} of a /plan_status message (stamp as int ns)."""
    out = {kv.key: kv.value for kv in msg.values}
    try:
        out["stamp"] = int(out.get("stamp", "0"))
    except ValueError:
        out["stamp"] = 0
    out["message"] = msg.message
    return out


def outside_planners_named(node) -> dict[str, str]:
    """{node name: warning} of each node that publishes /plan into a lockstep run without
    taking part in its handshake (no /lockstep/ack of its own, docs/nodes.md): robot time
    does not wait for its plans."""
    graph = node.get_publishers_info_by_topic
    plans = [i.node_name for i in graph(topics.PLAN)]
    acks = [i.node_name for i in graph(topics.LOCKSTEP_ACK)]
    return {
        name: f"lockstep: {name} publishes /plan without taking part in the handshake "
        "(docs/nodes.md): robot time does not wait for its plans, so when they take effect "
        "depends on the load"
        for name in outside_planners(plans, acks)
    }
