"""Navigation through the nodes: nav_client sends the plan_examples plans on /plan (once,
re-sent, re-planned at 1 Hz from /odom), path_publisher turns them into the reference,
ct_controller tracks it, plant_sim integrates the robot, all in lockstep in one process
(deterministic). What the issue asks of the navigation interface, measured on the robot:

* every case reaches its goal pose; cross-track from the plan in force <= 5 cm
  (backstepping_ct, defaults) / 10 cm (pd_digital, kp = kv = 4); clearance from the world's
  obstacles never below the plan's own minus the corridor; wheel torque at its limit on
  < 1 % of the samples;
* re-planning at 1 Hz costs <= 20 % over the plan sent once (time to goal, RMS cross-track),
  with no sample-to-sample torque step larger than without re-planning; identical re-sent
  plans change nothing at all (the same odometry, bit for bit);
* the nodes drive exactly what the offline plan loop (sim/plan_closed_loop) drives;
* a plan far from the robot is joined from the robot's state, with a warning; too far,
  refused: the robot stops (plan.on_refusal stop) or carries on (hold); a robot pushed off
  its reference is joined again from where it is, its speed within plan.max_speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry  # noqa: E402
from nodes_harness import executor_with, make_nodes, overrides, spin_until  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from wmr_controller.common.constants import NS  # noqa: E402
from wmr_controller.laws.parameters import axis_gains  # noqa: E402
from wmr_controller.laws.registry import make_law  # noqa: E402
from wmr_controller.model.dynamics import DiffDriveModel  # noqa: E402
from wmr_controller.model.robot_file import robot_from_parameter_file  # noqa: E402
from wmr_controller.nodes.messages import quaternion_to_yaw, stamp_to_ns  # noqa: E402
from wmr_controller.nodes.nav_client_node import NavClientNode  # noqa: E402
from wmr_controller.reference.plan_examples import CASE_NAMES, example_case  # noqa: E402
from wmr_controller.reference.plan_geometry import polyline_distance  # noqa: E402
from wmr_controller.reference.plan_settings import PlanSettings  # noqa: E402
from wmr_controller.sim.plan_closed_loop import (  # noqa: E402
    goal_yaw_of,
    run_plan,
    start_pose,
    time_to_goal,
)
from wmr_controller.sim.scenario import parse_scenario  # noqa: E402
from wmr_controller.tools.scenario_params import node_parameters  # noqa: E402

ROBOT = robot_from_parameter_file()
MODEL = DiffDriveModel(ROBOT)
D = ROBOT.cg_offset
T_NS = 20_000_000  # the sample period
SETTINGS = PlanSettings()
LAWS = {  # controller mapping, cross-track bound (m)
    "backstepping_ct": ({"type": "backstepping_ct", "sample_period": 0.02}, 0.05),
    "pd_digital": (
        {"type": "pd_digital", "gains": axis_gains(kp=4.0, kv=4.0), "sample_period": 0.02},
        0.10,
    ),
}
CASES = {name: example_case(name) for name in CASE_NAMES}
SETTLE = 2.0  # s of robot time at rest at the goal after the reference ends


@dataclass
class NavRun:
    t: np.ndarray  # (n,) s, every sample
    axle: np.ndarray  # (n, 2)
    theta: np.ndarray  # (n,)
    v: np.ndarray  # (n,) body speed of the axle point, m/s (signed)
    tau: np.ndarray  # (n - 1, 2) the controller's wheel torques, one per sample
    cross_track: np.ndarray  # (n,) m, from the plan in force (the last accepted)
    events: list  # (robot time s, status, reason) of path_publisher's plan events
    warnings: dict  # path_publisher's warning counts by kind
    time_to_goal: float
    sent: int  # plans nav_client sent
    results: list  # interface follow_path: (stamp, status, error_code, error_msg) of each goal


def _scenario(law, start, duration):
    return parse_scenario(
        {
            "controller": LAWS[law][0],
            "trajectory": {"type": "hold", "pose": list(start)},
            "initial_state": {"x": start[0], "y": start[1], "theta": start[2]},
            "duration": duration,
            "integration_step": 0.002,
        }
    )


def nav_run(
    context,
    plan_case,
    law,
    mode,
    start=None,
    path_params=None,
    client_params=None,
    at=None,
    max_time=400.0,
) -> NavRun:
    """The loop in lockstep until the robot is at the goal and the reference has ended
    (SETTLE s after), or max_time of robot time. at: (t s, f(nodes)) calls f once robot time
    reached t (the plant has published sample t and not integrated past it: f acts between
    two samples, the same in every run)."""
    plan = CASES[plan_case][0]
    start = start_pose(plan, D) if start is None else start
    params = node_parameters(_scenario(law, start, max_time), "lockstep", max_time)
    params["plant_sim"]["lockstep.participants"].append("nav_client")
    params["path_publisher"]["lockstep.lag"] = 0.0  # a planner: each sample waits for its checks
    params["plant_sim"]["min_odom_subscribers"] = 4  # controller, path publisher, client, us
    params["path_publisher"].update(path_params or {})
    nodes = make_nodes(context, params)
    client = {
        "source": plan_case,
        "mode": mode,
        "period": 1.0,
        "use_sim_time": True,
        "lockstep.participate": True,
        "robot.cg_offset": D,
        **(client_params or {}),
    }
    nav = NavClientNode(context=context, parameter_overrides=overrides(client))
    listener = Node("listener", context=context)
    odom, commands = [], []

    def on_odom(m):
        p, tw = m.pose.pose.position, m.twist.twist
        yaw = quaternion_to_yaw(m.pose.pose.orientation)
        odom.append((stamp_to_ns(m.header.stamp), p.x, p.y, yaw, tw.linear.x))

    listener.create_subscription(Odometry, "/odom", on_odom, 1000)
    listener.create_subscription(
        Float64MultiArray,
        "/wheel_effort_controller/commands",
        lambda m: commands.append(tuple(m.data)),
        1000,
    )
    executor = executor_with(context, [*nodes.values(), nav, listener])
    plant, path = nodes["plant_sim"], nodes["path_publisher"]
    done = []

    def finished():
        if at is not None and not done and plant.sim.time_ns >= round(at[0] * NS):
            at[1](nodes)
            done.append(plant.sim.time_ns)
        if plant.finished:
            return True
        if not nav.core.goal_reached or not odom:
            return False
        end = path.origin_ns + (path.trajectory.duration + SETTLE) * NS
        return odom[-1][0] >= end and len(commands) >= len(odom) - 1

    try:
        assert spin_until(executor, finished, 900.0), "the run did not finish"
    finally:
        executor.shutdown()
        for node in (*nodes.values(), nav, listener):  # the context may run another loop
            node.destroy_node()
    stamps = np.array([o[0] for o in odom])
    assert np.array_equal(stamps, np.arange(len(stamps)) * T_NS), "a sample missed or doubled"
    o = np.array([o[1:] for o in odom])
    t = stamps / NS
    axle = o[:, :2] - D * np.column_stack([np.cos(o[:, 2]), np.sin(o[:, 2])])
    # the plan in force: nav_client's plan of the last accepted event
    sent = {stamp: poses for stamp, poses in nav.sent}
    cross = np.empty(len(t))
    in_force, since = None, 0
    events = []
    for when_ns, event in path.plan_events:
        events.append((when_ns / NS, event.status, event.reason))
        if event.status == "accepted" and event.stamp_ns in sent:
            k = int(np.searchsorted(stamps, when_ns))
            if in_force is not None:
                cross[since:k] = polyline_distance(axle[since:k], in_force[:, :2])
            in_force, since = sent[event.stamp_ns], k
    cross[:since] = 0.0 if in_force is None else cross[:since]
    cross[since:] = polyline_distance(axle[since:], in_force[:, :2]) if in_force is not None else 0
    tau = np.array(commands[: len(odom) - 1])
    return NavRun(
        t,
        axle,
        o[:, 2],
        o[:, 3] - 0.0,  # linear.x: the CG's body-x speed = the axle point's speed
        tau,
        cross,
        events,
        dict(path.warnings.counts),
        time_to_goal(t, axle, o[:, 2], plan[-1], goal_yaw_of(plan)),
        len(nav.sent),
        list(nav.action.results) if nav.action is not None else [],
    )


_RUNS: dict = {}


def cached(context, case, law, mode) -> NavRun:
    key = (case, law, mode)
    if key not in _RUNS:
        _RUNS[key] = nav_run(context, case, law, mode)
    return _RUNS[key]


def shove(dx, dy):
    """A push of the robot by (dx, dy) m between two samples (its state in the plant)."""

    def act(nodes):
        plant = nodes["plant_sim"].sim.plant
        state = plant.state  # a copy
        state.x += dx
        state.y += dy
        plant.state = state

    return act


def plan_clearance(plan, world):
    xy = plan[:, :2]
    t = np.linspace(0.0, 1.0, 21)[:, None, None]
    dense = (xy[:-1] + t * np.diff(xy, axis=0)).reshape(-1, 2)
    return float(world.clearance(dense).min())


def rms(x):
    return float(np.sqrt(np.mean(x * x)))


# ---- the suite ------------------------------------------------------------------------------
@pytest.mark.slow("every plan case and law through the nodes: minutes")
@pytest.mark.timeout(600)
@pytest.mark.parametrize("mode", ["once", "replan"])
@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("case", CASE_NAMES)
def test_plans_through_the_nodes_reach_the_goal_within_the_corridor(ros_context, case, law, mode):
    plan, _, world = CASES[case]
    r = cached(ros_context, case, law, mode)
    assert math.isfinite(r.time_to_goal), "goal pose not reached"
    assert r.cross_track.max() <= LAWS[law][1]
    assert world.clearance(r.axle).min() >= plan_clearance(plan, world) - SETTINGS.corridor
    saturated = np.abs(r.tau).max(1) >= MODEL.max_wheel_torque - 1e-9
    assert saturated.mean() < 0.01
    assert not [e for e in r.events if e[1] in ("refused", "stopped")], r.events
    if mode == "replan":
        assert r.sent >= int(r.time_to_goal) - 1  # it did re-plan every second
        once = cached(ros_context, case, law, "once")
        assert r.time_to_goal <= 1.2 * once.time_to_goal
        assert rms(r.cross_track) <= 1.2 * rms(once.cross_track)
        step = np.abs(np.diff(r.tau, axis=0)).max()
        assert step <= np.abs(np.diff(once.tau, axis=0)).max() + 1e-9
    if case == "reverse_cusp":  # forwards, a stop at the cusp, then backwards only
        forward, reverse = np.flatnonzero(r.v > 0.05), np.flatnonzero(r.v < -0.05)
        assert len(forward) and len(reverse) and forward[-1] < reverse[0]
        assert np.abs(r.v[forward[-1] : reverse[0]]).min() < 1e-3
        assert r.v[: forward[-1]].min() > -0.01 and r.v[reverse[0] :].max() < 0.01


@pytest.mark.slow("whole plans through the nodes, resent: tens of seconds")
@pytest.mark.timeout(600)
@pytest.mark.parametrize("case", ["zigzag", "reverse_cusp", "noisy_polyline"])
def test_resent_identical_plans_change_nothing(ros_context, case):
    once = cached(ros_context, case, "backstepping_ct", "once")
    resent = nav_run(ros_context, case, "backstepping_ct", "resend")
    assert resent.sent > 10
    assert [e[1] for e in resent.events[1:]] == ["unchanged"] * (len(resent.events) - 1)
    n = min(len(once.t), len(resent.t))
    assert np.array_equal(once.axle[:n], resent.axle[:n])
    assert np.array_equal(once.tau[: n - 1], resent.tau[: n - 1])


@pytest.mark.timeout(600)
@pytest.mark.parametrize("case", ["zigzag", "reverse_cusp"])
def test_the_nodes_drive_what_the_offline_plan_loop_drives(ros_context, case):
    plan = CASES[case][0]
    r = cached(ros_context, case, "backstepping_ct", "once")
    law = make_law(LAWS["backstepping_ct"][0], MODEL)
    offline = run_plan(MODEL, law, plan, None, "once", goal_yaw=goal_yaw_of(plan))
    n = min(len(r.t), len(offline.t[::10]))
    # the offline log is per integration step (2 ms): its samples every 20 ms
    assert np.abs(r.axle[:n] - offline.axle[::10][:n]).max() < 1e-6
    assert abs(r.time_to_goal - offline.time_to_goal) <= 0.021


@pytest.mark.slow("whole plans through the nodes, as goals and as messages: tens of seconds")
@pytest.mark.timeout(600)
@pytest.mark.parametrize("mode", ["once", "replan"])
@pytest.mark.parametrize("case", ["zigzag", "reverse_cusp"])
def test_follow_path_goals_drive_what_plan_messages_drive(ros_context, case, mode):
    """The same plans as follow_path goals (each re-plan a preempting goal, as bt_navigator
    sends them) enter the same plan core at the same samples: the same robot path, bit for
    bit; the last goal succeeds inside the goal checker's tolerances, the preempted ones end
    aborted without an error."""
    via_plan = cached(ros_context, case, "backstepping_ct", mode)
    r = nav_run(
        ros_context, case, "backstepping_ct", mode, client_params={"interface": "follow_path"}
    )
    n = min(len(via_plan.t), len(r.t))
    assert np.array_equal(r.axle[:n], via_plan.axle[:n])
    assert np.array_equal(r.tau[: n - 1], via_plan.tau[: n - 1])
    *preempted, last = r.results
    assert last[1:3] == ("succeeded", 0), r.results
    assert all(p[1:3] == ("aborted", 0) for p in preempted), preempted
    assert len(r.results) == r.sent and (mode == "once") == (r.sent == 1)


# ---- far plans, refusals, the governor --------------------------------------------------------
@pytest.mark.timeout(300)
def test_a_plan_beside_the_robot_is_joined_from_it_with_a_warning(ros_context):
    plan = CASES["zigzag"][0]
    x, y, th = start_pose(plan, D)
    side = np.array([-math.sin(th), math.cos(th)]) * 0.5  # 0.5 m left of the plan's start
    r = nav_run(
        ros_context, "zigzag", "backstepping_ct", "replan", start=(x + side[0], y + side[1], th)
    )
    assert r.warnings.get("plan_far", 0) >= 1
    assert r.events[0][1] == "accepted"
    assert math.isfinite(r.time_to_goal)
    assert np.abs(r.v).max() <= SETTINGS.limits.max_speed * 1.05  # the join is timed too
    # once joined (1 m on), on the plan's corridor
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(r.axle, axis=0).T))])
    assert r.cross_track[s > 1.0].max() <= LAWS["backstepping_ct"][1]


@pytest.mark.timeout(300)
@pytest.mark.parametrize("on_refusal", ["stop", "hold"])
def test_a_plan_too_far_is_refused_and_the_robot_stops_or_holds(ros_context, on_refusal):
    plan = CASES["zigzag"][0]
    x, y, th = start_pose(plan, D)
    side = np.array([-math.sin(th), math.cos(th)]) * 1.5  # beyond max_join_distance 1 m
    start = (x + side[0], y + side[1], th)
    r = nav_run(
        ros_context,
        "zigzag",
        "backstepping_ct",
        "resend",  # the same far plan again (a re-plan would start at the robot)
        start=start,
        path_params={"plan.on_refusal": on_refusal},
        max_time=8.0,
    )
    statuses = {e[1] for e in r.events}
    assert statuses == {"refused"}, r.events
    assert r.warnings["bad_plan"] == len(r.events)
    # the reference was the hold at the start: stop or hold, the robot stays there
    axle0 = np.array(start[:2]) - D * np.array([math.cos(th), math.sin(th)])
    assert np.hypot(*(r.axle - axle0).T).max() < 1e-3
    assert not math.isfinite(r.time_to_goal)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("on_refusal", ["stop", "hold"])
def test_a_refused_plan_under_way_stops_the_robot_on_its_path_or_holds(ros_context, on_refusal):
    plan = CASES["zigzag"][0]

    def refuse_from_now(nodes):  # every plan from now on is refused (too many poses)
        nodes["path_publisher"].set_parameters([Parameter("plan.max_poses", value=2)])

    r = nav_run(
        ros_context,
        "zigzag",
        "backstepping_ct",
        "resend",
        path_params={"plan.on_refusal": on_refusal},
        at=(5.0, refuse_from_now),
        max_time=30.0,
    )
    refused = [e for e in r.events if e[1] == "refused"]
    assert refused and refused[0][0] == pytest.approx(5.0) and "max_poses" in refused[0][2]
    assert r.warnings["bad_plan"] == len(refused)
    goal = np.hypot(*(r.axle - plan[-1, :2]).T)
    if on_refusal == "hold":  # carries on to the goal of the plan it had
        assert math.isfinite(r.time_to_goal)
        return
    # stop: braked on its path (within the corridor) at the deceleration limit from the
    # switch, to rest within v0^2 / (2 a) (plus the end of the ramp down, plus one sample:
    # plan_brake.stop), no faster than it went, short of the goal, and stays
    assert goal[-1] > 1.0
    assert r.cross_track.max() <= LAWS["backstepping_ct"][1]
    k = int(np.searchsorted(r.t, 5.0))
    v0, L = abs(r.v[k]), SETTINGS.limits
    need = v0 * v0 / (2.0 * L.max_acceleration) + L.max_acceleration * L.smoothing_time**2 / 96
    travel = np.hypot(*np.diff(r.axle[k:], axis=0).T).sum()
    assert need - 0.01 < travel <= need + v0 * T_NS / NS
    assert np.abs(r.v[k:]).max() <= v0 + 0.02
    rest = r.t > r.t[-1] - 10.0
    assert np.abs(r.v[rest]).max() < 1e-3
    assert np.hypot(*(r.axle[rest] - r.axle[-1]).T).max() < 2e-3


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
@pytest.mark.timeout(300)
def test_a_pushed_robot_rejoins_its_plan_within_the_speed_limit(ros_context):
    at = (8.0, shove(0.0, -0.4))  # 0.4 m back along the spline (it heads +y), at full speed
    governed = nav_run(ros_context, "smooth_spline", "pd_digital", "once", at=at)
    assert governed.warnings.get("rejoin", 0) >= 1
    assert "rejoined" in [e[1] for e in governed.events]
    assert math.isfinite(governed.time_to_goal)
    after = governed.t > at[0] + 0.02
    assert np.abs(governed.v[after]).max() <= SETTINGS.limits.max_speed * 1.1
    # the same push without the governor (rejoin only beyond 0.9 m): feedback alone
    # drives the robot back to its reference faster than the plan's speed limit
    free = nav_run(
        ros_context,
        "smooth_spline",
        "pd_digital",
        "once",
        at=at,
        path_params={"plan.rejoin_distance": 0.9},
    )
    assert "rejoined" not in [e[1] for e in free.events]
    assert np.abs(free.v[free.t > at[0] + 0.02]).max() > SETTINGS.limits.max_speed * 1.1
