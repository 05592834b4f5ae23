"""``ct_controller``'s parameters, and the one translation between them and a law's mapping.

A scenario's ``controller`` mapping (``type, kp, kv, ki, sample_period, integral_limit``, the
law's own settings) and the node's flat parameters (``controller_type``, ``gains.<axis>.<p|d|i>``,
``integral_limit`` with 0 for none, ``<law>.<key>``) say the same thing; ``law_mapping`` and
``parameters_of_law`` convert one into the other, and the law's own specs check both.
"""

from __future__ import annotations

from dataclasses import replace

from wmr_controller.common.constants import AXES, DEFAULT_SAMPLE_PERIOD
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import per_axis
from wmr_controller.common.params import NodeSpec, boolean, choice, double, string
from wmr_controller.laws.base import GAIN_LIMIT, GAIN_TERMS, SAMPLE_PERIOD
from wmr_controller.laws.registry import LAW_TYPES, make_law
from wmr_controller.runtime.lockstep import participant_specs
from wmr_sim.model import DiffDriveModel
from wmr_sim.robot_file import robot_from_parameters, robot_param_specs

TRIGGERS = ("timer", "odom")
GAIN_DEFAULTS = {"kp": 2.0, "kv": 1.0, "ki": 0.0}


def law_parameter_names() -> set[str]:
    """Parameters whose change rebuilds the law (at the next sample)."""
    names = {"controller_type", "integral_limit"}
    names |= {f"gains.{a}.{suffix}" for a in AXES for suffix, _, _ in GAIN_TERMS.values()}
    return names | {f"{kind}.{s.name}" for kind, cls in LAW_TYPES.items() for s in cls.settings}


def law_mapping(values: dict) -> dict:
    """The ``make_law`` mapping of the law the parameters select (sample_period included)."""
    kind = values["controller_type"]
    cls = LAW_TYPES[kind]
    spec = {"type": kind, "sample_period": values["sample_period"]}
    for term in cls.gain_terms:
        suffix = GAIN_TERMS[term][0]
        spec[term] = [values[f"gains.{axis}.{suffix}"] for axis in AXES]
    if cls.takes_integral_limit and values["integral_limit"] > 0.0:
        spec["integral_limit"] = values["integral_limit"]
    for setting in cls.settings:
        spec[setting.name] = values[f"{kind}.{setting.name}"]
    return spec


def parameters_of_law(spec: dict, where: str = "controller") -> dict:
    """The node parameters that select the law of a (scenario) mapping: its inverse. The
    mapping is checked by the law itself first, so a bad one is refused with its field."""
    kind = spec.get("type")
    if kind not in LAW_TYPES:
        raise ConfigError(
            f"{where}.type: unknown {kind!r} (expected one of: {', '.join(LAW_TYPES)})"
        )
    cls = LAW_TYPES[kind]
    args = cls.arguments(spec, where)
    out = {
        "controller_type": kind,
        "sample_period": args["sample_period"]
        or spec.get("sample_period")
        or DEFAULT_SAMPLE_PERIOD,
    }
    for term, (suffix, _, _) in GAIN_TERMS.items():
        values = per_axis(spec.get(term, 0.0), f"{where}.{term}", 0.0, GAIN_LIMIT)
        out.update({f"gains.{a}.{suffix}": v for a, v in zip(AXES, values, strict=True)})
    if cls.takes_integral_limit and args.get("integral_limit") is not None:
        out["integral_limit"] = args["integral_limit"]
    for setting in cls.settings:
        if setting.name in spec:
            out[f"{kind}.{setting.name}"] = args[setting.name]
    return out


def build_law(values: dict):
    """The law the (validated) parameters describe, with the controller's own model."""
    model = DiffDriveModel(robot_from_parameters(values))
    return make_law(law_mapping(values), model)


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
        double(
            "integral_limit",
            0.0,
            "Bound on each axis' error integral, 0 for none",
            "m s | rad s",
            0.0,
            1e6,
        ),
        choice(
            "trigger",
            "timer",
            TRIGGERS,
            "What starts a sample: the timer, or (lockstep) each new odometry sample",
            read_only=True,
        ),
        string("metrics_file", "", "Write the tracking metrics as JSON here at shutdown"),
        boolean("use_sim_time", False, "Run on /clock (fast and lockstep runs)"),
        *participant_specs(),
    ]
    for axis in AXES:
        for term, (suffix, unit, what) in GAIN_TERMS.items():
            params.append(
                double(
                    f"gains.{axis}.{suffix}",
                    GAIN_DEFAULTS[term],
                    f"{what} ({term}) of axis {axis}",
                    unit,
                    0.0,
                    GAIN_LIMIT,
                )
            )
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
