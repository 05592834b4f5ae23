"""The sample grid of a run: how many integration steps one control sample holds."""

from __future__ import annotations

import numpy as np

from wmr_controller.common.constants import NS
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


def step_times(count: int, step: float) -> np.ndarray:
    """The instants k step, k = 0..count-1, as the nodes compute them: integer nanoseconds
    over 1e9 (k * step in floating point can differ in the last bit, and a lockstep run must
    see exactly the offline reference)."""
    return (np.arange(count, dtype=np.int64) * round(step * NS)) / NS
