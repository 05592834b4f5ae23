"""Trajectories by name, from a scenario's ``trajectory`` mapping."""

from __future__ import annotations

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import number
from wmr_controller.reference.base import Trajectory
from wmr_controller.reference.excitation import Excitation
from wmr_controller.reference.flat import Circle, FigureEight, StraightLine
from wmr_controller.reference.paper import Hold, Linear, Quadratic, Sinusoid
from wmr_controller.reference.waypoint_trajectory import WaypointTrajectory

# ---- from a scenario mapping ------------------------------------------------------------------
_REQUIRED = object()


_SPECS = {  # type: (class, {key: default}, takes cg_offset)
    "sinusoid": (Sinusoid, {"c": _REQUIRED}, False),
    "quadratic": (Quadratic, {"c1": _REQUIRED, "c2": _REQUIRED, "c3": _REQUIRED}, False),
    "linear": (Linear, {"c1": _REQUIRED, "c2": _REQUIRED, "c3": _REQUIRED}, False),
    "line": (StraightLine, {"speed": _REQUIRED, "heading": 0.0, "start": (0.0, 0.0)}, True),
    "circle": (Circle, {"radius": _REQUIRED, "speed": _REQUIRED, "center": (0.0, 0.0)}, True),
    "figure_eight": (FigureEight, {"size": _REQUIRED, "peak_speed": _REQUIRED}, True),
    "waypoints": (
        WaypointTrajectory,
        {"points": _REQUIRED, "max_speed": _REQUIRED, "max_acceleration": _REQUIRED},
        True,
    ),
    "hold": (Hold, {"pose": _REQUIRED}, False),
    "excitation": (
        Excitation,
        {"size": _REQUIRED, "peak_speed": _REQUIRED, "modulation": 0.6, "modulation_period": 7.3},
        True,
    ),
}


TRAJECTORY_TYPES = tuple(_SPECS)

# key: (kind, unit, what it is, the path publisher's default). Kinds: a number, "xy" [x, y],
# "pose" [x, y, theta], "points" [[x, y], ...] (flat [x0, y0, x1, y1, ...] as a ROS parameter).
TRAJECTORY_KEYS = {
    "c": ("number", "m | rad", "sinusoid amplitude: q = [c sin t, c cos t, c sin t]", 0.5),
    "c1": ("number", "m/s^2 | m/s", "quadratic/linear coefficient of x and y", 0.1),
    "c2": ("number", "m/s", "quadratic/linear coefficient of y", 0.1),
    "c3": ("number", "rad", "quadratic/linear heading amplitude: theta = c3 sin t", 0.1),
    "speed": ("number", "m/s", "line/circle speed of the axle point", 0.3),
    "heading": ("number", "rad", "line direction", 0.0),
    "start": ("xy", "m", "line start of the axle point", [0.0, 0.0]),
    "radius": ("number", "m", "circle radius", 1.0),
    "center": ("xy", "m", "circle center", [0.0, 0.0]),
    "size": ("number", "m", "figure-eight half width a", 2.0),
    "peak_speed": ("number", "m/s", "figure-eight peak speed of the axle point", 0.5),
    "points": ("points", "m", "waypoints of the axle point", [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]),
    "max_speed": ("number", "m/s", "waypoints speed limit", 0.5),
    "max_acceleration": ("number", "m/s^2", "waypoints acceleration limit", 0.5),
    "pose": ("pose", "m, m, rad", "hold: the pose held at rest", [0.0, 0.0, 0.0]),
    "modulation": ("number", "", "excitation: speed swing eps, speed x (1 +- eps)", 0.6),
    "modulation_period": ("number", "s", "excitation: period of the speed swing", 7.3),
}


def make_trajectory(spec: dict, cg_offset: float) -> Trajectory:
    """The Trajectory of a scenario's ``trajectory`` mapping; flat ones use cg_offset."""
    if not isinstance(spec, dict):
        raise ConfigError(f"trajectory: expected a mapping, got {spec!r}")
    d = number(cg_offset, "cg_offset")
    if "type" not in spec:
        raise ConfigError(f"trajectory.type: missing (expected one of: {', '.join(_SPECS)})")
    kind = spec["type"]
    if not isinstance(kind, str) or kind not in _SPECS:
        raise ConfigError(
            f"trajectory.type: unknown {kind!r} (expected one of: {', '.join(_SPECS)})"
        )
    cls, keys, flat = _SPECS[kind]
    unknown = sorted(set(spec) - set(keys) - {"type"}, key=str)
    if unknown:
        raise ConfigError(f"trajectory.{unknown[0]}: unknown key for type {kind!r}")
    missing = [k for k, default in keys.items() if default is _REQUIRED and k not in spec]
    if missing:
        raise ConfigError(f"trajectory.{missing[0]}: missing (required for type {kind!r})")
    args = [spec.get(k, default) for k, default in keys.items()]
    return cls(*args, cg_offset=d) if flat else cls(*args)


def trajectory_keys(kind: str) -> tuple[str, ...]:
    """The parameter keys a trajectory type takes (besides ``type``)."""
    if kind not in _SPECS:
        raise ConfigError(
            f"trajectory.type: unknown {kind!r} (expected one of: {', '.join(_SPECS)})"
        )
    return tuple(_SPECS[kind][1])
