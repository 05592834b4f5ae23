"""What every control law shares: gains, settings, the output, spec checks."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import per_axis


@dataclass(frozen=True)
class LawSetting:
    """A law-specific number (beyond the per-axis gains), declared by ct_controller as the
    ROS parameter ``<law name>.<key>`` and passed to ``from_spec`` under ``key``."""

    key: str
    default: float
    description: str
    minimum: float | None = None
    maximum: float | None = None


@dataclass(frozen=True)
class Gains:
    """Per-axis gains (x, y, theta): Kp [1/s^2], Kv [1/s], Ki [1/s^3]."""

    kp: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kv: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ki: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def create(cls, kp=0.0, kv=0.0, ki=0.0, where: str = "gains") -> Gains:
        return cls(
            per_axis(kp, f"{where}.kp"), per_axis(kv, f"{where}.kv"), per_axis(ki, f"{where}.ki")
        )


class ControlOutput(NamedTuple):
    tau_wheels: tuple[float, float]  # [left, right] N m, after saturation
    tau3: tuple[float, float, float]  # generalized force of eq. 4
    error: tuple[float, float, float]  # e = q_d - q
    error_rate: tuple[float, float, float]  # de = dq_d - dq
    saturated: bool


def _spec_number(spec: dict, key: str, where: str, default=None):
    value = spec.get(key, default)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{where}.{key}: expected a finite number, got {value!r}")
    return float(value)


def _check_keys(spec: dict, allowed: set, where: str) -> None:
    unknown = sorted(set(spec) - allowed - {"type"})
    if unknown:
        raise ConfigError(
            f"{where}.{unknown[0]}: unknown key (expected: {', '.join(sorted(allowed))})"
        )


def _check_finite(name: str, values) -> None:
    for axis, v in zip(AXES, values, strict=True):
        if not math.isfinite(v):
            raise ConfigError(f"{name}.{axis}: must be finite, got {v!r}")
