"""Plans that change every second, measured offline, printed as JSON. Not a test.

    python bench/bench_replanning.py [--quick]

The figures docs/navigation.md states, each against its baseline in the same run: seeded
streams of plan_streams at 1 Hz (a different near-shortest route each second; the grid planner
on a shifting grid; an obstacle appearing on the route at t = 20 s) against the best single
plan of the stream (time to goal, torque steps); when each accepted plan takes effect
(``take``, from its /plan_status answer) and the cross-track to it from then on; the rest
distance of a stop from 0.5 m/s against v^2 / (2 a) plus one sample; the 5 cm against the
0.5 m grid; the wall time of a join. Offline (sim/plan_closed_loop.run_plan, RK4 step 2 ms,
law sampled at 20 ms): what the nodes drive in lockstep (test/nodes/test_nav_streams.py).
--quick: backstepping_ct only, no obstacle run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from wmr_controller.laws.registry import make_law  # noqa: E402
from wmr_controller.model.dynamics import DiffDriveModel  # noqa: E402
from wmr_controller.model.integrator import RobotState  # noqa: E402
from wmr_controller.model.robot_file import robot_from_parameter_file  # noqa: E402
from wmr_controller.reference import planned  # noqa: E402
from wmr_controller.reference.paper import Hold  # noqa: E402
from wmr_controller.reference.plan_examples import (  # noqa: E402
    GRID_START,
    World,
    example_case,
    rasterized,
)
from wmr_controller.reference.plan_geometry import (  # noqa: E402
    FILLET_SHARE,
    SIMPLIFY_SHARE,
    fitted_chain,
    polyline_distance,
)
from wmr_controller.reference.plan_settings import PlanSettings  # noqa: E402
from wmr_controller.reference.plan_streams import (  # noqa: E402
    ObstacleAppears,
    RandomRoutePlanner,
    ShiftingGridPlanner,
)
from wmr_controller.sim.closed_loop import simulate  # noqa: E402
from wmr_controller.sim.plan_closed_loop import (  # noqa: E402
    goal_yaw_of,
    robot_state_of,
    run_plan,
    torque_steps,
)

MODEL = DiffDriveModel(robot_from_parameter_file())
SETTINGS = PlanSettings()
GOAL = (18.5, 18.5)
LAWS = {
    "backstepping_ct": {"type": "backstepping_ct"},
    "pd_digital kp=kv=4": {"type": "pd_digital", "kp": 4.0, "kv": 4.0, "sample_period": 0.02},
}
STREAMS = {
    "route": lambda seed: RandomRoutePlanner(World(), GOAL, seed=seed),
    "grid": lambda seed: ShiftingGridPlanner(World(), 0.5, GOAL, seed=seed),
}
WALL = []  # wall s of each PlanReference.plan


def _timed_plan(original):
    def plan(self, poses, now, robot=None):
        t0 = time.perf_counter()
        out = original(self, poses, now, robot)
        WALL.append(time.perf_counter() - t0)
        return out

    return plan


def followed(run) -> dict:
    """Take and cross-track from take on, over the accepted plans."""
    takes, cross, checked = [], [], 0
    acc = run.accepted
    for (t0, poses, info), nxt in zip(acc, [*acc[1:], None], strict=True):
        takes.append(info["take"])
        on = (run.t >= t0 + info["take"]) & (run.t < (run.t[-1] if nxt is None else nxt[0]))
        if on.any():
            checked += 1
            cross.append(float(polyline_distance(run.axle[on], poses[:, :2]).max()))
    joins = {}
    for _, _, info in acc:
        joins[info["join"]] = joins.get(info["join"], 0) + 1
    return {
        "plans_accepted": len(acc),
        "joins": joins,
        "take_s": {
            "median": round(float(np.median(takes)), 2),
            "p95": round(float(np.percentile(takes, 95)), 2),
            "max": round(float(np.max(takes)), 2),
        },
        "plans_in_force_past_take": checked,
        "cross_track_after_take_max_m": round(max(cross), 4),
    }


def streams(law_spec, obstacle) -> dict:
    out = {}
    for name, make in STREAMS.items():
        singles = []
        for seed in (0, 1, 2):
            plan = make(seed)((1.5, 1.5))
            run = run_plan(MODEL, make_law(law_spec, MODEL), plan, None, "once",
                           goal_yaw=goal_yaw_of(plan))  # fmt: skip
            singles.append((plan, run))
        first = singles[0][0]
        WALL.clear()
        replan = run_plan(MODEL, make_law(law_spec, MODEL), first, make(10), "replan",
                          goal_yaw=goal_yaw_of(first))  # fmt: skip
        best = min(r.time_to_goal for _, r in singles)
        single_steps = [torque_steps(MODEL, r) for _, r in singles]  # (demanded, applied)
        replan_steps = torque_steps(MODEL, replan)
        out[name] = {
            "single_plans_time_to_goal_s": [round(r.time_to_goal, 2) for _, r in singles],
            "replanned_1hz_time_to_goal_s": round(replan.time_to_goal, 2),
            "over_best_single": round(replan.time_to_goal / best - 1.0, 3),
            "torque_step_n_m": {
                "single_max": round(max(a for _, a in single_steps), 3),
                "replanned": round(replan_steps[1], 3),
                "demanded_single_max": round(max(d for d, _ in single_steps), 3),
                "demanded_replanned": round(replan_steps[0], 3),
            },
            **followed(replan),
            "join_wall_s": {"mean": round(float(np.mean(WALL)), 4), "max": round(max(WALL), 4)},
        }
        if obstacle and name == "route":
            source = ObstacleAppears(make(10), first)
            run = run_plan(MODEL, make_law(law_spec, MODEL), first, source, "replan",
                           goal_yaw=goal_yaw_of(first))  # fmt: skip
            box = World((source.box,))
            after = [p for t, p, _ in run.accepted if t >= 20.0]
            seg = np.linspace(0.0, 1.0, 11)[:, None, None]
            plan_cl = min(
                box.clearance((p[:-1, :2] + seg * np.diff(p[:, :2], axis=0)).reshape(-1, 2)).min()
                for p in after
            )
            out["route_obstacle_at_20s"] = {
                "time_to_goal_s": round(run.time_to_goal, 2),
                "plans_clearance_from_it_m": round(float(plan_cl), 3),
                "robot_clearance_from_it_m": round(
                    float(box.clearance(run.axle[run.t >= 20.0]).min()), 3
                ),
            }
    return out


def stop(law_spec) -> dict:
    """A stop from cruising at max_speed on a straight: where the robot rests."""
    plan = np.array([[0.0, 0.0, 0.0], [30.0, 0.0, 0.0]])
    q0 = [MODEL.d, 0.0, 0.0]
    law = make_law(law_spec, MODEL)
    ref = planned.PlanReference(MODEL)
    ref.set_reference(Hold(q0), 0.0)
    state = RobotState(*q0)
    ref.plan(plan, 0.0, state)

    class Window:
        def __init__(self, traj, shift):
            self.traj, self.shift = traj, shift

        def evaluate(self, t):
            return self.traj.evaluate(np.asarray(t) + self.shift)

    res = simulate(MODEL, law, Window(ref.trajectory, 0.0), 6.0, 0.002, state, 0.02)
    state = robot_state_of(res.q[-1], res.dq[-1])
    v0 = state.v
    ref.stop(6.0, state)
    after = simulate(MODEL, law, Window(ref.trajectory, 0.0), 4.0, 0.002, state, 0.02)
    axle = after.q[:, :2] - MODEL.d * np.column_stack(
        [np.cos(after.q[:, 2]), np.sin(after.q[:, 2])]
    )
    a = SETTINGS.limits.max_acceleration
    tau = np.vstack([res.tau_wheels[::10], after.tau_wheels[::10]])
    return {
        "speed_m_s": round(v0, 4),
        "rest_distance_m": round(float(np.hypot(*(axle[-1] - axle[0]))), 4),
        "v2_over_2a_m": round(v0 * v0 / (2 * a), 4),
        "bound_v2_over_2a_plus_one_sample_m": round(v0 * v0 / (2 * a) + v0 * 0.02, 4),
        "torque_step_at_the_stop_n_m": round(float(np.abs(np.diff(tau, axis=0)).max()), 3),
    }


def grids(law_spec) -> dict:
    out = {}
    for name in ("grid_50cm", "grid_5cm"):
        plan = example_case(name)[0]
        run = run_plan(
            MODEL, make_law(law_spec, MODEL), plan, None, "once", goal_yaw=goal_yaw_of(plan)
        )
        out[name] = {
            "poses": len(plan),
            "time_to_goal_s": round(run.time_to_goal, 2),
            "cross_track_max_m": round(float(run.cross_track.max()), 4),
        }
    out["5cm_over_50cm"] = round(
        out["grid_5cm"]["time_to_goal_s"] / out["grid_50cm"]["time_to_goal_s"] - 1.0, 3
    )
    return out


def oblique_staircase(law_spec) -> dict:
    """A route along oblique lines rasterized on 8-connected grids (A*'s stair steps,
    plan_examples.rasterized) at 0.5 m and 5 cm: time to goal and cross-track."""
    route = RandomRoutePlanner(World(), GOAL).route(np.array(GRID_START))
    out = {}
    for res in (0.5, 0.05):
        plan = rasterized(route, res)
        run = run_plan(
            MODEL, make_law(law_spec, MODEL), plan, None, "once", goal_yaw=goal_yaw_of(plan)
        )
        radius = (SIMPLIFY_SHARE + FILLET_SHARE) * SETTINGS.corridor
        t0 = time.perf_counter()
        fitted = fitted_chain(plan[:, :2], radius)
        fit_wall = time.perf_counter() - t0
        out[f"{res:g} m"] = {
            "poses": len(plan),
            "fitted_lines": None if fitted is None else len(fitted[1]) - 1,
            "fit_wall_s": round(fit_wall, 4),
            "reference_duration_s": round(run.reference_end, 2),
            "time_to_goal_s": round(run.time_to_goal, 2),
            "cross_track_max_m": round(float(run.cross_track.max()), 4),
        }
    out["5cm_over_50cm"] = round(
        out["0.05 m"]["time_to_goal_s"] / out["0.5 m"]["time_to_goal_s"] - 1, 3
    )
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="backstepping_ct only, no obstacle")
    args = ap.parse_args(argv)
    planned.PlanReference.plan = _timed_plan(planned.PlanReference.plan)
    laws = list(LAWS)[:1] if args.quick else list(LAWS)
    limits = SETTINGS.limits
    out = {
        "settings": {
            "max_speed_m_s": limits.max_speed,
            "max_acceleration_m_s2": limits.max_acceleration,
            "corridor_m": SETTINGS.corridor,
            "replanning_period_s": 1.0,
            "take_bound_s": round(planned.take_bound(SETTINGS), 2),
        },
        "streams": {},
    }
    for i, law in enumerate(laws):
        out["streams"][law] = streams(LAWS[law], not args.quick and i == 0)
    out["stop_from_full_speed"] = {law: stop(LAWS[law]) for law in laws}
    out["grids"] = grids(LAWS[laws[0]])
    out["oblique_staircase"] = oblique_staircase(LAWS[laws[0]])
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
