"""Scenario files: robot, controller with gains, trajectory, timing and initial state.

A scenario is a YAML mapping (see config/paper/*.yaml). Every error names the field:
``controller.kp.y: must be >= 0.0, got -1.0``. Nothing is silently clamped or defaulted
except the documented defaults below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import per_axis
from wmr_controller.common.paths import CONFIG_DIR, SCENARIO_FOLDERS, find_file
from wmr_controller.common.yaml_io import load_yaml
from wmr_controller.laws.registry import make_law
from wmr_controller.model.dynamics import DiffDriveModel, RobotParameters
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.base import Trajectory
from wmr_controller.reference.registry import make_trajectory
from wmr_controller.sim import loop_effects

SCENARIO_KEYS = {
    "name",
    "description",
    "robot",
    "controller",
    "trajectory",
    "duration",
    "integration_step",
    "initial_state",
    "disturbance",
    "metrics_from",
    "notes",
    "reference_cg_offset",  # sweep's worst cases: the reference of the nominal plant
    "measurement_noise",  # and the loop effects of sim/loop_effects.py
    "actuation_delay",
}


def resolve_path(name, base: Path) -> Path:
    """A file named relative to the scenario's folder, else to the package's config/."""
    for candidate in (base / name, CONFIG_DIR / name):
        if candidate.is_file():
            return candidate
    raise ConfigError(f"file not found: {name} (looked in {base} and {CONFIG_DIR})")


def load_robot(value, base: Path, where: str) -> RobotParameters:
    if isinstance(value, str):
        return robot_from_parameter_file(resolve_path(value, base), where)
    if isinstance(value, dict):
        return RobotParameters.from_mapping(value, where)
    raise ConfigError(f"{where}: expected a file name or a mapping, got {value!r}")


def number(data: dict, key: str, where: str, default=None, minimum=None, exclusive=False):
    name = f"{where}.{key}" if where else key
    value = data.get(key, default)
    if value is None:
        raise ConfigError(f"{name}: missing")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{name}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{name}: must be finite, got {value!r}")
    if minimum is not None and (value <= minimum if exclusive else value < minimum):
        op = ">" if exclusive else ">="
        raise ConfigError(f"{name}: must be {op} {minimum}, got {value!r}")
    return float(value)


@dataclass
class Scenario:
    name: str
    plant: RobotParameters
    controller_robot: RobotParameters
    controller: dict
    trajectory_spec: dict
    duration: float
    integration_step: float
    initial_state: RobotState | None  # None: start on the reference
    disturbance: tuple[float, float, float] = (0.0, 0.0, 0.0)
    metrics_from: float = 0.0
    description: str = ""
    source: Path | None = None
    raw: dict = field(default_factory=dict)
    reference_cg_offset: float | None = None  # m; None: the plant's cg_offset
    measurement_noise: dict | None = None  # loop_effects.parse_noise
    actuation_delay: dict | None = None  # loop_effects.parse_delay

    def trajectory(self) -> Trajectory:
        d = self.plant.cg_offset if self.reference_cg_offset is None else self.reference_cg_offset
        return make_trajectory(self.trajectory_spec, d)

    def law(self):
        return make_law(self.controller, DiffDriveModel(self.controller_robot))

    def start_state(self, trajectory: Trajectory) -> RobotState:
        if self.initial_state is not None:
            return self.initial_state
        q, dq, _ = trajectory.evaluate(0.0)
        model = DiffDriveModel(self.plant)
        v, omega = model.twist_from_velocity(q[2], dq)
        return RobotState(float(q[0]), float(q[1]), float(q[2]), v, omega)


def parse_initial_state(value, where="initial_state") -> RobotState | None:
    if value is None or value == "reference":
        return None
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected 'reference' or a mapping of x, y, theta, v, omega")
    unknown = sorted(set(value) - {"x", "y", "theta", "v", "omega"})
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]}: unknown key")
    return RobotState(
        **{k: number(value, k, where, default=0.0) for k in ("x", "y", "theta", "v", "omega")}
    )


def parse_scenario(data, base: Path = CONFIG_DIR, source: Path | None = None) -> Scenario:
    if not isinstance(data, dict):
        raise ConfigError(f"scenario: expected a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - SCENARIO_KEYS)
    if unknown:
        raise ConfigError(
            f"{unknown[0]}: unknown scenario key (expected: {', '.join(sorted(SCENARIO_KEYS))})"
        )
    for key in ("controller", "trajectory", "duration"):
        if key not in data:
            raise ConfigError(f"{key}: missing")
    plant = load_robot(data.get("robot", "bearcat_iii.yaml"), base, "robot")
    controller = data["controller"]
    if not isinstance(controller, dict):
        raise ConfigError(f"controller: expected a mapping, got {controller!r}")
    controller = dict(controller)
    ctrl_robot = controller.pop("robot", None)
    if ctrl_robot is None:
        controller_robot = plant
    elif isinstance(ctrl_robot, dict) and "scale" in ctrl_robot:
        scale = ctrl_robot["scale"]
        if not isinstance(scale, dict):
            raise ConfigError("controller.robot.scale: expected a mapping name: factor")
        for key in scale:
            if key not in RobotParameters.__dataclass_fields__:
                raise ConfigError(f"controller.robot.scale.{key}: unknown robot parameter")
            number(scale, key, "controller.robot.scale", minimum=0.0, exclusive=True)
        controller_robot = plant.scaled(**scale)
    else:
        controller_robot = load_robot(ctrl_robot, base, "controller.robot")
    dist = data.get("disturbance", [0.0, 0.0, 0.0])
    disturbance = per_axis(dist, "disturbance", minimum=-math.inf)
    scenario = Scenario(
        name=str(data.get("name", source.stem if source else "scenario")),
        plant=plant,
        controller_robot=controller_robot,
        controller=controller,
        trajectory_spec=data["trajectory"],
        duration=number(data, "duration", "", minimum=0.0, exclusive=True),
        integration_step=number(
            data, "integration_step", "", default=0.001, minimum=0.0, exclusive=True
        ),
        initial_state=parse_initial_state(data.get("initial_state")),
        disturbance=disturbance,
        metrics_from=number(data, "metrics_from", "", default=0.0, minimum=0.0),
        description=str(data.get("description", "")),
        source=source,
        raw=data,
        reference_cg_offset=None
        if data.get("reference_cg_offset") is None
        else number(data, "reference_cg_offset", "", minimum=-math.inf),
        measurement_noise=loop_effects.parse_noise(data.get("measurement_noise")),
        actuation_delay=loop_effects.parse_delay(data.get("actuation_delay")),
    )
    # Build once now so a bad controller or trajectory fails at load, naming the field.
    loop_effects.wrap_law(scenario.law(), scenario, scenario.duration)
    scenario.trajectory()
    return scenario


def scenario_path(name) -> Path:
    """The scenario file a user means: a path, a name under config/ (``paper/pd_digital_case1``)
    or a bare name in config/paper/ or config/controllers/ (``pd_digital_case1``); the
    ``.yaml`` may be left out."""
    return find_file(name, "scenario", SCENARIO_FOLDERS)


def load_scenario(path) -> Scenario:
    path = scenario_path(path)
    return parse_scenario(load_yaml(path, "scenario"), path.parent, path)
