"""``path_publisher``'s parameters, and the trajectory they describe."""

from __future__ import annotations

from wmr_controller.common.constants import DEFAULT_SAMPLE_PERIOD, NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import NodeSpec, ParamSpec, boolean, choice, double, string
from wmr_controller.reference.registry import TRAJECTORY_KEYS, TRAJECTORY_TYPES, trajectory_keys
from wmr_controller.runtime.lockstep import participant_specs
from wmr_controller.runtime.path import MAX_WINDOW_POINTS
from wmr_sim.robot_file import robot_from_parameter_file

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


def window_points(values: dict) -> int:
    return int(round(values["horizon"] * NS)) // int(round(values["point_spacing"] * NS)) + 2


def _window_problem(values: dict) -> str | None:
    """Why horizon / point_spacing / publish_period cannot work, or None."""
    horizon, spacing = values["horizon"], values["point_spacing"]
    points = window_points(values)
    if points > MAX_WINDOW_POINTS:
        return (
            f"horizon: {horizon} s every point_spacing {spacing} s is {points} points per "
            f"window, more than {MAX_WINDOW_POINTS}"
        )
    if values["publish_period"] >= horizon - spacing:
        return (
            f"publish_period: {values['publish_period']} s must be shorter than horizon - "
            f"point_spacing ({horizon - spacing:g} s), or the reference lapses between windows"
        )
    return None


def path_spec() -> NodeSpec:
    params = [
        choice("trajectory.type", "figure_eight", TRAJECTORY_TYPES, "Analytic reference", True),
        double(
            "point_spacing",
            DEFAULT_SAMPLE_PERIOD,
            "Time between reference points; the controller's T",
            "s",
            1e-4,
            10.0,
            read_only=True,
        ),
        double("horizon", 2.0, "Look-ahead of each window", "s", 0.01, 3600.0),
        double("publish_period", 0.5, "Window republish period", "s", 1e-3, 60.0),
        double("plan.max_speed", 0.5, "Speed limit for /plan paths", "m/s", 1e-3, 10.0),
        double(
            "plan.max_acceleration", 0.5, "Acceleration limit for /plan paths", "m/s^2", 1e-3, 20.0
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
        double(
            "robot.cg_offset",
            robot_from_parameter_file().cg_offset,
            "CG ahead of the axle, for the feasible families",
            "m",
            read_only=True,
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
    ]
    params += [_trajectory_param(k) for k in TRAJECTORY_KEYS]
    return NodeSpec(
        "path_publisher",
        "The navigation interface: an analytic reference (trajectory.*), replaced by each "
        "nav_msgs/Path on /plan, published as look-ahead /desired_trajectory windows.",
        tuple(params),
        rules=(_window_problem,),
        example="path_publisher --ros-args -p trajectory.type:=circle -p trajectory.radius:=2.0",
    )
