"""``nav_client``'s follow_path side: its plans sent as nav2_msgs/action/FollowPath goals, as
Nav2's bt_navigator sends them to the controller server (a goal, then each re-plan a new
goal that preempts it), and every goal's result reported (status, error_code, error_msg)."""

from __future__ import annotations

from nav2_msgs.action import FollowPath
from rclpy.action import ActionClient

from wmr_controller.nodes.follow_path_server import ACTION_NAME

STATUS_NAMES = {4: "succeeded", 5: "canceled", 6: "aborted"}  # action_msgs/GoalStatus


class FollowPathClient:
    """Sends goals on ``node``; ``on_result(stamp_ns, status, result)`` for each goal's end
    (stamp: its path's header stamp), ``results`` keeps them all."""

    def __init__(self, node, on_result):
        self.node = node
        self.client = ActionClient(node, FollowPath, ACTION_NAME)
        self.on_result = on_result
        self.results = []  # (stamp ns, status name, error_code, error_msg), in order of ending

    def ready(self) -> bool:
        return self.client.server_is_ready()

    def send(self, path, stamp_ns: int, controller_id: str = "") -> None:
        """A goal with this nav_msgs/Path (stamped stamp_ns)."""
        goal = FollowPath.Goal(path=path, controller_id=controller_id)
        future = self.client.send_goal_async(goal)
        future.add_done_callback(lambda f: self._accepted(f, stamp_ns))

    def _accepted(self, future, stamp_ns: int) -> None:
        handle = future.result()
        if not handle.accepted:  # Nav2's controller server accepts every goal; ours too
            self._ended(stamp_ns, "rejected", FollowPath.Result.UNKNOWN, "goal rejected")
            return
        handle.get_result_async().add_done_callback(lambda f: self._result(f, stamp_ns))

    def _result(self, future, stamp_ns: int) -> None:
        response = future.result()
        status = STATUS_NAMES.get(response.status, f"status {response.status}")
        self._ended(stamp_ns, status, response.result.error_code, response.result.error_msg)

    def _ended(self, stamp_ns, status, code, message) -> None:
        self.results.append((stamp_ns, status, code, message))
        self.on_result(stamp_ns, status, code, message)
