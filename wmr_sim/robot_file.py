"""Robot parameter files (ROS 2 parameter YAML, ``/**: ros__parameters: robot:``)."""

from __future__ import annotations

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.common.yaml_io import load_yaml
from wmr_sim.model import RobotParameters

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
