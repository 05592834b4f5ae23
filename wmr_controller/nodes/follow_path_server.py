"""The ``follow_path`` action (nav2_msgs/action/FollowPath) on ``path_publisher``, as Nav2's
controller_server serves it to bt_navigator.

A goal's path enters the node's plan core exactly as a /plan does (``node.take_plan``: the
same validation, smoothing, timing and join, answered on /plan_status too), so a goal that
preempts the active one is the 1 Hz re-plan case. What becomes of the goals (Nav2's goal and
progress checkers, the result codes, cancel, feedback) is runtime/follow_path.py; this module
only wires it: the action server, the robot's odometry from the node, the plan events.
A canceled or failed goal brakes the robot to rest on its path (``PlanInterface.stop``).
"""

from __future__ import annotations

import math

from nav2_msgs.action import FollowPath
from nav2_msgs.msg import SpeedLimit
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.task import Future

from wmr_controller.common.angles import quaternion_yaw
from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.nodes.messages import stamp_to_ns
from wmr_controller.runtime.follow_path import (
    ABORTED,
    CANCELED,
    NONE,
    SUCCEEDED,
    UNKNOWN,
    FollowPathCore,
    FollowPathSettings,
)
from wmr_controller.runtime.follow_path_speed import RETIMED, SpeedLimiter

ACTION_NAME = "follow_path"  # Nav2's, on the controller server
SPEED_LIMIT = "speed_limit"  # Nav2 controller_server's speed_limit_topic


class FollowPathServer:
    """Serves follow_path on ``node`` (a PathPublisherNode: its ``take_plan``, ``plans``,
    ``robot``, ``odom_ns``, ``reference``); the node calls ``on_odom`` after each /odom it
    handled and ``plan_event`` for every PlanEvent (``_handle``)."""

    def __init__(self, node, values: dict):
        self.node = node
        self.core = FollowPathCore(FollowPathSettings.from_values(values), values["frame_id"])
        self.d = values["robot.cg_offset"]
        self._results: dict = {}  # goal id (bytes) -> Future of its Ending
        self._handles: dict = {}  # goal id -> its ServerGoalHandle
        self._taking = False  # a goal's own path is in the plan core now
        self._goal_stamp = None  # the active goal's path stamp (its PlanEvents carry it)
        self.starts = []  # (robot time ns, goal id) of every goal, in order
        self.endings = []  # (robot time ns, Ending) of every goal, in order
        self.server = ActionServer(
            node,
            FollowPath,
            ACTION_NAME,
            execute_callback=self._execute,
            goal_callback=self._goal,
            handle_accepted_callback=self._accepted,
            cancel_callback=self._cancel,
        )
        self.active = False  # goals only while active (the node's lifecycle)
        self.speed = SpeedLimiter()
        self._speed_sub = node.create_subscription(
            SpeedLimit, SPEED_LIMIT, self._on_speed_limit, 10
        )
        self._watch = None
        if node.lockstep is None:  # in lockstep robot time stops with the odometry
            self._watch = node.create_timer(0.1, self._watch_odometry)

    def destroy(self) -> None:
        self._finish_ending(self.core.fault(UNKNOWN, "the follow_path server is shutting down"))
        if self._watch is not None:
            self.node.destroy_timer(self._watch)
        self.node.destroy_subscription(self._speed_sub)
        self.server.destroy()

    def activate(self) -> None:
        self.active = True

    def deactivate(self, reason: str) -> None:
        """No more goals; the active one ends aborted (as Nav2's deactivated action server
        ends it) and the robot brakes to rest on its path."""
        self.active = False
        self._end(self.core.fault(NONE, reason), stop=True)

    # -- goals -------------------------------------------------------------------------------
    def _goal(self, request) -> GoalResponse:
        """Every goal while active, as Nav2's controller server; none while inactive."""
        if self.active:
            return GoalResponse.ACCEPT
        self.node.get_logger().warning("follow_path goal rejected: the server is not active")
        return GoalResponse.REJECT

    def _accepted(self, handle) -> None:
        goal_id = bytes(handle.goal_id.uuid)
        request = handle.request
        self._handles[goal_id] = handle
        self._results[goal_id] = Future()
        handle.execute()  # its result waits for the Ending
        goal = {
            "controller_id": request.controller_id,
            "goal_checker_id": request.goal_checker_id,
            "progress_checker_id": request.progress_checker_id,
            "frame_id": request.path.header.frame_id,
            "poses": goal_poses(request.path),
        }
        now = self.node._now_ns()
        self.starts.append((now, goal_id))
        endings, take = self.core.start(goal_id, goal, now)
        for ending in endings:
            self._finish_ending(ending)
        if not take:
            self._stop(endings[-1].error_msg)
            return
        self._goal_stamp = stamp_to_ns(request.path.header.stamp)
        self._taking = True
        try:
            self.node.take_plan(request.path, ACTION_NAME)
        finally:
            self._taking = False

    def _cancel(self, handle) -> CancelResponse:
        if not self.core.cancel(bytes(handle.goal_id.uuid)):
            return CancelResponse.REJECT
        self._stop("follow_path goal canceled")
        return CancelResponse.ACCEPT

    async def _execute(self, handle):
        goal_id = bytes(handle.goal_id.uuid)
        ending = await self._results[goal_id]
        del self._results[goal_id], self._handles[goal_id]
        if ending.state == SUCCEEDED:
            handle.succeed()
        elif ending.state == CANCELED:
            handle.canceled()
        else:
            handle.abort()
        return FollowPath.Result(error_code=ending.error_code, error_msg=ending.error_msg)

    def _finish_ending(self, ending) -> None:
        if ending is None:
            return
        self.endings.append((self.node._now_ns(), ending))
        future = self._results.get(ending.goal_id)
        if future is not None and not future.done():
            future.set_result(ending)
        text = f"follow_path goal {ending.state}"
        if ending.error_code != NONE or ending.error_msg:
            text += f" ({ending.error_code}): {ending.error_msg}"
        log = self.node.get_logger()
        if ending.state != ABORTED or ending.error_code == NONE:
            log.info(text)
        else:  # its own call site: rclpy refuses two severities from one
            log.warning(text)

    def _end(self, ending, stop: bool) -> None:
        self._finish_ending(ending)
        if ending is not None and stop:
            self._stop(ending.error_msg)

    def _stop(self, reason: str) -> None:
        node = self.node
        node._handle(node.plans.stop(reason, node._now_ns(), node.robot))

    # -- the node's events -------------------------------------------------------------------
    def plan_event(self, event) -> None:
        """A PlanEvent of the node: the active goal's (its own path, or the plan core's check
        of it), or a /plan that replaced the goal's path (the goal is then aborted)."""
        if self.core.active is None or event.status == "stopped" and self._stopping(event):
            return
        if event.info.get("join") == RETIMED:  # a speed limit: not the goal's plan
            return
        if self._taking or event.stamp_ns in (0, self._goal_stamp):
            self._end(self.core.planned(event.status, event.reason), stop=False)
        elif event.status == "accepted":
            self._end(self.core.fault(NONE, "a /plan replaced the goal's path"), stop=False)

    def _stopping(self, event) -> bool:
        """A stop this server asked for (its own cancel or failure): not the goal's plan."""
        return event.stamp_ns == 0 and self.core.active.canceling

    def on_odom(self, stamp_ns: int, robot) -> None:
        """The robot's state at robot time stamp_ns (RobotState of the CG)."""
        node = self.node
        node._handle(self.speed.retry(node.plans, stamp_ns))  # a limit after a ramp
        if self.core.active is None or robot is None:
            return
        th = robot.theta
        xy = (robot.x - self.d * math.cos(th), robot.y - self.d * math.sin(th))
        traj = node.reference.trajectory
        end = None if traj.duration is None else node.reference.origin_ns + traj.duration * NS
        at_rest = end is not None and stamp_ns >= end
        handle = self._handles.get(self.core.active.goal_id)
        ending, feedback = self.core.sample(stamp_ns, xy, th, robot.v, robot.omega, at_rest)
        if ending is not None:
            self._end(ending, stop=ending.state == ABORTED)
        elif feedback is not None and handle is not None:
            handle.publish_feedback(
                FollowPath.Feedback(
                    distance_to_goal=feedback.distance_to_goal, speed=feedback.speed
                )
            )

    def _on_speed_limit(self, msg: SpeedLimit) -> None:
        """Nav2's speed limit (percentage or m/s, 0: none) on the reference under way and the
        plans to come (runtime/follow_path_speed.py)."""
        node = self.node
        try:
            event = self.speed.apply(
                node.plans,
                node.params.values,
                msg.percentage,
                msg.speed_limit,
                node._now_ns(),
            )
        except ConfigError as exc:
            node.warnings.warn("speed_limit", f"{SPEED_LIMIT} refused: {exc}")
            return
        node.get_logger().info(f"{SPEED_LIMIT}: {self.speed.max_speed:.3g} m/s from now on")
        node._handle(event)

    def fault(self, code: int, reason: str) -> None:
        """A fault of the node (a lockstep failure): the active goal ends aborted."""
        self._end(self.core.fault(code, reason), stop=True)

    def _watch_odometry(self) -> None:
        self._end(self.core.odometry_age(self.node._now_ns(), self.node.odom_ns), stop=True)


def goal_poses(path) -> list:
    """[x, y, yaw] of a goal path's poses for the goal's checks (the goal pose, the distance
    left); the plan core validates the path itself (a bad orientation: yaw 0 here)."""
    out = []
    for ps in path.poses:
        p, o = ps.pose.position, ps.pose.orientation
        yaw = quaternion_yaw(o.x, o.y, o.z, o.w)
        out.append([p.x, p.y, 0.0 if yaw is None else yaw])
    return out
