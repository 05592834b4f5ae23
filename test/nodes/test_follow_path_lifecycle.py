"""path_publisher as a managed node (``lifecycle:=true``), driven as Nav2's lifecycle_manager
drives controller_server: every transition through the standard lifecycle services
(lifecycle_msgs/srv/ChangeState, GetState on /path_publisher/...), the follow_path action
answering goals only while active, a deactivation ending the active goal and braking the robot
to rest on its path, a configure that fails saying why."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("nav2_msgs", reason="nav2_msgs not built: run scripts/setup.sh")

from lifecycle_msgs.msg import State, Transition  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetState  # noqa: E402
from nodes_harness import spin_until  # noqa: E402
from test_follow_path_action import PLAN, Loop  # noqa: E402

from wmr_controller.reference.plan_geometry import polyline_distance  # noqa: E402

A_MAX, BLEND, SMOOTHING = 0.5, 2.0, 0.5  # plan.max_acceleration, blend_time, smoothing_time


class Manager:
    """What Nav2's lifecycle_manager calls on a managed node: change_state and get_state."""

    def __init__(self, loop, name="path_publisher"):
        self.loop = loop
        node = loop.client_node
        self.change = node.create_client(ChangeState, f"/{name}/change_state")
        self.get = node.create_client(GetState, f"/{name}/get_state")
        ready = lambda: self.change.service_is_ready() and self.get.service_is_ready()  # noqa: E731
        assert spin_until(loop.executor, ready, 10.0), "no lifecycle services"

    def _call(self, client, request):
        future = client.call_async(request)
        assert spin_until(self.loop.executor, future.done, 10.0), "no answer"
        return future.result()

    def state(self) -> str:
        return self._call(self.get, GetState.Request()).current_state.label

    def transition(self, transition_id: int) -> bool:
        request = ChangeState.Request(transition=Transition(id=transition_id))
        return self._call(self.change, request).success


def goal_accepted(loop, poses) -> tuple[bool, object]:
    from nav2_msgs.action import FollowPath  # noqa: PLC0415

    from wmr_controller.nodes.plan_msgs import path_from_poses  # noqa: PLC0415

    stamp = loop.odom[-1][0] if loop.odom else 0
    assert spin_until(loop.executor, loop.client.server_is_ready, 10.0), "no follow_path server"
    future = loop.client.send_goal_async(FollowPath.Goal(path=path_from_poses(poses, stamp)))
    assert spin_until(loop.executor, future.done, 10.0)
    return future.result().accepted, future.result()


@pytest.mark.timeout(180)
def test_every_transition_through_the_lifecycle_services(ros_context):
    loop = Loop(ros_context, path={"lifecycle": True})
    try:
        node = loop.nodes["path_publisher"]
        manager = Manager(loop)
        assert manager.state() == "unconfigured" and node.follow_path is None
        assert manager.transition(Transition.TRANSITION_CONFIGURE)
        assert manager.state() == "inactive"
        loop.spin_for(0.2)
        accepted, _ = goal_accepted(loop, PLAN)
        assert not accepted  # inactive: as Nav2's server, every goal rejected
        assert manager.transition(Transition.TRANSITION_ACTIVATE)
        assert manager.state() == "active"
        accepted, handle = goal_accepted(loop, PLAN)
        assert accepted
        loop.spin_for(4.0)
        k = len(loop.odom) - 1
        assert abs(loop.odom[k][4]) > 0.1  # driving
        assert manager.transition(Transition.TRANSITION_DEACTIVATE)
        assert manager.state() == "inactive"
        res = loop.result(handle)
        assert res.status == 6 and res.result.error_msg == "path_publisher deactivated"
        # the robot brakes to rest on its path, within the braking distance of the limits
        assert spin_until(
            loop.executor,
            lambda: len(loop.odom) > k + 50 and max(abs(o[4]) for o in loop.odom[-25:]) < 0.01,
            60.0,
        ), "the robot did not come to rest"
        after = np.array([o[1:5] for o in loop.odom[k:]])
        v0 = np.abs(after[:, 3]).max()
        travelled = float(np.hypot(*np.diff(after[:, :2], axis=0).T).sum())
        assert travelled <= v0 * BLEND + v0 * v0 / A_MAX + v0 * SMOOTHING + 0.05
        assert polyline_distance(after[-1:, :2], PLAN[:, :2])[0] <= 0.05
        assert math.hypot(*(after[-1, :2] - PLAN[-1, :2])) > 0.25  # stopped short of the goal
        accepted, _ = goal_accepted(loop, PLAN)
        assert not accepted
        # active again: goals are served again
        assert manager.transition(Transition.TRANSITION_ACTIVATE)
        accepted, handle = goal_accepted(loop, PLAN)
        assert accepted
        assert manager.transition(Transition.TRANSITION_DEACTIVATE)
        assert loop.result(handle).status == 6
        assert manager.transition(Transition.TRANSITION_CLEANUP)
        assert manager.state() == "unconfigured" and node.follow_path is None
        assert manager.transition(Transition.TRANSITION_CONFIGURE)
        assert manager.transition(Transition.TRANSITION_INACTIVE_SHUTDOWN)
        assert manager.state() == "finalized" and node.follow_path is None
    finally:
        loop.close()


@pytest.mark.timeout(60)
def test_a_configure_that_fails_says_why_and_leaves_the_node_unconfigured(ros_context):
    loop = Loop(ros_context, path={"lifecycle": True, "follow_path.controller_laws": ["mppi"]})
    try:
        manager = Manager(loop)
        assert not manager.transition(Transition.TRANSITION_CONFIGURE)
        assert manager.state() == "unconfigured"
        problem = loop.nodes["path_publisher"].lifecycle_problem
        assert problem.startswith("configure failed: follow_path.controller_laws")
        assert "'mppi'" in problem
    finally:
        loop.close()


def test_unmanaged_it_is_active_from_the_start_and_a_bad_law_ends_it(ros_context):
    from nodes_harness import make_nodes  # noqa: PLC0415

    from wmr_controller.common.errors import ConfigError  # noqa: PLC0415

    (node,) = make_nodes(ros_context, {}, ("path_publisher",)).values()
    try:
        assert node.follow_path is not None and node.follow_path.active
        assert "/path_publisher/change_state" not in dict(node.get_service_names_and_types())
    finally:
        node.destroy_node()
    bad = {"path_publisher": {"follow_path.controller_laws": ["mppi"]}}
    with pytest.raises(ConfigError, match="configure failed: follow_path.controller_laws"):
        make_nodes(ros_context, bad, ("path_publisher",))


def test_state_ids_are_lifecycle_msgs():
    assert (State.PRIMARY_STATE_UNCONFIGURED, State.PRIMARY_STATE_ACTIVE) == (1, 3)
