"""The loop driven only through ``follow_path``, as processes: scripts/run_closed_loop.sh
--follow-path CASE (path_publisher, ct_controller, plant_sim, the recorder and nav_client, in
lockstep: deterministic), nav_client sending the plan as a goal and a re-planned goal every
second from the robot's pose (each one preempting the last, as bt_navigator). On every plan of
the navigation suite: the last goal SUCCEEDED, the robot at rest inside the goal checker's
tolerances (from the recorded /odom, not from the server's word), and on the plan's corridor
all the way (the reference within plan.corridor of the plan, the robot within the law's
cross-track bound of the reference, 5 cm for backstepping_ct: test/nodes/test_nav_lockstep.py)."""

from __future__ import annotations

import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("nav2_msgs", reason="nav2_msgs not built: run scripts/setup.sh")

from conftest import fresh_domain_id  # noqa: E402

from wmr_controller.common.angles import quaternion_yaw  # noqa: E402
from wmr_controller.model.robot_file import robot_from_parameter_file  # noqa: E402
from wmr_controller.recording.bag_reader import BagReader  # noqa: E402
from wmr_controller.reference.plan_examples import CASE_NAMES, example_case  # noqa: E402
from wmr_controller.reference.plan_geometry import polyline_distance  # noqa: E402
from wmr_controller.reference.planned import PlanSettings  # noqa: E402
from wmr_controller.runtime.follow_path import FollowPathSettings  # noqa: E402
from wmr_controller.sim.plan_closed_loop import goal_yaw_of, time_to_goal  # noqa: E402
from wmr_controller.wire.cdr import read_odometry  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "run_closed_loop.sh"
D = robot_from_parameter_file().cg_offset
GOAL = FollowPathSettings()
CROSS_TRACK = PlanSettings().corridor + 0.05  # the reference's corridor + the law's bound


def odometry(bag):
    """(stamp s, axle x, axle y, yaw, v) of every recorded /odom."""
    out = []
    for m in BagReader(bag):
        if m.topic == "/odom":
            stamp, p, q, lin, _ = read_odometry(m.data)
            th = quaternion_yaw(*q)
            out.append((stamp / 1e9, p[0] - D * math.cos(th), p[1] - D * math.sin(th), th, lin[0]))
    return np.array(out)


# The progress checker's allowance where a plan itself dwells: the noisy polyline's route has a
# hairpin of 5 cm radius near (4.71, 16.05), driven at the plan's limits in about 17 s within
# 0.5 m (offline, sent once: sim/plan_closed_loop.run_plan), where Nav2's default checker
# (0.5 m in 10 s) would end the goal whatever the controller.
MOVEMENT_TIME_ALLOWANCE = {"noisy_polyline": 25.0}  # s


def drive(tmp_path, case, clock="lockstep", goals="replan"):
    """scripts/run_closed_loop.sh --follow-path CASE: the last goal succeeded, every goal
    before it preempted without an error; the recorded odometry."""
    tmp_path = tmp_path / goals
    plan = example_case(case)[0]
    length = float(np.hypot(*np.diff(plan[:, :2], axis=0).T).sum())
    duration = 1.5 * length / PlanSettings().limits.max_speed + 15.0  # turns, cusps, settling
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    extra = ["--follow-path-goals", goals]
    tmp_path.mkdir(parents=True, exist_ok=True)
    if case in MOVEMENT_TIME_ALLOWANCE:
        params = tmp_path / "progress.yaml"
        params.write_text(
            "path_publisher:\n  ros__parameters:\n    follow_path:\n"
            f"      movement_time_allowance: {MOVEMENT_TIME_ALLOWANCE[case]}\n"
        )
        extra += ["--params-file", str(params)]
    proc = subprocess.run(
        ["bash", str(SCRIPT), "--follow-path", case, "--duration", f"{duration:.0f}",
         "--clock", clock, "--output", str(tmp_path / "run"), *extra],
        env=env, capture_output=True, text=True, timeout=380,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "run_closed_loop: nav_client: follow_path: goal succeeded" in proc.stdout
    log = (tmp_path / "run" / "logs" / "nav_client.log").read_text()
    assert "error_code" not in log  # every goal before the last ended preempted, no error
    return plan, odometry(tmp_path / "run" / "bag")


def at_rest_at_the_goal(plan, o) -> None:
    _, x, y, yaw, v = o[-1]
    assert math.hypot(x - plan[-1, 0], y - plan[-1, 1]) <= GOAL.xy_goal_tolerance
    goal_yaw = goal_yaw_of(plan)
    if goal_yaw is not None:
        assert abs(math.remainder(yaw - goal_yaw, 2 * math.pi)) <= GOAL.yaw_goal_tolerance
    assert abs(v) < 0.01  # at rest at the goal


@pytest.mark.process("starts scripts/run_closed_loop.sh --follow-path --clock realtime")
@pytest.mark.timeout(400)
def test_a_realtime_run_with_the_prediction_on_reaches_the_goal(tmp_path):
    """Realtime (the controller's timer, the prediction through the odometry's age, on by
    default): the outcome Nav2 reads is the lockstep run's, inside the goal checker's
    tolerances; the tracking figures are noisy here and not compared."""
    plan, o = drive(tmp_path, "zigzag", clock="realtime")
    at_rest_at_the_goal(plan, o)


@pytest.mark.process("starts scripts/run_closed_loop.sh --follow-path")
@pytest.mark.timeout(400)
@pytest.mark.parametrize("case", CASE_NAMES)
def test_every_plan_driven_through_follow_path_goals_succeeds(tmp_path, case):
    """Re-planned goals every second (bt_navigator's preemptions) against the plan as one
    goal: both succeed on the corridor, and the re-planned run takes at most 20 % longer to
    the goal with at most 20 % more RMS cross-track to the plan (plus 1 mm: the floor of what
    two references of one route differ by)."""
    runs = {}
    for goals in ("once", "replan"):
        plan, o = drive(tmp_path, case, goals=goals)
        at_rest_at_the_goal(plan, o)
        cross = polyline_distance(o[:, 1:3], plan[:, :2])
        assert cross.max() <= CROSS_TRACK, goals
        goal = plan[-1, :2]
        ttg = time_to_goal(o[:, 0] - o[0, 0], o[:, 1:3], o[:, 3], goal, goal_yaw_of(plan))
        runs[goals] = (ttg, float(np.sqrt(np.mean(cross**2))))
    (t1, rms1), (t2, rms2) = runs["once"], runs["replan"]
    assert t2 <= 1.2 * t1, runs
    assert rms2 <= 1.2 * rms1 + 0.001, runs
