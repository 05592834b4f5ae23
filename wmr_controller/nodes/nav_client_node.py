"""``nav_client``: an example navigation client (what Nav2's planner does to a controller).

Sends a planner's path on /plan (nav_msgs/Path, poses of the axle midpoint, stamped with the
robot time it was planned at) and re-plans it every ``period`` from the robot's pose (/odom);
reads path_publisher's answers on /plan_status. The plans and their timing: runtime/nav_client.py.
In lockstep a sample at which it plans is finished once path_publisher has answered that
plan, so the switch happens at the same sample in every run.
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.task import Future

from wmr_controller.common import topics
from wmr_controller.nodes.follow_path_client import FollowPathClient
from wmr_controller.nodes.lockstep import RunRole
from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.messages import stamp_to_ns
from wmr_controller.nodes.plan_msgs import path_from_poses, status_fields
from wmr_controller.nodes.qos import contract_qos
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.runtime.nav_client import NavClientCore, nav_client_spec
from wmr_controller.runtime.path_plans import robot_from_odometry
from wmr_controller.runtime.warnings import ThrottledWarnings


class NavClientNode(Node):
    spec = staticmethod(nav_client_spec)

    def __init__(self, **kwargs):
        super().__init__("nav_client", **kwargs)
        self.params = DeclaredParameters(self, nav_client_spec())
        v = self.params.values
        self.core = NavClientCore(v)
        self.warnings = ThrottledWarnings(self.get_logger())
        self.plan_pub = self.create_publisher(Path, topics.PLAN, contract_qos(topics.PLAN))
        self.create_subscription(Odometry, topics.ODOM, self._on_odom, contract_qos(topics.ODOM))
        self.create_subscription(
            DiagnosticStatus, topics.PLAN_STATUS, self._on_status, contract_qos(topics.PLAN_STATUS)
        )
        self.sent = []  # (robot time ns, poses) of every plan sent
        self.statuses = []  # the /plan_status answers, as status_fields dicts
        self.exit_code = 0
        self.done = Future()
        self._awaiting = None  # lockstep: the stamp of a plan not answered yet
        self.action = None  # interface follow_path: the goals' client (nodes/follow_path_client)
        self._finished = False  # a follow_path goal ended other than preempted: no more plans
        if v["interface"] == "follow_path":
            self.action = FollowPathClient(self, self._on_result)
        self.role = RunRole(
            self,
            v,
            lambda: self._awaiting is None,
            (self.plan_pub,),
            allow_at_start=lambda: -1,  # t = 0 is a plan's sample: not before it is sent
            ready=None if self.action is None else self.action.ready,  # its server seen too
        )
        self.lockstep = self.role.lockstep
        self.get_logger().info(
            f"{v['source']}: {len(self.core.poses)} poses, mode {v['mode']} every {v['period']} s"
        )

    def _on_odom(self, msg: Odometry):
        p, o, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        robot = robot_from_odometry(p.x, p.y, (o.x, o.y, o.z, o.w), tw.linear.x, tw.angular.z)
        stamp = stamp_to_ns(msg.header.stamp)
        if robot is not None or self.lockstep is None:  # lockstep: a usable sample only
            self.role.robot_time(stamp)
        if robot is None:
            self.warnings.warn("bad_odometry", "/odom refused: not unit quaternion or not finite")
            self._allow(stamp)
            return
        send = self.core.sample(stamp, robot)  # its goal check runs at every /odom
        if self._finished:  # a follow_path goal ended: no more plans
            send = None
        if send is not None:
            path = path_from_poses(send.poses, stamp, self.params.values["frame_id"])
            if self.action is not None:
                self.action.send(path, stamp)
            else:
                self.plan_pub.publish(path)
            self.sent.append((stamp, send.poses))
            if self.lockstep is not None:
                self._awaiting = stamp
                return
        self._allow(stamp)
        if self.core.goal_reached and self.params.values["exit_at_goal"] and not self.done.done():
            self.get_logger().info("goal reached")
            self.done.set_result(None)

    def _allow(self, stamp: int):
        if self.lockstep is not None and self._awaiting is None:
            self.lockstep.allow(stamp)

    def _on_status(self, msg: DiagnosticStatus):
        fields = status_fields(msg)
        self.statuses.append(fields)
        if fields.get("status") in ("refused", "stopped"):
            self.warnings.warn("plan_refused", f"path_publisher: {fields['message']}")
        if self._awaiting is not None and fields["stamp"] == self._awaiting:
            stamp, self._awaiting = self._awaiting, None
            self._allow(stamp)

    def _on_result(self, stamp: int, status: str, code: int, message: str):
        """A follow_path goal ended: reported; a preempted one (aborted, no error) is the
        re-plan; any other end stops the plans, as bt_navigator's would."""
        if status == "aborted" and code == 0:
            pass
        elif status == "succeeded":
            self.get_logger().info("follow_path: goal succeeded")
            self._finished = True
        else:
            self.get_logger().warning(f"follow_path: goal {status}, error_code {code}: {message}")
            self._finished = True
        if self._awaiting is not None and stamp == self._awaiting:  # a goal the core never had
            self._awaiting = None
            self._allow(stamp)
        if self._finished and self.params.values["exit_at_goal"] and not self.done.done():
            self.exit_code = 0 if status == "succeeded" else 1
            self.done.set_result(None)


def main(args=None):
    return run_node(NavClientNode, args)  # a bad path file: one line, exit code 2


if __name__ == "__main__":
    sys.exit(main())
