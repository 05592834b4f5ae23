"""Joins under way, stops and the orientation rules of the plan core (issue 36), against
independent expectations: finite differences of the returned reference, the limits computed
from its motion, distances by brute force, v^2 / (2 a) for a stop.
"""

import math

import numpy as np
import pytest

from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.paper import Hold
from wmr_controller.reference.plan_direction import orientations_informative
from wmr_controller.reference.plan_examples import World
from wmr_controller.reference.plan_settings import PlanSettings
from wmr_controller.reference.plan_streams import RandomRoutePlanner, ShiftingGridPlanner
from wmr_controller.reference.planned import PlanReference

MODEL = DiffDriveModel(robot_from_parameter_file())
D = MODEL.d
SETTINGS = PlanSettings()
L = SETTINGS.limits
STRAIGHT = np.array([[0.0, 0.0, 0.0], [30.0, 0.0, 0.0]])


def at_rest(poses, settings=SETTINGS):
    """A PlanReference holding the robot at rest at the plan's first pose, the plan taken."""
    poses = np.asarray(poses, dtype=float)
    heading = math.atan2(*(poses[1, :2] - poses[0, :2])[::-1])
    q0 = [poses[0, 0] + D * math.cos(heading), poses[0, 1] + D * math.sin(heading), heading]
    ref = PlanReference(MODEL, settings)
    ref.set_reference(Hold(q0), 0.0)
    out = ref.plan(poses, 0.0, RobotState(*q0))
    assert out.status == "accepted", out.reason
    return ref


def on_reference(ref, now):
    """The robot exactly on the reference at clock time now."""
    m = ref.trajectory.motion(np.array([now - ref.origin]))
    q = ref.trajectory.evaluate(now - ref.origin)[0]
    return RobotState(q[0], q[1], q[2], float(m.speed[0]), float(m.omega[0]))


def axle_of(robot):
    return np.array([robot.x - D * math.cos(robot.theta), robot.y - D * math.sin(robot.theta)])


def demands(traj, t):
    """Speed, tangential and lateral acceleration, yaw rate and acceleration of a reference,
    from its CG motion by finite differences (independent of the time law's own values)."""
    h = 1e-4
    q = traj.evaluate(t)[0]
    qp, qm = traj.evaluate(t + h)[0], traj.evaluate(t - h)[0]
    th = np.unwrap(np.stack([qm[:, 2], q[:, 2], qp[:, 2]]), axis=0)
    omega = (th[2] - th[0]) / (2 * h)
    alpha = (th[2] - 2 * th[1] + th[0]) / h**2
    m = traj.motion(t)
    return np.abs(m.speed), np.abs(m.dspeed), np.abs(m.speed * omega), np.abs(omega), alpha


# ---- joins under way ------------------------------------------------------------------------
@pytest.mark.parametrize("lateral", [0.1, 0.3, 0.6])
def test_a_join_under_way_is_the_reference_in_every_derivative_and_keeps_the_limits(lateral):
    ref = at_rest(STRAIGHT)
    now = 6.0  # cruising at max_speed
    old, origin = ref.trajectory, ref.origin
    robot = on_reference(ref, now)
    here = axle_of(robot)
    # a different route from the robot: beside the current one, then on to the same goal
    plan = np.array([[here[0], here[1], 0.0], [here[0] + 3.0, lateral, 0.0], [30.0, 0.0, 0.0]])
    out = ref.plan(plan, now, robot)
    assert out.status == "accepted" and out.info["join"] == "join", (out, ref.last_join_problem)
    new = out.trajectory
    for dt in (0.0, 0.02, 0.1):  # the same reference at the switch and just after
        a, b = old.evaluate(now - origin + dt), new.evaluate(dt)
        for x, y in zip(a, b, strict=True):
            assert np.abs(x - y).max() < 1e-9 if dt == 0.0 else np.abs(x - y).max() < 0.02
    # jerk: the third derivative of the CG position has no step at the switch either
    h = 1e-3
    t = np.array([-2 * h, -h, 0.0, h, 2 * h])
    before = np.array([old.evaluate(now - origin + x)[2][:2] for x in t[:3]])
    after = np.array([new.evaluate(x)[2][:2] for x in t[2:]])
    jerk_before = (before[2] - before[0]) / (2 * h)
    jerk_after = (after[2] - after[0]) / (2 * h)
    assert np.abs(jerk_before - jerk_after).max() < 0.05
    # the limits of a plan's time law, over the join
    t = np.linspace(0.0, 12.0, 2401)
    v, a, lat, w, alpha = demands(new, t)
    tol = 1.0 + 1e-3
    assert v.max() <= L.max_speed * tol and a.max() <= L.max_acceleration * tol
    assert lat.max() <= L.max_lateral_acceleration * tol and w.max() <= L.max_yaw_rate * tol
    assert np.abs(alpha).max() <= L.max_yaw_acceleration * 1.01
    # it takes effect: from out.info["take"] on, the reference is within the corridor of the
    # new plan's polyline (brute force), and that instant is within the stated bound
    take = out.info["take"]
    assert 0.0 <= take <= 3.0 * SETTINGS.blend_time + lateral / 0.1
    p = new.motion(np.linspace(take, new.duration, 3000)).p
    a0, ab = plan[:-1, :2], np.diff(plan[:, :2], axis=0)
    u = np.clip(((p[:, None, :] - a0) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    dist = np.hypot(*(a0 + u[..., None] * ab - p[:, None, :]).transpose(2, 0, 1)).min(1)
    assert dist.max() <= SETTINGS.corridor * (1 + 1e-6)


@pytest.mark.parametrize("angle", [0.0, 0.5, 1.0, 1.57, 2.5, 3.1])
def test_a_plan_starting_at_the_robot_is_accepted_at_any_speed_and_never_reversed(angle):
    ref = at_rest(STRAIGHT)
    now = 6.0
    robot = on_reference(ref, now)
    here = axle_of(robot)
    away = here + 5.0 * np.array([math.cos(angle), math.sin(angle)])
    plan = np.column_stack([np.linspace(here, away, 51), np.full(51, angle)])
    out = ref.plan(plan, now, robot)
    assert out.status == "accepted", out.reason
    m = out.trajectory.motion(np.linspace(0.0, out.trajectory.duration, 4000))
    assert m.speed.min() >= -1e-9  # no reverse: the plan has none
    end = out.trajectory.motion(np.array([out.trajectory.duration])).p[0]
    assert np.hypot(*(end - away)) < 1e-6


def test_a_newer_plan_during_a_stop_goes_on_from_where_the_reference_is():
    ref = at_rest(STRAIGHT)
    stop = ref.stop(6.0, on_reference(ref, 6.0))
    rest_at = stop.trajectory.segments[0].t1 + 6.0
    robot = on_reference(ref, 6.3)
    back = axle_of(robot) - [1.0, 0.0]  # a plan behind: only after the stop
    plan = np.array([[*axle_of(robot), math.pi], [*back, math.pi]])
    out = ref.plan(plan, 6.3, robot)
    assert out.status == "accepted" and out.info["join"] == "stop"
    first = out.trajectory.segments[0]
    assert first.kind == "stop"
    assert first.t1 + out.origin == pytest.approx(rest_at, abs=1e-9)  # not restarted
    t = np.linspace(6.3, rest_at, 50)
    assert (
        np.abs(stop.trajectory.evaluate(t - 6.0)[1] - out.trajectory.evaluate(t - 6.3)[1]).max()
        < 1e-9
    )


# ---- stops ----------------------------------------------------------------------------------
@pytest.mark.parametrize("how", ["stop", "one pose at the robot"])
def test_a_stop_rests_within_the_braking_distance_of_the_deceleration_limit(how):
    ref = at_rest(STRAIGHT)
    now = 6.0
    robot = on_reference(ref, now)
    v0 = robot.v
    assert v0 == pytest.approx(L.max_speed, abs=1e-9)
    if how == "stop":
        out = ref.stop(now, robot)
    else:
        out = ref.plan([[*axle_of(robot), 0.0]], now, robot)
        assert out.info["join"] == "stop"
    traj = out.trajectory
    t = np.linspace(0.0, traj.duration + 1.0, 20001)
    m = traj.motion(t)
    travel = float(np.hypot(*(m.p[-1] - m.p[0])))
    bound = v0 * v0 / (2 * L.max_acceleration) + L.max_acceleration * L.smoothing_time**2 / 96
    assert travel <= bound + 1e-6 and travel >= v0 * v0 / (2 * L.max_acceleration) - 1e-6
    dv = np.gradient(m.speed, t)
    assert dv.min() >= -L.max_acceleration * (1 + 1e-3)  # at the limit, not beyond
    assert dv[1:200].mean() < -0.99 * L.max_acceleration  # from the first instant on
    assert m.speed.min() >= -1e-12 and abs(m.speed[-1]) < 1e-12


def test_a_stop_during_a_join_stops_the_reference_where_it_is():
    ref = at_rest(STRAIGHT)
    robot = on_reference(ref, 6.0)
    here = axle_of(robot)
    ref.plan(np.array([[*here, 0.0], [here[0] + 3.0, 0.3, 0.0], [30.0, 0.0, 0.0]]), 6.0, robot)
    robot = on_reference(ref, 6.4)  # turning onto the new route
    v0 = math.hypot(*ref.trajectory.evaluate(0.4)[1][:2])
    traj = ref.stop(6.4, robot).trajectory
    t = np.linspace(0.0, traj.duration, 5001)
    p = traj.motion(t).p
    travel = float(np.hypot(*np.diff(p, axis=0).T).sum())
    assert travel <= v0 * v0 / (2 * L.max_acceleration) + 0.01
    assert np.abs(traj.evaluate(0.0)[1] - ref.trajectory.evaluate(0.0)[1]).max() < 1e-9


# ---- orientation ----------------------------------------------------------------------------
def test_yaw_zero_on_the_last_pose_is_a_goal_yaw():
    # a grid planner's look: identity orientations, the goal's on the last pose, facing 0
    plan = np.array([[0.0, 0.0, 0.0], [0.0, 3.0, 0.0], [2.0, 5.0, 0.0]])
    ref = at_rest(plan)
    end = ref.trajectory.evaluate(ref.trajectory.duration)[0]
    assert abs(math.remainder(end[2], 2 * math.pi)) <= SETTINGS.goal_yaw_tolerance
    off = at_rest(plan, PlanSettings(goal_yaw=False))  # a goal that is a position only
    end = off.trajectory.evaluate(off.trajectory.duration)[0]
    assert abs(math.remainder(end[2] - math.pi / 4, 2 * math.pi)) < 1e-6


@pytest.mark.parametrize(
    "identity, reverse", [("auto", True), ("orientation", True), ("none", False)]
)
def test_a_pure_reverse_path_with_yaw_zero_is_driven_in_reverse_unless_told(identity, reverse):
    x = np.arange(0.0, -3.0001, -0.05)
    plan = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])  # moving -x, facing +x
    assert orientations_informative(plan[:, :2], plan[:, 2], identity) == reverse
    q0 = [D, 0.0, 0.0]  # the robot faces +x at the first pose
    ref = PlanReference(MODEL, PlanSettings(identity_yaws=identity))
    ref.set_reference(Hold(q0), 0.0)
    out = ref.plan(plan, 0.0, RobotState(*q0))
    m = out.trajectory.motion(np.linspace(0.0, out.trajectory.duration, 2000))
    if reverse:
        assert m.speed.max() <= 1e-12 and m.speed.min() < -0.3
        assert [s.kind for s in out.trajectory.segments] == ["drive"]  # no turn at all
    else:
        assert m.speed.min() >= -1e-12
    end = out.trajectory.evaluate(out.trajectory.duration)[0]
    assert abs(math.remainder(end[2], 2 * math.pi)) <= SETTINGS.goal_yaw_tolerance


def test_identity_yaws_across_the_path_mean_no_direction():
    # along the x axis with yaw 0 they may be headings; a leg across it says they are not
    plan = np.array([[0.0, 0.0, 0.0], [-2.0, 0.0, 0.0], [-2.0, 2.0, 0.0], [-4.0, 2.0, 0.0]])
    assert not orientations_informative(plan[:, :2], plan[:, 2])
    ref = at_rest(plan)
    m = ref.trajectory.motion(np.linspace(0.0, ref.trajectory.duration, 4000))
    assert m.speed.min() >= -1e-12  # all forwards
    assert orientations_informative(plan[:2, :2], plan[:2, 2])  # one leg along x: headings


# ---- the seeded streams ---------------------------------------------------------------------
def test_the_streams_give_a_different_route_each_call_through_free_space():
    world = World()
    for planner in (
        RandomRoutePlanner(world, (18.5, 18.5), seed=3),
        ShiftingGridPlanner(world, 0.5, (18.5, 18.5), seed=3),
    ):
        a, b = planner((1.5, 1.5)), planner((1.5, 1.5))
        assert a.shape != b.shape or np.abs(a - b).max() > 1e-3
        for p in (a, b):
            assert np.hypot(*(p[-1, :2] - (18.5, 18.5))) < 1e-9 and p[-1, 2] == 0.5 * math.pi
            seg = np.linspace(0.0, 1.0, 11)[:, None, None]
            dense = (p[:-1, :2] + seg * np.diff(p[:, :2], axis=0)).reshape(-1, 2)
            assert world.clearance(dense[5:]).min() >= 0.6 * 0.7  # the grid's cells: 0.6 less
    again = RandomRoutePlanner(world, (18.5, 18.5), seed=3)((1.5, 1.5))
    first = RandomRoutePlanner(world, (18.5, 18.5), seed=3)((1.5, 1.5))
    assert np.array_equal(again, first)  # seeded


def test_a_rasterized_route_joined_under_way_keeps_its_fitted_lines_and_the_corridor():
    # a 5 cm raster of an oblique route, re-planned under way as the raster of the same
    # route shifted by 2 cm: the join's own vertices stay, the rest is the fitted lines
    from wmr_controller.reference.plan_examples import rasterized
    from wmr_controller.reference.plan_geometry import polyline_distance

    route = np.array([[0.0, 0.0], [2.0, 11.0], [4.5, 11.3], [9.0, 4.0]])
    ref = at_rest(rasterized(route, 0.05))
    fresh = ref.trajectory.duration
    now = 8.0
    robot = on_reference(ref, now)
    assert robot.v > 0.4  # under way at speed: the steps did not slow it
    shifted = rasterized(route + 0.02, 0.05)
    out = ref.plan(shifted, now, robot)
    assert out.status == "accepted" and out.info["join"] == "join", out
    t = np.arange(out.info["take"], out.trajectory.duration, 0.01)
    assert polyline_distance(out.trajectory.motion(t).p, shifted[:, :2]).max() <= (
        SETTINGS.corridor
    )
    assert now + out.trajectory.duration <= fresh + 2.0  # about where the first would end
