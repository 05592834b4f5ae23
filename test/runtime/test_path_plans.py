"""path_publisher's plan side without ROS (runtime/path_plans.PlanInterface): the switch on
the publisher's grid, the continuity of the published reference across it, refusals under
plan.on_refusal, the warnings once per episode, the rejoin of a robot far from its reference.
"""

import math

import numpy as np
import pytest

from wmr_controller.common.constants import NS
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.paper import Hold
from wmr_controller.reference.plan_examples import example_case
from wmr_controller.reference.plan_geometry import polyline_distance
from wmr_controller.runtime.path import ReferencePublisher
from wmr_controller.runtime.path_params import path_spec
from wmr_controller.runtime.path_plans import PlanInterface, robot_from_odometry
from wmr_controller.sim.plan_closed_loop import start_pose

MODEL = DiffDriveModel(robot_from_parameter_file())
D = MODEL.d
SPACING = 20_000_000
PLAN = example_case("zigzag")[0]


def interface(**values):
    v = path_spec().validate(values)
    q0 = start_pose(PLAN, D)
    pub = ReferencePublisher(Hold(q0), 0, SPACING, 2 * NS)
    return PlanInterface(pub, MODEL, v), q0


def robot_on(pub, t_ns):
    """The robot exactly on the published reference at t_ns."""
    q, dq, _ = pub.trajectory.evaluate((t_ns - pub.origin_ns) / NS)
    v = math.cos(q[2]) * dq[0] + math.sin(q[2]) * dq[1]
    return RobotState(q[0], q[1], q[2], v, dq[2])


def test_a_plan_switches_on_the_grid_and_the_windows_stay_continuous():
    plans, q0 = interface()
    pub = plans.publisher
    event = plans.plan(PLAN, 0, RobotState(*q0), stamp_ns=7)
    assert event.status == "accepted" and event.changed and event.stamp_ns == 7
    now = 5 * NS + 7_654_321  # between two grid instants
    robot = robot_on(pub, now - now % SPACING)
    before = pub.window(now - now % SPACING)
    moved = PLAN.copy()
    moved[1:-1, 1] += 0.2  # another route to the same goal: not the current one
    event = plans.plan(moved, now, robot)
    assert event.status == "accepted", event.reason
    assert pub.origin_ns == now - now % SPACING  # the grid instant at or before arrival
    after = pub.window(now)
    assert after[0][0] == before[0][0]  # the same grid instant opens both windows
    for a, b in zip(before[1:], after[1:], strict=True):  # q, dq, d2q at the switch
        assert np.abs(a[0] - b[0]).max() < 1e-9


def test_a_refused_plan_stops_on_the_path_or_holds():
    for on_refusal in ("stop", "hold"):
        plans, q0 = interface(**{"plan.on_refusal": on_refusal})
        pub = plans.publisher
        plans.plan(PLAN, 0, RobotState(*q0))
        accepted = pub.trajectory
        now = 4 * NS
        robot = robot_on(pub, now)
        bad = PLAN.copy()
        bad[3, 0] = math.nan
        event = plans.plan(bad, now, robot)
        assert event.status == "refused" and "poses[3]" in event.reason
        assert event.warnings[-1][0] == "bad_plan" and "\n" not in event.warnings[-1][1]
        if on_refusal == "hold":
            assert not event.changed and pub.trajectory is accepted
            continue
        assert event.changed and event.info["stopping"]
        stop = pub.trajectory
        t = np.linspace(0.0, stop.duration + 1.0, 2001)
        m = stop.motion(t)
        assert abs(m.speed[-1]) == 0.0 and np.all(m.speed >= -1e-12)  # to rest, never back
        assert polyline_distance(m.p, PLAN[:, :2]).max() <= 0.04  # on the path it had
        goal = np.hypot(*(m.p[-1] - PLAN[-1, :2]))
        assert goal > 1.0  # not on to the old goal
        again = plans.plan(bad, now + NS, robot_on(pub, now + NS))
        assert again.status == "refused" and not again.changed  # the stop is kept


def test_warnings_come_once_per_episode():
    plans, q0 = interface(**{"plan.max_duration": 5.0, "plan.warn_distance": 0.1})
    far = PLAN.copy()
    far[:, 1] += 0.3  # starts 0.3 m from the robot (within max_join_distance)
    kinds = []
    for k in range(4):
        event = plans.plan(far + [0.0, 0.001 * k, 0.0], 0, RobotState(*q0))
        kinds += [kind for kind, _ in event.warnings]
    assert kinds.count("plan_far") == 1 and kinds.count("plan_long") == 1


def test_a_robot_far_from_its_reference_is_joined_again_from_where_it_is():
    plans, q0 = interface()
    pub = plans.publisher
    plans.plan(PLAN, 0, RobotState(*q0))
    now = 6 * NS
    robot = robot_on(pub, now)
    assert plans.check(now, robot) is None  # on its reference: nothing to do
    shoved = RobotState(robot.x, robot.y + 0.4, robot.theta, robot.v, robot.omega)
    event = plans.check(now + SPACING, shoved)
    assert event.status == "rejoined" and event.changed
    q, _, _ = pub.trajectory.evaluate(0.0)
    assert q[:2] == pytest.approx([shoved.x, shoved.y], abs=1e-9)  # from the robot
    m = pub.trajectory.motion(np.linspace(0.0, pub.trajectory.duration, 4001))
    assert np.abs(m.speed).max() <= plans.core.settings.limits.max_speed * (1 + 1e-6)
    lost = RobotState(robot.x, robot.y + 5.0, robot.theta, 0.0, 0.0)  # beyond any join
    event = plans.check(now + 2 * SPACING, lost)
    assert event.status == "stopped" and event.changed


@pytest.mark.parametrize(
    "orientation, ok",
    [((0.0, 0.0, 0.0, 1.0), True), ((0.0, 0.0, 0.0, 0.0), False), ((0.0, 0.0, 1.0, 1.0), False)],
)
def test_odometry_is_refused_unless_usable(orientation, ok):
    assert (robot_from_odometry(1.0, 2.0, orientation, 0.3, 0.1) is not None) == ok
    assert robot_from_odometry(math.nan, 2.0, (0.0, 0.0, 0.0, 1.0), 0.3, 0.1) is None


def test_without_a_plan_no_robot_state_changes_the_reference():
    """What path_publisher's lockstep.lag rests on: until a plan comes, its check at each
    /odom does nothing, wherever the robot is (far off, turned, fast), at every instant
    (the retry period's checks included), and the windows stay those of the trajectory."""
    plans, q0 = interface(**{"plan.rejoin_distance": 0.05, "plan.retry_period": 0.1})
    pub = plans.publisher
    rng = np.random.default_rng(11)
    before = [pub.window(t) for t in (0, 3 * NS)]
    for k in range(400):
        t_ns = k * SPACING + int(rng.integers(0, SPACING))
        x, y = q0[0] + rng.normal(0.0, 5.0), q0[1] + rng.normal(0.0, 5.0)
        robot = RobotState(x, y, rng.uniform(-math.pi, math.pi), rng.normal(0, 2), rng.normal(0, 2))
        assert plans.check(t_ns, robot) is None
    after = [pub.window(t) for t in (0, 3 * NS)]
    for a, b in zip(before, after, strict=True):
        for u, w in zip(a, b, strict=True):
            assert np.array_equal(u, w)
    # the same robot far off, with a plan: the check is not idle (the test can fail)
    plans.plan(PLAN, 0, RobotState(*q0))
    far = RobotState(q0[0] + 3.0, q0[1] - 3.0, q0[2], 0.0, 0.0)
    assert plans.check(8 * SPACING, far) is not None


def test_a_plan_in_another_frame_is_refused_naming_both():
    plans, q0 = interface(**{"frame_id": "odom"})
    event = plans.plan(PLAN, 0, RobotState(*q0), stamp_ns=3, frame_id="map")
    assert event.status == "refused" and event.info["stopping"]  # plan.on_refusal stop
    assert "'map'" in event.reason and "'odom'" in event.reason
    assert plans.plan(PLAN, 0, RobotState(*q0), frame_id="odom").status == "accepted"
    # an empty frame_id states none: the tracking frame (a hand-made Path, rclpy's default)
    plans, q0 = interface(**{"frame_id": "odom"})
    assert plans.plan(PLAN, 0, RobotState(*q0), frame_id="").status == "accepted"


def test_an_empty_plan_is_a_cancel_that_stops_the_robot_on_its_path():
    plans, q0 = interface()
    pub = plans.publisher
    plans.plan(PLAN, 0, RobotState(*q0))
    now = 6 * NS
    robot = robot_on(pub, now)
    event = plans.plan(np.zeros((0, 3)), now, robot, stamp_ns=9)
    assert event.status == "canceled" and event.changed and event.stamp_ns == 9
    stop = pub.trajectory
    m = stop.motion(np.linspace(0.0, stop.duration + 1.0, 4001))
    travel = float(np.hypot(*np.diff(m.p, axis=0).T).sum())
    v0, L = abs(robot.v), plans.core.settings.limits
    assert travel <= v0 * v0 / (2 * L.max_acceleration) + 0.002 and abs(m.speed[-1]) == 0.0
    again = plans.plan(np.zeros((0, 3)), now + NS, robot_on(pub, now + NS))
    assert again.status == "canceled" and not again.changed  # the stop under way is kept


def test_outside_planners_are_those_publishing_plans_without_acknowledging():
    from wmr_controller.runtime.path_plans import outside_planners

    acks = ["ct_controller", "path_publisher", "nav_client", "plant_sim"]
    assert outside_planners(["nav_client"], acks) == []
    assert outside_planners(["nav_client", "rviz_goal", "rviz_goal"], acks) == ["rviz_goal"]
