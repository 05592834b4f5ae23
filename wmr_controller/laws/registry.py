"""Control laws by name (the ``controller.type`` of a scenario, ct_controller's
``controller_type``)."""

from __future__ import annotations

from wmr_controller.common.errors import ConfigError
from wmr_controller.laws import adaptive, nonholonomic, paper
from wmr_controller.model.dynamics import DiffDriveModel

LAW_TYPES = {
    "pd_ct": paper.PdComputedTorque,
    "pid_ct": paper.PidComputedTorque,
    "pd_digital": paper.PdDigitalComputedTorque,
    "point_ct": nonholonomic.PointComputedTorque,
    "backstepping_ct": nonholonomic.BacksteppingComputedTorque,
    "adaptive_ct": adaptive.AdaptiveComputedTorque,
}


def make_law(spec: dict, model: DiffDriveModel, where: str = "controller"):
    """A control law from ``{type, kp, kv, ki, sample_period, ...}``."""
    if not isinstance(spec, dict):
        raise ConfigError(f"{where}: expected a mapping, got {spec!r}")
    kind = spec.get("type")
    if kind not in LAW_TYPES:
        raise ConfigError(
            f"{where}.type: unknown {kind!r} (expected one of: {', '.join(LAW_TYPES)})"
        )
    cls = LAW_TYPES[kind]
    return cls.from_spec(spec, model, where)
