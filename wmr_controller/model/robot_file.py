"""Robot parameter files (ROS 2 parameter YAML, ``/**: ros__parameters: robot:``)."""

from __future__ import annotations

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import ParamSpec, double
from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.common.yaml_io import load_yaml
from wmr_controller.model.dynamics import ROBOT_PARAMETERS, RobotParameters

DEFAULT_ROBOT_FILE = CONFIG_DIR / "bearcat_iii.yaml"


def robot_from_parameter_file(path=DEFAULT_ROBOT_FILE, where: str = "robot") -> RobotParameters:
    """RobotParameters from a ROS 2 parameter file holding ``robot.*`` for ``/**``."""
    data = load_yaml(path, where)
    try:
        params = data["/**"]["ros__parameters"]["robot"]
    except (KeyError, TypeError):
        raise ConfigError(
            f"{where}: {path} has no '/**: ros__parameters: robot:' mapping"
        ) from None
    return RobotParameters.from_mapping(params, where)


def robot_param_specs(defaults: RobotParameters | None = None) -> tuple[ParamSpec, ...]:
    """The ``robot.*`` parameters of a node that holds a model, defaulting to the robot file's
    values; read only, since a model is fixed for a node's life."""
    defaults = defaults or robot_from_parameter_file()
    return tuple(
        double(
            f"robot.{name}",
            getattr(defaults, name),
            f"Robot model: {what}",
            unit,
            minimum=None if strict is None else (None if strict else 0.0),
            gt=0.0 if strict else None,
            read_only=True,
        )
        for name, (unit, what, strict) in ROBOT_PARAMETERS.items()
    )


def robot_from_parameters(values: dict, prefix: str = "robot.") -> RobotParameters:
    """RobotParameters from a node's (validated) ``robot.*`` parameter values."""
    return RobotParameters(**{name: values[prefix + name] for name in ROBOT_PARAMETERS})
