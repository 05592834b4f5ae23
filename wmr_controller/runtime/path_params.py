"""``path_publisher``'s parameters, the trajectory they describe and the plan settings."""

from __future__ import annotations

import math
from dataclasses import fields, replace

from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import (
    NodeSpec,
    ParamSpec,
    boolean,
    choice,
    double,
    integer_param,
    string,
)
from wmr_controller.common.topics import MAX_WINDOW_POINTS
from wmr_controller.laws.base import SAMPLE_PERIOD
from wmr_controller.model.robot_file import robot_param_specs
from wmr_controller.reference.plan_direction import IDENTITY_CHOICES
from wmr_controller.reference.plan_settings import CUSP_CHOICES, PlanSettings
from wmr_controller.reference.plan_timing import Limits
from wmr_controller.reference.registry import TRAJECTORY_KEYS, TRAJECTORY_TYPES, trajectory_keys
from wmr_controller.runtime.follow_path import follow_path_problem, follow_path_specs
from wmr_controller.runtime.lockstep import background_specs, participant_specs

KINDS = {"number": "double", "xy": "double_array", "pose": "double_array", "points": "double_array"}
SIZES = {"xy": 2, "pose": 3}


def _trajectory_param(key: str) -> ParamSpec:
    kind, unit, what, default = TRAJECTORY_KEYS[key]
    if kind == "points":
        default = [c for point in default for c in point]
        what += ", flat: [x0, y0, x1, y1, ...]"
    validation = {"fixed_size<>": [SIZES[kind]]} if kind in SIZES else {}
    if kind == "points":
        validation = {"size_gt<>": [3]}
    value = float(default) if kind == "number" else [float(v) for v in default]
    return ParamSpec(
        f"trajectory.{key}", KINDS[kind], value, f"Trajectory: {what}", unit, True, validation
    )


def trajectory_mapping(values: dict) -> dict:
    """The scenario-style trajectory mapping of ``trajectory.type``'s own keys."""
    kind = values["trajectory.type"]
    spec = {"type": kind}
    for key in trajectory_keys(kind):
        value = values[f"trajectory.{key}"]
        if TRAJECTORY_KEYS[key][0] == "points":
            if len(value) % 2:
                raise ConfigError("trajectory.points: expected [x0, y0, x1, y1, ...]")
            value = [list(value[i : i + 2]) for i in range(0, len(value), 2)]
        spec[key] = value
    return spec


def parameters_of_trajectory(spec: dict) -> dict:
    """The node parameters of a (scenario) trajectory mapping: the inverse."""
    out = {"trajectory.type": spec["type"]}
    for key, value in spec.items():
        if key == "type":
            continue
        kind = TRAJECTORY_KEYS[key][0]
        if kind == "points":
            value = [float(c) for p in value for c in p]
        elif kind == "number":
            value = float(value)
        else:
            value = [float(c) for c in value]
        out[f"trajectory.{key}"] = value
    return out


REFUSAL_CHOICES = ("stop", "hold")
_S, _L = PlanSettings(), Limits()


def plan_specs() -> tuple[ParamSpec, ...]:
    """The ``plan.*`` parameters: how a /plan becomes the reference (docs/navigation.md).
    Defaults from PlanSettings and Limits, the one place they are set."""
    return (
        double("plan.max_speed", _L.max_speed, "Plans: speed limit", "m/s", 1e-3, 10.0),
        double(
            "plan.max_acceleration",
            _L.max_acceleration,
            "Plans: tangential acceleration limit",
            "m/s^2",
            1e-3,
            20.0,
        ),
        double(
            "plan.max_lateral_acceleration",
            _L.max_lateral_acceleration,
            "Plans: lateral acceleration limit (v^2 kappa)",
            "m/s^2",
            1e-3,
            20.0,
        ),
        double("plan.max_yaw_rate", _L.max_yaw_rate, "Plans: yaw rate limit", "rad/s", 1e-3),
        double(
            "plan.max_yaw_acceleration",
            _L.max_yaw_acceleration,
            "Plans: yaw acceleration limit",
            "rad/s^2",
            1e-3,
        ),
        double(
            "plan.smoothing_time",
            _L.smoothing_time,
            "Plans: width of the time law's two moving averages (continuous jerk)",
            "s",
            1e-3,
            10.0,
        ),
        double(
            "plan.torque_fraction",
            _S.torque_fraction,
            "Plans: share of robot.max_wheel_torque the reference may demand (the rest is "
            "left to feedback); accelerations are scaled down until it holds",
            "",
            1e-3,
            1.0,
        ),
        double(
            "plan.corridor",
            _S.corridor,
            "Plans: the reference's axle path stays within 0.9 corridor of the plan's polyline",
            "m",
            1e-3,
            100.0,
        ),
        double(
            "plan.min_spacing",
            _S.min_spacing,
            "Plans: poses closer than this to the previous one are dropped",
            "m",
            1e-6,
            100.0,
        ),
        double(
            "plan.pivot_angle",
            _S.pivot_angle,
            "Plans: corners sharper than this are a stop and an in-place turn",
            "rad",
            1e-3,
            math.pi,
        ),
        double(
            "plan.goal_yaw_tolerance",
            _S.goal_yaw_tolerance,
            "Plans: a goal yaw farther than this from the arrival heading: turn in place",
            "rad",
            1e-3,
            math.pi,
        ),
        choice(
            "plan.cusps",
            _S.cusps,
            CUSP_CHOICES,
            "Plans: at a change of driving direction stop and reverse, or refuse the plan",
        ),
        double(
            "plan.same_tolerance",
            _S.same_tolerance,
            "Plans: a plan this close to the current one (m and rad) changes nothing",
            "m",
            1e-6,
        ),
        double(
            "plan.max_join_distance",
            _S.max_join_distance,
            "Plans: a plan farther than this from the robot (and from its reference, where the "
            "robot is on it) is refused",
            "m",
            1e-3,
        ),
        double(
            "plan.rejoin_distance",
            _S.rejoin_distance,
            "Plans: a robot farther than this from the reference is joined from its own "
            "state (/odom), at a plan and at once (the governor of a large error)",
            "m",
            1e-3,
        ),
        double(
            "plan.blend_time",
            _S.blend_time,
            "Plans: a join from a reference that is not a plan's drive (an analytic one, the "
            "robot's state) is blended in over this time (or 1/2, 1/4 of it)",
            "s",
            1e-3,
            60.0,
        ),
        double(
            "plan.blend_min_speed",
            _S.blend_min_speed,
            "Plans: slower than this during a join: defer the plan (then stop and start)",
            "m/s",
            1e-3,
        ),
        double(
            "plan.blend_max_heading",
            _S.blend_max_heading,
            "Plans: a start from rest within this of the heading curves onto the plan (no "
            "in-place turn); a larger heading change at a blend: stop, turn, start",
            "rad",
            1e-3,
            math.pi,
        ),
        double(
            "plan.max_defer",
            _S.max_defer,
            "Plans: a plan that cannot be blended in yet is retried for this long",
            "s",
            1e-3,
        ),
        double(
            "plan.retry_period",
            0.2,
            "Plans: a deferred plan is retried this often (robot time); the robot's distance "
            "from its reference is checked at each /odom",
            "s",
            1e-3,
            60.0,
        ),
        integer_param(
            "plan.max_poses",
            _S.max_poses,
            "Plans: a plan with more poses is refused",
            "",
            1,
            10_000_000,
        ),
        choice(
            "plan.identity_yaws",
            _S.identity_yaws,
            IDENTITY_CHOICES,
            "Plans whose poses but the last all have the identity orientation: auto (no "
            "direction where yaw 0 cannot be the heading: a segment off the x axis, or a goal "
            "yaw not 0), none (never a direction: driven forwards), orientation (yaw 0 is a "
            "heading like any other)",
        ),
        boolean(
            "plan.goal_yaw",
            _S.goal_yaw,
            "Plans: the last pose's orientation is the goal yaw, whatever its value (false: "
            "the goal is a position only)",
        ),
        choice(
            "plan.on_refusal",
            "stop",
            REFUSAL_CHOICES,
            "Plans: a refused plan either stops the robot on the path it has (brake to rest "
            "within the limits and stay: never carry on to the old goal) or holds the current "
            "reference (carries on to its end); a warning either way",
        ),
        double(
            "plan.warn_distance",
            0.3,
            "Plans: warn (once per plan) when a plan starts farther than this from the robot",
            "m",
            1e-3,
        ),
        double(
            "plan.max_duration",
            600.0,
            "Plans: warn when a plan's reference lasts longer than this",
            "s",
            1e-3,
        ),
    )


def plan_settings(values: dict) -> PlanSettings:
    """The PlanSettings of the ``plan.*`` values (ConfigError naming a bad one)."""
    limits = Limits(
        values["plan.max_speed"],
        values["plan.max_acceleration"],
        values["plan.max_lateral_acceleration"],
        values["plan.max_yaw_rate"],
        values["plan.max_yaw_acceleration"],
        values["plan.smoothing_time"],
    )
    names = [f.name for f in fields(PlanSettings) if f.name != "limits"]  # plan.<name> each
    return PlanSettings(limits=limits, **{n: values[f"plan.{n}"] for n in names})


def _plan_problem(values: dict) -> str | None:
    """Why the plan.* values cannot work together, or None."""
    try:
        plan_settings(values)
    except ConfigError as exc:
        return str(exc)
    return None


def window_points(values: dict) -> int:
    return int(round(values["horizon"] * NS)) // int(round(values["sample_period"] * NS)) + 2


def _window_problem(values: dict) -> str | None:
    """Why horizon / sample_period / publish_period cannot work, or None."""
    horizon, spacing = values["horizon"], values["sample_period"]
    points = window_points(values)
    if points > MAX_WINDOW_POINTS:
        return (
            f"horizon: {horizon} s every sample_period {spacing} s is {points} points per "
            f"window, more than {MAX_WINDOW_POINTS}"
        )
    if values["publish_period"] >= horizon - spacing:
        return (
            f"publish_period: {values['publish_period']} s must be shorter than horizon - "
            f"sample_period ({horizon - spacing:g} s), or the reference lapses between windows"
        )
    return None


# Samples robot time may run ahead of path_publisher while no plan has come (its lockstep.lag,
# as scenario_params sets it): like the recorder's lag, at most topics.MAX_LAG_SAMPLES (its
# /odom history then keeps 1000), so it handles every /odom (a window is due at one of them)
PATH_LAG_SAMPLES = 100


def path_spec() -> NodeSpec:
    params = [
        choice("trajectory.type", "figure_eight", TRAJECTORY_TYPES, "Analytic reference", True),
        replace(
            SAMPLE_PERIOD,
            description="Sample period T: the time between reference points (the controller's T)",
            read_only=True,
        ),
        double("horizon", 2.0, "Look-ahead of each window", "s", 0.01, 3600.0),
        double(
            "publish_period",
            0.5,
            "Window republish period (lockstep: of robot time, at the /odom of that time)",
            "s",
            1e-3,
            60.0,
        ),
        string("frame_id", "odom", "Frame of the reference"),
        double(
            "display_duration",
            60.0,
            "Length of /desired_path for unbounded references",
            "s",
            0.1,
            3600.0,
        ),
        boolean("use_sim_time", False, "Run on /clock (fast and lockstep runs)"),
        boolean(
            "start_on_odometry",
            True,
            "On the wall clock, the analytic reference starts with the robot, at the first /odom "
            "stamp, and no window is published before it (false: at this node's start); on sim "
            "time both start at 0",
            read_only=True,
        ),
        *participant_specs(),
        *background_specs(),
        double(
            "lockstep.lag",
            0.0,
            "Lockstep, while no plan has come: robot time may run this far ahead of the last "
            "/odom handled, as far as the windows cover (0: it waits for this node at every "
            "sample). At most 998 samples (the /odom history then keeps 1000); 0 when a planner "
            "takes part in the handshake (a plan ends the lag, with a warning)",
            "s",
            0.0,
            3600.0,
            read_only=True,
        ),
        *plan_specs(),
        *follow_path_specs(),
        *robot_param_specs(),
    ]
    params += [_trajectory_param(k) for k in TRAJECTORY_KEYS]
    return NodeSpec(
        "path_publisher",
        "The navigation interface: an analytic reference (trajectory.*), replaced by each "
        "nav_msgs/Path on /plan, published as look-ahead /desired_trajectory windows.",
        tuple(params),
        rules=(_window_problem, _plan_problem, follow_path_problem),
        example="path_publisher --ros-args -p trajectory.type:=circle -p trajectory.radius:=2.0",
    )
