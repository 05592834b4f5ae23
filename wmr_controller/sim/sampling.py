"""The sample grid of a run: how many integration steps one control sample holds."""

from __future__ import annotations

from wmr_controller.common.errors import ConfigError


def steps_per_sample(control_period: float, integration_step: float) -> int:
    """round(control_period / integration_step), refused unless it divides exactly."""
    ratio = round(control_period / integration_step)
    if ratio < 1 or abs(ratio * integration_step - control_period) > 1e-9 * control_period:
        raise ConfigError(
            f"integration_step: {integration_step} must divide the sample period "
            f"{control_period} into whole steps"
        )
    return ratio
