"""Small rclpy helpers shared by the nodes: declared, validated parameters; message helpers.

Only the nodes import this module (it imports rclpy); the core never does.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from dataclasses import dataclass

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Quaternion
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


# ---- messages -------------------------------------------------------------------------------
def stamp_to_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> TimeMsg:
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return TimeMsg(sec=sec, nanosec=nanosec)


def yaw_to_quaternion(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def quaternion_to_yaw(q) -> float | None:
    """Yaw of a planar orientation, or None if the quaternion is not a unit quaternion."""
    x, y, z, w = q.x, q.y, q.z, q.w
    norm2 = x * x + y * y + z * z + w * w
    if not math.isfinite(norm2) or abs(norm2 - 1.0) > 1e-3:
        return None
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class ThrottledWarnings:
    """Counts refusals per kind and logs each (kind, cause) at most once per ``period`` wall
    seconds: a new cause of the same kind (odometry gone stale after none had come) is
    logged at once, a repeated one is only counted."""

    def __init__(self, logger, period: float = 2.0):
        self.logger = logger
        self.period = period
        self.counts: dict[str, int] = defaultdict(int)
        self._last: dict[tuple[str, str | None], float] = {}

    def warn(self, kind: str, text: str, cause: str | None = None) -> None:
        self.counts[kind] += 1
        now = time.monotonic()
        key = (kind, cause)
        if now - self._last.get(key, -math.inf) >= self.period:
            self._last[key] = now
            self.logger.warning(f"{text} [{kind}: {self.counts[kind]} so far]")
