"""Plans that change every second, driven offline in closed loop (sim/plan_closed_loop.run_plan,
backstepping_ct and pd_digital): seeded streams of plan_streams (a different near-shortest
route to the same goal at each call; the grid planner re-run from the robot on a grid whose
origin shifts; an obstacle that appears on the current route at t = 20 s), and the 5 cm
against the 0.5 m grid.

What issue 36 asks, measured on the robot: the robot is on each newest plan (cross-track to it
<= 5 cm backstepping_ct, 10 cm pd_digital) from the instant its /plan_status answer says it
takes effect (``take``) until the next one, that instant within the stated bound; time to goal
under 1 Hz re-planning within 20 % of the best single plan of the stream; no reverse motion
(no plan has a reverse segment), also from a start 1 m beside the plan and 0.5 rad off; never
nearer an obstacle than the newest plan's clearance minus the corridor. The same runs through
the nodes in lockstep: test/nodes/test_nav_streams.py.
"""

import math

import numpy as np
import pytest

from wmr_controller.laws.registry import make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.plan_examples import GRID_START, World, example_case, rasterized
from wmr_controller.reference.plan_geometry import polyline_distance
from wmr_controller.reference.plan_settings import PlanSettings
from wmr_controller.reference.plan_streams import (
    ObstacleAppears,
    RandomRoutePlanner,
    ShiftingGridPlanner,
)
from wmr_controller.reference.planned import take_bound
from wmr_controller.sim.plan_closed_loop import goal_yaw_of, run_plan, start_pose, torque_steps

MODEL = DiffDriveModel(robot_from_parameter_file())
D = MODEL.d
SETTINGS = PlanSettings()
GOAL = (18.5, 18.5)
TAKE_BOUND = take_bound(SETTINGS)  # s: the stated bound (docs/navigation.md)
CONTROL_PERIOD = 0.02  # s: run_plan's default
STREAMS = {
    "route": lambda world, seed: RandomRoutePlanner(world, GOAL, seed=seed),
    "grid": lambda world, seed: ShiftingGridPlanner(world, 0.5, GOAL, seed=seed),
}
_RUNS = {}


LAWS = {  # make_law mapping, cross-track bound (m)
    "backstepping_ct": ({"type": "backstepping_ct"}, 0.05),
    "pd_digital": ({"type": "pd_digital", "kp": 4.0, "kv": 4.0, "sample_period": 0.02}, 0.10),
}
SLOW = pytest.mark.slow("a law's second set of offline re-planning runs (minutes)")
STREAM_LAWS = [
    pytest.param(stream, law, marks=[SLOW] if law == "pd_digital" else [])
    for law in LAWS
    for stream in sorted(STREAMS)
]


def law_of(name="backstepping_ct"):
    return make_law(LAWS[name][0], MODEL)


def single(stream, seed, law="backstepping_ct"):
    """The stream's plan from the start (seed), sent once."""
    key = ("once", stream, seed, law)
    if key not in _RUNS:
        plan = STREAMS[stream](World(), seed)(np.array(GRID_START))
        run = run_plan(MODEL, law_of(law), plan, None, "once", goal_yaw=goal_yaw_of(plan))
        _RUNS[key] = plan, run
    return _RUNS[key]


def replanned(stream, law="backstepping_ct", obstacle=False):
    key = ("replan", stream, law, obstacle)
    if key not in _RUNS:
        first, _ = single(stream, 0, law)
        source = STREAMS[stream](World(), 10)
        source = ObstacleAppears(source, first) if obstacle else source
        run = run_plan(MODEL, law_of(law), first, source, "replan", goal_yaw=goal_yaw_of(first))
        _RUNS[key] = run, source
    return _RUNS[key]


def clearance(world, poses):
    xy = poses[:, :2]
    t = np.linspace(0.0, 1.0, 11)[:, None, None]
    return float(world.clearance((xy[:-1] + t * np.diff(xy, axis=0)).reshape(-1, 2)).min())


def body_speed(run):
    h = np.column_stack([np.cos(run.theta), np.sin(run.theta)])
    return (np.gradient(run.axle, run.t, axis=0) * h).sum(1)


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
@pytest.mark.timeout(600)
@pytest.mark.parametrize("stream, law", STREAM_LAWS)
def test_a_stream_of_different_routes_is_followed_plan_by_plan(stream, law):
    run, _ = replanned(stream, law)
    accepted = run.accepted
    assert len(accepted) > 20, "the stream did not change the plan"
    assert not [o for o in run.outcomes if o[1] in ("refused", "deferred")], run.outcomes
    checked = 0
    for (t0, poses, info), nxt in zip(accepted, [*accepted[1:], None], strict=True):
        assert info["take"] <= TAKE_BOUND, (t0, info)
        t1 = run.t[-1] if nxt is None else nxt[0]
        on = (run.t >= t0 + info["take"]) & (run.t < t1)
        if on.any():
            checked += 1
            cross = polyline_distance(run.axle[on], poses[:, :2]).max()
            assert cross <= LAWS[law][1], (t0, info)
    assert checked > 0.5 * len(accepted)  # most plans stay in force past their take
    assert body_speed(run).min() > -0.01  # never backwards: no plan has a reverse segment
    world = World()
    worst = min(clearance(world, poses) for _, poses, _ in accepted)
    assert world.clearance(run.axle).min() >= worst - SETTINGS.corridor


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
@pytest.mark.timeout(600)
@pytest.mark.parametrize("stream, law", STREAM_LAWS)
def test_replanning_each_second_costs_at_most_a_fifth_of_the_best_single_plan(stream, law):
    run, _ = replanned(stream, law)
    singles = [single(stream, seed, law)[1] for seed in (0, 1, 2)]
    best = min(r.time_to_goal for r in singles)
    assert math.isfinite(run.time_to_goal) and math.isfinite(best)
    assert run.time_to_goal <= 1.2 * best
    # torque steps: the join keeps the time law's limits; what the robot's feedback adds on
    # top stays within 20 % of a single plan's largest (measured: bench/bench_replanning.py)
    step = torque_steps(MODEL, run, CONTROL_PERIOD)[1]
    assert step <= 1.2 * max(torque_steps(MODEL, r, CONTROL_PERIOD)[1] for r in singles)


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
@pytest.mark.timeout(600)
def test_an_obstacle_on_the_route_is_avoided_with_the_new_plan_clearance():
    run, source = replanned("route", obstacle=True)
    assert source.box is not None and math.isfinite(run.time_to_goal)
    box = World((source.box,))
    after = [(t, poses) for t, poses, _ in run.accepted if t >= 20.0]
    assert after, "no plan after the obstacle"
    need = min(clearance(box, poses) for _, poses in after) - SETTINGS.corridor
    later = run.t >= after[0][0]
    assert box.clearance(run.axle[later]).min() >= need
    assert need > 0.3  # the plans went round it with the robot's radius


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
@pytest.mark.timeout(600)
@pytest.mark.parametrize("route", ["grid planner", "oblique"])
def test_a_5cm_grid_route_is_driven_within_a_fifth_of_its_50cm_grid_time(route):
    # the grid planner's own paths (straight and diagonal runs), and a route along oblique
    # lines rasterized on both grids (stair steps of straight and diagonal moves)
    oblique = RandomRoutePlanner(World(), GOAL).route(np.array(GRID_START))
    runs = {}
    for res in (0.05, 0.5):
        if route == "oblique":
            plan = rasterized(oblique, res)
        else:
            plan = example_case(f"grid_{round(100 * res)}cm")[0]
        runs[res] = run_plan(MODEL, law_of(), plan, None, "once", goal_yaw=goal_yaw_of(plan))
        assert polyline_distance(runs[res].axle, plan[:, :2]).max() <= SETTINGS.corridor
    assert math.isfinite(runs[0.05].time_to_goal)
    assert runs[0.05].time_to_goal <= 1.2 * runs[0.5].time_to_goal


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
@pytest.mark.timeout(600)
@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("side, turn", [(1.0, 0.5), (-1.0, -0.5)])
def test_a_robot_started_beside_the_plan_and_turned_off_never_reverses(law, side, turn):
    # the axle point 1 m beside the plan's start (max_join_distance), the heading 0.5 rad off,
    # the grid planner re-run from the robot each second: no plan has a reverse segment
    first = STREAMS["grid"](World(), 0)(np.array(GRID_START))
    x, y, th = start_pose(first, D)
    axle = first[0, :2] + side * np.array([-math.sin(th), math.cos(th)])
    th += turn
    start = (axle[0] + D * math.cos(th), axle[1] + D * math.sin(th), th)
    source = STREAMS["grid"](World(), 10)
    run = run_plan(MODEL, law_of(law), first, source, "replan", max_time=30.0, start=start)
    assert [o[1] for o in run.outcomes] == ["accepted"] * len(run.outcomes), run.outcomes[:3]
    assert body_speed(run).min() > -0.01
    for (t0, poses, info), nxt in zip(run.accepted, [*run.accepted[1:], None], strict=True):
        assert info["take"] <= TAKE_BOUND, (t0, info)
        on = (run.t >= t0 + info["take"]) & (run.t < (run.t[-1] if nxt is None else nxt[0]))
        if on.any():
            assert polyline_distance(run.axle[on], poses[:, :2]).max() <= LAWS[law][1], t0
