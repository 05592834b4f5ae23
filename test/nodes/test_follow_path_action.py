"""The follow_path action on path_publisher, in-process: plant_sim, ct_controller and
path_publisher in lockstep, a client node calling nav2_msgs/action/FollowPath as bt_navigator
does. The goals' outcomes (result codes, reasons, the robot's pose at the end) are checked
against the goal checker's tolerances and the plan's limits, not against recorded runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("nav2_msgs", reason="nav2_msgs not built: run scripts/setup.sh")

from nav2_msgs.action import FollowPath  # noqa: E402
from nav2_msgs.msg import SpeedLimit  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from nodes_harness import executor_with, make_nodes, spin_until  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from wmr_controller.common.constants import NS  # noqa: E402
from wmr_controller.common.topics import WHEEL_COMMANDS  # noqa: E402
from wmr_controller.model.robot_file import robot_from_parameter_file  # noqa: E402
from wmr_controller.nodes.messages import quaternion_to_yaw, stamp_to_ns  # noqa: E402
from wmr_controller.nodes.plan_msgs import path_from_poses  # noqa: E402
from wmr_controller.reference.plan_examples import example_case  # noqa: E402
from wmr_controller.sim.plan_closed_loop import start_pose  # noqa: E402
from wmr_controller.sim.scenario import parse_scenario  # noqa: E402
from wmr_controller.tools.scenario_params import node_parameters  # noqa: E402

D = robot_from_parameter_file().cg_offset
PLAN = example_case("zigzag")[0]  # 10 poses, about 16 s


class Loop:
    """The three nodes in lockstep from the zigzag's start, a FollowPath client, /odom."""

    def __init__(self, context, max_time=120.0, plant=None, path=None, plan=PLAN):
        start = start_pose(plan, D)
        scenario = parse_scenario(
            {
                "controller": {"type": "backstepping_ct", "sample_period": 0.02},
                "trajectory": {"type": "hold", "pose": list(start)},
                "initial_state": {"x": start[0], "y": start[1], "theta": start[2]},
                "duration": max_time,
                "integration_step": 0.002,
            }
        )
        params = node_parameters(scenario, "lockstep", max_time)
        params["path_publisher"]["lockstep.lag"] = 0.0
        params["plant_sim"]["min_odom_subscribers"] = 3  # controller, path publisher, client
        params["plant_sim"].update(plant or {})
        params["path_publisher"].update(path or {})
        self.nodes = make_nodes(context, params)
        self.client_node = Node("bt_navigator", context=context)
        self.client = ActionClient(self.client_node, FollowPath, "follow_path")
        self.odom = []
        self.client_node.create_subscription(Odometry, "/odom", self._on_odom, 1000)
        self.executor = executor_with(context, [*self.nodes.values(), self.client_node])
        self.feedback = []

    def _on_odom(self, m):
        p, tw = m.pose.pose.position, m.twist.twist
        yaw = quaternion_to_yaw(m.pose.pose.orientation)
        x, y = p.x - D * math.cos(yaw), p.y - D * math.sin(yaw)  # the axle point
        self.odom.append((stamp_to_ns(m.header.stamp), x, y, yaw, tw.linear.x, tw.angular.z))

    def send(self, poses, **fields):
        stamp = self.odom[-1][0] if self.odom else 0
        goal = FollowPath.Goal(path=path_from_poses(poses, stamp, "odom"), **fields)
        assert self.client.wait_for_server(timeout_sec=0.0) or spin_until(
            self.executor, lambda: self.client.server_is_ready(), 10.0
        )
        future = self.client.send_goal_async(goal, feedback_callback=self.feedback.append)
        assert spin_until(self.executor, future.done, 10.0)
        handle = future.result()
        assert handle.accepted  # Nav2's controller server accepts every goal
        return handle

    def result(self, handle, timeout=120.0):
        future = handle.get_result_async()
        assert spin_until(self.executor, future.done, timeout), "no result"
        return future.result()

    def spin_for(self, robot_seconds, timeout=60.0):
        t0 = self.odom[-1][0] if self.odom else 0
        end = t0 + robot_seconds * NS
        assert spin_until(self.executor, lambda: self.odom and self.odom[-1][0] >= end, timeout)

    def close(self):
        self.executor.shutdown()
        for node in (*self.nodes.values(), self.client_node):
            node.destroy_node()


@pytest.fixture
def loop(ros_context):
    lp = Loop(ros_context)
    try:
        yield lp
    finally:
        lp.close()


@pytest.mark.timeout(120)
def test_a_goal_succeeds_inside_the_goal_checkers_tolerances(loop):
    handle = loop.send(PLAN)
    res = loop.result(handle)
    assert res.status == 4  # GoalStatus.STATUS_SUCCEEDED
    assert res.result.error_code == FollowPath.Result.NONE
    server = loop.nodes["path_publisher"].follow_path
    assert [e.state for _, e in server.endings] == ["succeeded"]
    # the robot at the sample the goal succeeded: inside xy 0.25 m and yaw 0.25 rad
    _, x, y, yaw, _, _ = loop.odom[-1]
    assert math.hypot(x - PLAN[-1, 0], y - PLAN[-1, 1]) <= 0.25 + 0.02  # one more sample
    assert abs(math.remainder(yaw - PLAN[-1, 2], 2 * math.pi)) <= 0.25 + 0.05
    # feedback: the distance left along the path shrinks to the tolerance; the speed is the
    # robot's, within the plan's limit
    distances = np.array([f.feedback.distance_to_goal for f in loop.feedback])
    speeds = np.array([f.feedback.speed for f in loop.feedback])
    assert len(distances) > 50
    total = float(np.hypot(*np.diff(PLAN[:, :2], axis=0).T).sum())
    assert distances[0] == pytest.approx(total, abs=0.06)
    assert np.all(np.diff(distances) <= 1e-6) and distances[-1] <= 0.3
    assert speeds.max() <= 0.5 * 1.05 and speeds.max() > 0.2


@pytest.mark.timeout(120)
def test_invalid_goals_end_with_nav2s_codes_and_reasons(loop):
    loop.spin_for(0.5)
    res = loop.result(loop.send(np.zeros((0, 3))))
    assert res.status == 6  # ABORTED
    assert res.result.error_code == FollowPath.Result.INVALID_PATH
    assert res.result.error_msg == "the path is empty"
    res = loop.result(loop.send(PLAN, controller_id="MPPI"))
    assert res.result.error_code == FollowPath.Result.INVALID_CONTROLLER
    assert "'MPPI'" in res.result.error_msg
    far = PLAN + [50.0, 0.0, 0.0]  # farther than plan.max_join_distance from the robot
    res = loop.result(loop.send(far))
    assert res.result.error_code == FollowPath.Result.INVALID_PATH
    assert "max_join_distance" in res.result.error_msg


@pytest.mark.timeout(120)
def test_a_preempted_goal_is_aborted_and_the_new_one_succeeds(loop):
    first = loop.send(PLAN)
    loop.spin_for(2.0)
    second = loop.send(PLAN, controller_id="FollowPath")
    old = loop.result(first)
    assert old.status == 6 and old.result.error_code == FollowPath.Result.NONE
    new = loop.result(second)
    assert new.status == 4


@pytest.mark.timeout(120)
def test_cancel_brakes_the_robot_to_rest_on_its_path(loop):
    handle = loop.send(PLAN)
    loop.spin_for(4.0)
    v0 = abs(loop.odom[-1][4])
    assert v0 > 0.1
    k_cancel = len(loop.odom) - 1
    cancel = handle.cancel_goal_async()
    assert spin_until(loop.executor, cancel.done, 10.0)
    res = loop.result(handle)
    assert res.status == 5  # CANCELED
    _, x, y, _, v, w = loop.odom[-1]
    assert abs(v) < 0.01 and abs(w) < 0.01
    # at rest on the plan's corridor, short of the goal, within the braking distance the
    # plan's limits give: v0^2 / (2 a_max) from the sample the cancel is taken at, one sample
    # on at v0, and the robot's lag behind its reference (1 cm)
    from wmr_controller.reference.plan_geometry import polyline_distance  # noqa: PLC0415

    assert polyline_distance(np.array([[x, y]]), PLAN[:, :2])[0] <= 0.05
    after = np.array([o[1:5] for o in loop.odom[k_cancel:]])  # from before the server had it
    travelled = float(np.hypot(*np.diff(after[:, :2], axis=0).T).sum())
    v0 = np.abs(after[:, 3]).max()
    a, sample = 0.5, 0.02  # plan.max_acceleration (m/s^2), the controller's period (s)
    assert travelled <= v0 * v0 / (2 * a) + v0 * sample + 0.01, (travelled, v0)
    assert math.hypot(x - PLAN[-1, 0], y - PLAN[-1, 1]) > 0.25


@pytest.mark.slow("waits out the progress checker's movement_time_allowance")
@pytest.mark.timeout(120)
def test_a_robot_that_cannot_move_fails_to_make_progress(ros_context):
    """The plant's motors give 1 mN m at most: the progress checker ends the goal after
    movement_time_allowance (10 s of robot time) without 0.5 m of motion."""
    lp = Loop(ros_context, plant={"robot.max_wheel_torque": 0.001})
    try:
        lp.spin_for(0.1)
        t_goal = lp.odom[-1][0]
        res = lp.result(lp.send(PLAN))
        assert res.status == 6
        assert res.result.error_code == FollowPath.Result.FAILED_TO_MAKE_PROGRESS
        assert "movement_time_allowance 10 s" in res.result.error_msg
        ((t_start, _),) = lp.nodes["path_publisher"].follow_path.starts
        ((t_end, _),) = lp.nodes["path_publisher"].follow_path.endings
        # the baseline is the first /odom after the goal; it fails one sample past 10 s
        assert t_start >= t_goal and 10 * NS < t_end - t_start <= 10 * NS + 2 * 20_000_000
        moved = np.hypot(*(np.array([o[1:3] for o in lp.odom]) - lp.odom[0][1:3]).T)
        assert moved.max() < 0.5
    finally:
        lp.close()


STRAIGHT = np.array([[0.0, 0.0, 0.0], [6.0, 0.0, 0.0], [12.0, 0.0, 0.0]])  # 12 m along +x


@pytest.mark.timeout(180)
def test_a_speed_limit_of_half_mid_drive_halves_the_speed_without_a_torque_step(ros_context):
    """Nav2's speed_limit (50 %) while the robot cruises at the plan's 0.5 m/s: the robot
    (its odometry, not the reference) goes on at 0.25 m/s, the goal still succeeds, and no
    command step at the switch is larger than those of the plan's own start from rest."""
    lp = Loop(ros_context, max_time=80.0, plan=STRAIGHT)
    commands = []  # (robot time of the last odometry, tau_l, tau_r)
    lp.client_node.create_subscription(
        Float64MultiArray, WHEEL_COMMANDS, lambda m: commands.append(tuple(m.data[:2])), 1000
    )
    limit = lp.client_node.create_publisher(SpeedLimit, "speed_limit", 10)
    try:
        handle = lp.send(STRAIGHT)
        lp.spin_for(6.0)  # from rest to the plan's speed in 1 s, then cruising
        assert lp.odom[-1][4] == pytest.approx(0.5, abs=0.005)
        start_steps = np.abs(np.diff(np.array(commands), axis=0)).max()
        n_before = len(commands)
        limit.publish(SpeedLimit(percentage=True, speed_limit=50.0))
        lp.spin_for(5.0)  # the ramp down at the plan's deceleration takes 0.5 s
        assert lp.odom[-1][4] == pytest.approx(0.25, abs=0.005)
        k_ramped = len(lp.odom) - 1
        switch_steps = np.abs(np.diff(np.array(commands[n_before - 1 :]), axis=0)).max()
        assert switch_steps <= start_steps
        res = lp.result(handle)
        assert res.status == 4  # SUCCEEDED, at the limit's speed: 12 m in well over 24 s
        _, x, y, _, v, _ = lp.odom[-1]
        assert math.hypot(x - 12.0, y) <= 0.25 + 0.02 and abs(v) < 0.3
        assert max(abs(o[4]) for o in lp.odom[k_ramped:]) <= 0.25 + 0.005  # to the goal
    finally:
        lp.close()
