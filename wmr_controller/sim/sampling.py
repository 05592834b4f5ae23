"""The sample grid of a run: how often a law is evaluated, how many integration steps one
sample holds, and which durations a run of sampled control can have."""

from __future__ import annotations

import numpy as np

from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError


def evaluation_period(integration_step: float, law_period=None, control_period=None) -> float:
    """How often a loop evaluates its law: an explicit ``control_period``, else the law's own
    sample period, else every integration step (a continuous law). The one place this is
    decided (simulate, simulate_batch, the loop effects)."""
    return control_period or law_period or integration_step


def check_duration(duration: float, period: float, name: str = "duration") -> None:
    """ConfigError unless a run of ``duration`` s is a whole number of samples of ``period``,
    at least one (t = 0 and t = T: two samples, the fewest a tracking error is measured on)."""
    samples = duration / period
    if not samples >= 1.0 - 1e-9:
        raise ConfigError(
            f"{name}: {duration:g} s is shorter than one sample period ({period:g} s): "
            "a run needs at least 2 samples"
        )
    if abs(samples - round(samples)) > 1e-9 * samples:
        raise ConfigError(
            f"{name}: {duration:g} s is not a whole number of sample periods of {period:g} s"
        )


def steps_per_sample(control_period: float, integration_step: float) -> int:
    """round(control_period / integration_step), refused unless it divides exactly."""
    ratio = round(control_period / integration_step)
    if ratio < 1 or abs(ratio * integration_step - control_period) > 1e-9 * control_period:
        raise ConfigError(
            f"integration_step: {integration_step} must divide the sample period "
            f"{control_period} into whole steps"
        )
    return ratio


def sample_grid_rule(period: str, step: str = "integration_step"):
    """A NodeSpec rule: parameter ``period`` is whole steps of parameter ``step`` (the
    offline loop's rule, ``steps_per_sample``, for a node that holds both)."""

    def rule(values: dict) -> str | None:
        try:
            steps_per_sample(values[period], values[step])
        except ConfigError as exc:
            return str(exc)
        return None

    return rule


def step_times(count: int, step: float) -> np.ndarray:
    """The instants k step, k = 0..count-1, as the nodes compute them: integer nanoseconds
    over 1e9 (k * step in floating point can differ in the last bit, and a lockstep run must
    see exactly the offline reference)."""
    return (np.arange(count, dtype=np.int64) * round(step * NS)) / NS
