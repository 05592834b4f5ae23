"""Declared, validated ROS parameters of the nodes."""

from __future__ import annotations

import math
from dataclasses import dataclass

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)


@dataclass(frozen=True)
class Param:
    """A declared parameter: default (its type fixes the parameter's type), unit, range."""

    name: str
    default: object
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        text = self.description
        if self.choices:
            text += f" One of: {', '.join(self.choices)}."
        d = ParameterDescriptor(description=text, read_only=self.read_only)
        if isinstance(self.default, float) and (
            self.minimum is not None or self.maximum is not None
        ):
            d.floating_point_range = [
                FloatingPointRange(
                    from_value=float(-1e300 if self.minimum is None else self.minimum),
                    to_value=float(1e300 if self.maximum is None else self.maximum),
                    step=0.0,
                )
            ]
        elif (
            isinstance(self.default, int)
            and not isinstance(self.default, bool)
            and (self.minimum is not None or self.maximum is not None)
        ):
            d.integer_range = [
                IntegerRange(
                    from_value=int(-(2**62) if self.minimum is None else self.minimum),
                    to_value=int(2**62 if self.maximum is None else self.maximum),
                    step=1,
                )
            ]
        return d

    def check(self, value) -> str | None:
        """The reason ``value`` is refused, or None. rclpy checks type and range too; this
        also refuses NaN/inf and values outside ``choices``, and says why in words."""
        if isinstance(value, float) and not math.isfinite(value):
            return f"{self.name}: must be finite, got {value}"
        if isinstance(value, int | float) and not isinstance(value, bool):
            if self.minimum is not None and value < self.minimum:
                return f"{self.name}: must be >= {self.minimum}, got {value}"
            if self.maximum is not None and value > self.maximum:
                return f"{self.name}: must be <= {self.maximum}, got {value}"
        if self.choices and value not in self.choices:
            return f"{self.name}: unknown {value!r} (expected one of: {', '.join(self.choices)})"
        return None


def declare(node, params: list[Param], extra_check=None) -> dict:
    """Declare ``params`` on ``node`` and refuse invalid sets with a reason.

    ``extra_check(name_to_value) -> reason | None`` sees a whole set request (for rules that
    involve several parameters). Returns the initial values; raises ValueError on an invalid
    value from the parameter file or command line, naming it.
    """
    by_name = {p.name: p for p in params}
    for p in params:
        node.declare_parameter(p.name, p.default, p.descriptor())
    values = {p.name: node.get_parameter(p.name).value for p in params}
    for name, value in values.items():
        reason = by_name[name].check(value)
        if reason:
            raise ValueError(reason)
    if extra_check:
        reason = extra_check(values)
        if reason:
            raise ValueError(reason)

    def on_set(changes):
        for change in changes:
            spec = by_name.get(change.name)
            if spec is None:
                continue
            reason = spec.check(change.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        if extra_check:
            reason = extra_check({c.name: c.value for c in changes})
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def robot_params(defaults) -> list[Param]:
    """The robot.* parameters (read only: a model is fixed for a node's life)."""
    units = {
        "mass": "kg",
        "inertia_z": "kg m^2",
        "wheel_radius": "m",
        "wheel_separation": "m",
        "cg_offset": "m",
        "wheel_inertia": "kg m^2 per wheel",
        "wheel_viscous_friction": "N m s/rad per wheel",
        "max_wheel_torque": "N m",
    }
    positive = {"mass", "inertia_z", "wheel_radius", "wheel_separation", "max_wheel_torque"}
    out = []
    for name, unit in units.items():
        lo = 1e-9 if name in positive else (None if name == "cg_offset" else 0.0)
        out.append(
            Param(
                f"robot.{name}",
                float(getattr(defaults, name)),
                f"Robot model: {name.replace('_', ' ')} [{unit}].",
                minimum=lo,
                read_only=True,
            )
        )
    return out
