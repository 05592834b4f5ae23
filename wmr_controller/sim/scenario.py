"""Scenario files: robot, controller with gains, trajectory, timing and initial state.

A scenario is a YAML mapping (see config/paper/*.yaml; every key: docs/scenarios.md, from
sim/scenario_spec.py). Every error names the field: ``controller.gains.y.p: must be >= 0,
got -1.0``. A key it does not know (a typo) is one warning naming it with the nearest valid
key, or an error with ``strict: true`` (or a tool's ``--strict``). Nothing is silently clamped
or defaulted except the documented defaults.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from wmr_controller.common.errors import ConfigError, warn_config
from wmr_controller.common.params import STRICT, flatten
from wmr_controller.common.paths import CONFIG_DIR, SCENARIO_FOLDERS, find_file
from wmr_controller.common.yaml_io import load_yaml
from wmr_controller.laws.base import GAIN_TERMS, sample_period
from wmr_controller.laws.parameters import law_of_section
from wmr_controller.laws.registry import make_law
from wmr_controller.model.dynamics import ROBOT_PARAMETERS, DiffDriveModel, RobotParameters
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.base import Trajectory
from wmr_controller.reference.registry import make_trajectory
from wmr_controller.sim import loop_effects
from wmr_controller.sim.sampling import check_duration
from wmr_controller.sim.scenario_spec import (
    DURATION,
    STATE_KEYS,
    metrics_window_problem,
    scenario_spec,
)


def resolve_path(name, base: Path) -> Path:
    """A file named relative to the scenario's folder, else to the package's config/."""
    for candidate in (base / name, CONFIG_DIR / name):
        if candidate.is_file():
            return candidate
    raise ConfigError(f"file not found: {name} (looked in {base} and {CONFIG_DIR})")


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
    measurement_noise: dict | None = None  # {std, seed}: loop_effects.NOISE_KEYS
    actuation_delay: dict | None = None  # {latency, jitter, seed}: loop_effects.DELAY_KEYS

    @property
    def sample_period(self) -> float:
        """T: the law's sample period on ct_controller, in tune and sweep, and the metrics'."""
        return sample_period(self.controller)

    def with_duration(self, duration: float | None, name: str = "--duration") -> Scenario:
        """The scenario run for ``duration`` s instead (None: as it is), checked as its own."""
        if duration is None:
            return self
        duration = DURATION.named(name).check(duration)
        check_duration(duration, self.sample_period, name)
        problem = metrics_window_problem(self.metrics_from, duration)
        if problem:
            raise ConfigError(problem)
        return replace(self, duration=duration)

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


RENAMED = {term: f"gains.<axis>.{suffix}" for term, (suffix, _, _) in GAIN_TERMS.items()}


def _refuse_old_gains(controller) -> None:
    """The paper's kp/kv/ki keys were renamed to ros2_control's (and ct_controller's) gains:
    refused with the new name rather than ignored (the gains would silently be defaults)."""
    if isinstance(controller, dict):
        for term, name in RENAMED.items():
            if term in controller:
                raise ConfigError(
                    f"controller.{term}: renamed {name} (ros2_control's pid vocabulary, as on "
                    f"ct_controller): gains: {{x: {{{name[-1]}: ...}}, y: ..., theta: ...}}"
                )


def _robot(values: dict, prefix: str, given, base: Path, where: str) -> RobotParameters:
    if isinstance(given, str):
        return robot_from_parameter_file(resolve_path(given, base), where)
    return RobotParameters(**{n: values[f"{prefix}.{n}"] for n in ROBOT_PARAMETERS})


def _section(values: dict, prefix: str) -> dict:
    n = len(prefix) + 1
    return {k[n:]: v for k, v in values.items() if k.startswith(prefix + ".")}


def parse_scenario(
    data, base: Path = CONFIG_DIR, source: Path | None = None, warn=warn_config, strict=False
) -> Scenario:
    """A Scenario from a file's mapping; ConfigError naming the first bad key. Unknown keys
    are one ``warn(text)``, or an error when ``strict`` (or the file's ``strict: true``)."""
    if not isinstance(data, dict):
        raise ConfigError(f"scenario: expected a mapping, got {type(data).__name__}")
    _refuse_old_gains(data.get("controller"))
    spec = scenario_spec(data)
    flat = flatten(data)
    spec.check_unknown(flat, warn, strict or flat.get(STRICT.name) is True)
    trajectory_keys = {
        n for n in spec.by_name if n.startswith("trajectory.") and n != "trajectory.type"
    }  # checked by the trajectory's class (reference/)
    values = spec.validate(
        {k: v for k, v in flat.items() if k in spec.by_name and k not in trajectory_keys}
    )
    plant = _robot(values, "robot", data.get("robot", values.get("robot")), base, "robot")
    controller = law_of_section(
        {k: v for k, v in _section(values, "controller").items() if not k.startswith("robot")}
    )
    given = data["controller"].get("robot")
    if given is None:
        controller_robot = plant
    elif isinstance(given, dict) and "scale" in given:
        scale = _section(values, "controller.robot.scale")
        controller_robot = plant.scaled(**{k: v for k, v in scale.items() if v is not None})
    else:
        controller_robot = _robot(values, "controller.robot", given, base, "controller.robot")
    trajectory = {"type": values["trajectory.type"]}
    trajectory.update({k[len("trajectory.") :]: v for k, v in flat.items() if k in trajectory_keys})
    state = None
    if isinstance(data.get("initial_state"), dict):
        state = RobotState(**{k: values[f"initial_state.{k}"] for k in STATE_KEYS})
    noise = delay = None
    if data.get("measurement_noise") is not None:
        noise = _section(values, "measurement_noise")
    if data.get("actuation_delay") is not None:
        delay = _section(values, "actuation_delay")
    scenario = Scenario(
        name=str(values["name"] or (source.stem if source else "scenario")),
        plant=plant,
        controller_robot=controller_robot,
        controller=controller,
        trajectory_spec=trajectory,
        duration=values["duration"],
        integration_step=values["integration_step"],
        initial_state=state,
        disturbance=tuple(values["disturbance"]),
        metrics_from=values["metrics_from"],
        description=values["description"],
        source=source,
        raw=data,
        reference_cg_offset=values["reference_cg_offset"],
        measurement_noise=noise,
        actuation_delay=delay,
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


def load_scenario(path, warn=warn_config, strict: bool = False) -> Scenario:
    """The scenario a user names (``scenario_path``), parsed (``parse_scenario``)."""
    path = scenario_path(path)
    return parse_scenario(load_yaml(path, "scenario"), path.parent, path, warn, strict)
