"""The follow_path action's pure core: Nav2's goal and progress checkers, the distance left
along a path, speed limits, and the goals' life cycle (preemption, refusals, success,
progress failure, cancel, faults, feedback), against kinematic robots whose answers are known
in closed form."""

import math

import numpy as np
import pytest

from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import NodeSpec
from wmr_controller.runtime import follow_path as fp
from wmr_controller.runtime.follow_path import (
    ABORTED,
    CANCELED,
    SUCCEEDED,
    FollowPathCore,
    FollowPathSettings,
    GoalChecker,
    PathProgress,
    ProgressChecker,
    follow_path_problem,
    follow_path_specs,
    speed_limited,
)

T_NS = 20_000_000  # 20 ms samples


def straight(length=2.0, n=21, yaw=0.0):
    x = np.linspace(0.0, length, n)
    return np.column_stack([x, np.zeros(n), np.full(n, yaw)])


# ---- Nav2's checkers -----------------------------------------------------------------------
def test_goal_checker_tolerances_and_yaw_wrap():
    g = GoalChecker(0.25, 0.25, stateful=False)
    assert g.reached((1.8, 0.0), 0.0, (2.0, 0.0), 0.0)
    assert not g.reached((1.7, 0.1), 0.0, (2.0, 0.0), 0.0)  # 0.316 m
    assert not g.reached((2.0, 0.0), 0.3, (2.0, 0.0), 0.0)
    assert g.reached((2.0, 0.0), -math.pi + 0.1, (2.0, 0.0), math.pi - 0.1)  # 0.2 rad apart
    assert g.reached((2.0, 0.0), 2.0, (2.0, 0.0), None)  # no goal yaw: position only


@pytest.mark.parametrize("stateful", [True, False])
def test_goal_checker_stateful_keeps_the_position_once_reached(stateful):
    g = GoalChecker(0.25, 0.25, stateful)
    assert not g.reached((1.9, 0.0), 1.0, (2.0, 0.0), 0.0)  # position in, yaw out
    # it drifts out while it turns to the goal yaw
    assert g.reached((1.6, 0.0), 0.1, (2.0, 0.0), 0.0) is stateful
    g.reset()
    assert not g.reached((1.6, 0.0), 0.1, (2.0, 0.0), 0.0)


def test_progress_checker_fails_a_robot_that_stays_within_the_radius():
    p = ProgressChecker(0.5, 10.0)
    # a robot circling with radius 0.2 m about the start: never 0.5 m from it
    verdicts = []
    for k in range(1000):
        t = k * T_NS
        a = 0.5 * t / NS
        verdicts.append(p.check((0.2 * math.cos(a) - 0.2, 0.2 * math.sin(a)), t))
    first_false = verdicts.index(False)
    assert first_false * T_NS > 10 * NS >= (first_false - 1) * T_NS


def test_progress_checker_passes_a_robot_that_moves():
    p = ProgressChecker(0.5, 10.0)
    v = 0.06  # m/s: 0.5 m in 8.3 s, within the allowance each time
    assert all(p.check((v * k * T_NS / NS, 0.0), k * T_NS) for k in range(5000))
    p.reset()  # the baseline goes with the reset: a stop from here fails 10 s later
    assert p.check((0.0, 0.0), 0)
    assert p.check((0.0, 0.0), 10 * NS) and not p.check((0.0, 0.0), 10 * NS + 1)


# ---- the distance left ----------------------------------------------------------------------
def test_distance_left_along_an_l_shaped_path():
    poses = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 3.0]])
    progress = PathProgress(poses)
    assert progress.remaining((0.0, 0.0)) == pytest.approx(5.0)
    assert progress.remaining((0.5, 0.2)) == pytest.approx(4.5)  # projected on the path
    assert progress.remaining((1.0, 0.0)) == pytest.approx(4.0)
    assert progress.remaining((2.1, 1.0)) == pytest.approx(2.0)
    assert progress.remaining((2.0, 3.5)) == pytest.approx(0.0)


def test_distance_left_is_not_cut_short_where_a_route_comes_back_near_itself():
    """Out 2 m along y = 0 and back along y = 0.1 (4.1 m): a robot on the way out at y = 0.06
    is nearer the way back, but the path ahead within the window is the way out."""
    out = np.column_stack([np.linspace(0.0, 2.0, 41), np.zeros(41)])
    back = out[::-1] + [0.0, 0.1]
    progress = PathProgress(np.vstack([out, back]), window=1.0)
    for x in np.arange(0.0, 1.0, 0.05):  # outwards
        assert progress.remaining((x, 0.06)) == pytest.approx(4.1 - x, abs=1e-9)
    for x in np.arange(1.0, 2.0, 0.05):  # on to the turn, on the way out
        assert progress.remaining((x, 0.0)) == pytest.approx(4.1 - x, abs=1e-9)
    for x in np.arange(2.0, 0.0, -0.05):  # back
        assert progress.remaining((x, 0.1)) == pytest.approx(x, abs=1e-9)
    assert progress.remaining((1.0, 0.0)) == pytest.approx(0.05, abs=1e-9)  # never backwards


def test_distance_left_of_one_pose_and_of_a_point_behind_the_start():
    assert PathProgress(np.array([[1.0, 1.0]])).remaining((1.0, 4.0)) == pytest.approx(3.0)
    assert PathProgress(straight()[:, :2]).remaining((-1.0, 0.0)) == pytest.approx(2.0)


# ---- speed limits ---------------------------------------------------------------------------
def test_speed_limit_as_nav2s_speed_filter_sends_it():
    assert speed_limited(0.5, True, 50.0) == pytest.approx(0.25)
    assert speed_limited(0.5, True, 100.0) == pytest.approx(0.5)
    assert speed_limited(0.5, False, 0.2) == pytest.approx(0.2)
    assert speed_limited(0.5, False, 2.0) == pytest.approx(0.5)  # never above the plan's
    assert speed_limited(0.5, True, 0.0) == speed_limited(0.5, False, 0.0) == 0.5  # no limit
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ConfigError, match="speed_limit"):
            speed_limited(0.5, False, bad)
    with pytest.raises(ConfigError, match="at most 100"):
        speed_limited(0.5, True, 150.0)


# ---- parameters -----------------------------------------------------------------------------
def spec():
    return NodeSpec("n", "test", follow_path_specs(), rules=(follow_path_problem,))


def test_parameters_defaults_are_nav2s_and_the_settings():
    values = spec().validate({})
    s = FollowPathSettings.from_values(values)
    assert s == FollowPathSettings()
    assert (s.xy_goal_tolerance, s.yaw_goal_tolerance, s.stateful) == (0.25, 0.25, True)
    assert (s.required_movement_radius, s.movement_time_allowance) == (0.5, 10.0)


@pytest.mark.parametrize(
    "values, words",
    [
        ({"follow_path.controller_ids": []}, "at least one id"),
        ({"follow_path.controller_ids": ["A", "B"]}, "one law per controller id"),
        (
            {"follow_path.controller_ids": ["A", "A"], "follow_path.controller_laws": ["x", "y"]},
            "distinct",
        ),
        ({"follow_path.xy_goal_tolerance": 0.0}, "follow_path.xy_goal_tolerance"),
    ],
)
def test_parameters_refused_name_the_problem(values, words):
    with pytest.raises(ConfigError, match=words):
        spec().validate(values)


# ---- goals ----------------------------------------------------------------------------------
def goal(poses=None, **ids):
    return {"poses": straight() if poses is None else poses, **ids}


def drive(core, v, t0_ns=0, steps=2000, y=0.0, yaw=0.0, at_rest=False, x0=0.0):
    """A robot at speed v along x from x0: (k, ending, feedbacks) of the sample that ended."""
    feedbacks = []
    for k in range(steps):
        t = t0_ns + k * T_NS
        x = x0 + v * (t - t0_ns) / NS
        ending, feedback = core.sample(t, (x, y), yaw, v, 0.0, at_rest)
        if feedback is not None:
            feedbacks.append((t, feedback))
        if ending is not None:
            return k, ending, feedbacks
    return None, None, feedbacks


def test_a_goal_succeeds_by_the_goal_checker_on_the_odometry():
    core = FollowPathCore()
    endings, take = core.start("g1", goal(), 0)
    assert endings == [] and take
    assert core.planned("accepted", "") is None
    v = 0.4
    k, ending, feedbacks = drive(core, v)
    assert ending == fp.Ending("g1", SUCCEEDED, fp.NONE, "")
    # first sample within 0.25 m of the goal at (2, 0)
    assert k == math.ceil((2.0 - 0.25) / v / (T_NS / NS) - 1e-9)
    assert core.active is None
    # feedback every 0.1 s (every 5th sample), the distance left along the path, the speed
    times = np.array([t for t, _ in feedbacks])
    assert np.all(np.diff(times) == 5 * T_NS)
    for t, f in feedbacks:
        assert f.distance_to_goal == pytest.approx(2.0 - v * t / NS)
        assert f.speed == pytest.approx(v)


def test_no_success_before_the_goal_plan_is_the_reference():
    """A deferred plan: the robot near the goal of another plan is not this goal's success."""
    core = FollowPathCore()
    core.start("g1", goal(), 0)
    assert core.planned("deferred", "deferred: speed 0.01 m/s during the blend") is None
    ending, _ = core.sample(0, (2.0, 0.0), 0.0, 0.0, 0.0, True)
    assert ending is None
    core.planned("accepted", "")
    ending, _ = core.sample(T_NS, (2.0, 0.0), 0.0, 0.0, 0.0, True)
    assert ending.state == SUCCEEDED


def test_success_waits_for_the_goal_yaw():
    core = FollowPathCore()
    core.start("g1", goal(straight(yaw=math.pi / 2)), 0)
    core.planned("accepted", "")
    ending, _ = core.sample(0, (1.9, 0.0), 0.0, 0.0, 0.0, False)
    assert ending is None  # in position, not facing the goal yaw
    yaws = np.linspace(0.0, math.pi / 2, 101)
    for k, yaw in enumerate(yaws[1:], 1):  # turning in place, drifting 0.4 m off
        ending, _ = core.sample(k * T_NS, (1.9, 0.4 * k / 100), yaw, 0.0, 1.0, False)
        if ending is not None:
            break
    assert ending.state == SUCCEEDED
    assert math.pi / 2 - yaw <= 0.25 < math.pi / 2 - yaws[k - 1]  # stateful: drift ignored


def test_goal_ids_empty_select_the_default_unknown_are_invalid_controller():
    settings = FollowPathSettings(controller_ids=("FollowPath", "Precise"),
                                  controller_laws=("ct_controller", "backstepping_ct"))  # fmt: skip
    core = FollowPathCore(settings)
    endings, take = core.start("g1", goal(controller_id=""), 0)
    assert take and core.active.controller == "FollowPath"
    endings, take = core.start("g2", goal(controller_id="Precise"), 0)
    assert take and core.law_of(core.active.controller) == "backstepping_ct"
    assert endings == [fp.Ending("g1", ABORTED, fp.NONE, "preempted by a new goal")]
    endings, take = core.start("g3", goal(controller_id="MPPI"), 0)
    assert not take and core.active is None
    assert endings[0] == fp.Ending("g2", ABORTED, fp.NONE, "preempted by a new goal")
    assert endings[1].goal_id == "g3" and endings[1].error_code == fp.INVALID_CONTROLLER
    assert "'MPPI'" in endings[1].error_msg and "FollowPath" in endings[1].error_msg
    for key in ("goal_checker_id", "progress_checker_id"):
        endings, take = core.start("g4", goal(**{key: "other"}), 0)
        assert not take and endings[-1].error_code == fp.INVALID_CONTROLLER
        assert key in endings[-1].error_msg


def test_an_empty_or_refused_path_is_invalid_path_with_the_reason():
    core = FollowPathCore()
    endings, take = core.start("g1", goal(np.zeros((0, 3))), 0)
    assert not take and endings == [fp.Ending("g1", ABORTED, fp.INVALID_PATH, "the path is empty")]
    core.start("g2", goal(), 0)
    reason = "poses[3].pose.orientation: [0.0, 0.0, 0.0, 0.0] is not a unit quaternion"
    assert core.planned("refused", reason) == fp.Ending("g2", ABORTED, fp.INVALID_PATH, reason)
    core.start("g3", goal(), 0)
    stopped = core.planned("stopped", "plan: 1.20 m from the robot's reference")
    assert stopped.state == ABORTED and stopped.error_code == fp.NO_VALID_CONTROL


def test_a_robot_that_cannot_move_fails_to_make_progress_after_the_allowance():
    core = FollowPathCore()
    t0 = 3 * NS
    core.start("g1", goal(), t0)
    core.planned("accepted", "")
    k, ending, _ = drive(core, 0.0, t0_ns=t0, steps=1000)
    assert ending.state == ABORTED and ending.error_code == fp.FAILED_TO_MAKE_PROGRESS
    assert "0.5 m" in ending.error_msg and "10 s" in ending.error_msg
    assert k * T_NS > 10 * NS >= (k - 1) * T_NS


def test_preemptions_every_second_do_not_restart_the_progress_allowance():
    """As in Nav2 (the progress checker is reset at a new goal, not at a preemption): a stuck
    robot re-planned every second still fails 10 s after its goal came."""
    core = FollowPathCore()
    ending = None
    for k in range(1000):
        t = k * T_NS
        if k % 50 == 0:
            core.start(f"g{k}", goal(), t)
            core.planned("accepted", "")
        ending, _ = core.sample(t, (0.0, 0.0), 0.0, 0.0, 0.0, False)
        if ending is not None:
            break
    assert ending.error_code == fp.FAILED_TO_MAKE_PROGRESS
    assert k * T_NS > 10 * NS >= (k - 1) * T_NS


def test_a_canceled_goal_ends_canceled_once_robot_and_reference_are_at_rest():
    core = FollowPathCore()
    core.start("g1", goal(), 0)
    core.planned("accepted", "")
    assert not core.cancel("other")
    assert core.cancel("g1")
    # braking: still moving, the reference not at rest: feedback, no ending
    ending, feedback = core.sample(0, (1.0, 0.0), 0.0, 0.2, 0.0, False)
    assert ending is None and feedback is not None
    ending, _ = core.sample(T_NS, (1.1, 0.0), 0.0, 0.02, 0.0, True)
    assert ending is None  # the reference is at rest, the robot not yet
    ending, _ = core.sample(2 * T_NS, (1.1, 0.0), 0.0, 0.001, 0.0, True)
    assert ending.state == CANCELED and ending.goal_id == "g1"
    # a cancel at the goal ends canceled, not succeeded
    core.start("g2", goal(), 0)
    core.planned("accepted", "")
    core.cancel("g2")
    assert core.sample(0, (2.0, 0.0), 0.0, 0.0, 0.0, True)[0].state == CANCELED


def test_faults_abort_the_goal_with_the_reason():
    core = FollowPathCore()
    assert core.fault(fp.UNKNOWN, "lockstep: the plant is silent") is None  # no goal
    core.start("g1", goal(), 0)
    assert core.odometry_age(int(0.4 * NS), 0) is None
    ending = core.odometry_age(int(0.6 * NS), 0)
    assert ending.error_code == fp.TF_ERROR and "0.60 s old" in ending.error_msg
    core.start("g2", goal(), 5 * NS)
    ending = core.odometry_age(6 * NS, None)
    assert ending.error_code == fp.TF_ERROR and "no odometry" in ending.error_msg
    core.start("g3", goal(), 0)
    ending = core.fault(fp.UNKNOWN, "lockstep: the plant is silent")
    assert ending == fp.Ending("g3", ABORTED, fp.UNKNOWN, "lockstep: the plant is silent")


def test_result_codes_are_nav2s():
    """The core's codes equal nav2_msgs' (the generated Result's constants) where it is built."""
    action = pytest.importorskip("nav2_msgs.action", reason="nav2_msgs not built")
    result = action.FollowPath.Result
    for name in ("NONE", "UNKNOWN", "INVALID_CONTROLLER", "TF_ERROR", "INVALID_PATH",
                 "PATIENCE_EXCEEDED", "FAILED_TO_MAKE_PROGRESS", "NO_VALID_CONTROL",
                 "CONTROLLER_TIMED_OUT"):  # fmt: skip
        assert getattr(fp, name) == getattr(result, name), name


@pytest.mark.parametrize("frame", ["map", "base_link"])
def test_a_path_in_another_frame_is_invalid_path_naming_both_frames(frame):
    core = FollowPathCore(frame_id="odom")
    endings, take = core.start("g1", goal(frame_id=frame), 0)
    (ending,) = endings
    assert not take and ending.error_code == fp.INVALID_PATH and core.active is None
    assert f"'{frame}'" in ending.error_msg and "'odom'" in ending.error_msg


@pytest.mark.parametrize("frame", ["odom", ""])
def test_a_path_in_the_tracking_frame_or_without_one_is_taken(frame):
    core = FollowPathCore(frame_id="odom")
    endings, take = core.start("g1", goal(frame_id=frame), 0)
    assert take and endings == [] and core.active.goal_id == "g1"
