"""``ct_controller``'s parameters (the law's: laws/parameters.py)."""

from __future__ import annotations

from dataclasses import replace

from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import NodeSpec, boolean, choice, double, string
from wmr_controller.laws.base import GAIN_TERMS, INTEGRAL_LIMIT, SAMPLE_PERIOD, gain_spec
from wmr_controller.laws.parameters import law_mapping
from wmr_controller.laws.registry import LAW_TYPES, make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.robot_file import robot_from_parameters, robot_param_specs
from wmr_controller.runtime.lockstep import participant_specs, realtime_specs
from wmr_controller.runtime.predictor import StatePredictor

TRIGGERS = ("timer", "odom")


def build_law(values: dict):
    """The law the (validated) parameters describe, with the controller's own model."""
    model = DiffDriveModel(robot_from_parameters(values))
    return make_law(law_mapping(values), model)


def prediction_specs() -> tuple:
    """``prediction.*``: the law on the state predicted to when its command acts
    (runtime/predictor.py)."""
    return (
        boolean(
            "prediction.enabled",
            True,
            "Run the law on the odometry predicted, by the controller's model under the "
            "commands sent, to the instant its command acts (timer trigger only: lockstep has "
            "no latency)",
        ),
        double(
            "prediction.actuation_latency",
            0.0,
            "From the sample instant to when its command acts on the wheels (transport, the "
            "drive's cycle); the odometry's age is measured from its stamp",
            "s",
            0.0,
            1.0,
        ),
    )


def build_predictor(values: dict) -> StatePredictor:
    """The predictor the (validated) parameters describe, with the controller's own model."""
    return StatePredictor(
        DiffDriveModel(robot_from_parameters(values)),
        values["prediction.actuation_latency"],
        values["prediction.enabled"],
    )


def _law_problem(values: dict) -> str | None:
    try:
        build_law(values)
    except ConfigError as exc:
        return f"law not changed: {exc}"
    return None


def controller_spec() -> NodeSpec:
    params = [
        choice("controller_type", "pd_digital", tuple(LAW_TYPES), "Control law"),
        replace(SAMPLE_PERIOD, read_only=True),
        double(
            "input_timeout",
            0.5,
            "Odometry or reference older than this gives zero torque",
            "s",
            1e-3,
            60.0,
        ),
        *prediction_specs(),
        INTEGRAL_LIMIT,
        choice(
            "trigger",
            "timer",
            TRIGGERS,
            "What starts a sample: the timer, or (lockstep) each new odometry sample",
            read_only=True,
        ),
        string("metrics_file", "", "Write the tracking metrics as JSON here at shutdown"),
        double(
            "metrics_from",
            0.0,
            "Tracking metrics from this long after the first controlled sample (a scenario's "
            "metrics_from)",
            "s",
            0.0,
            1e7,
            read_only=True,
        ),
        boolean("use_sim_time", False, "Run on /clock (fast and lockstep runs)"),
        *participant_specs(),
        *realtime_specs(),
    ]
    params += [gain_spec(axis, term) for axis in AXES for term in GAIN_TERMS]
    for kind, cls in LAW_TYPES.items():
        for s in cls.settings:
            params.append(replace(s, name=f"{kind}.{s.name}"))
    return NodeSpec(
        "ct_controller",
        "Samples a computed-torque law every sample_period on ROS time: /odom and "
        "/desired_trajectory in, wheel torques on /wheel_effort_controller/commands out.",
        tuple(params) + robot_param_specs(),
        rules=(_law_problem,),
        example="ct_controller --ros-args -p controller_type:=backstepping_ct -p gains.x.p:=4",
    )
