"""How plans become references: ``PlanSettings`` (the ``plan.*`` parameters but the Limits).

SI units, angles in rad; docs/navigation.md says what each does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import positive
from wmr_controller.reference.plan_direction import IDENTITY_CHOICES
from wmr_controller.reference.plan_timing import Limits

REST_SPEED = 1e-6  # m/s, rad/s: below this the reference is at rest
CUSP_CHOICES = ("stop", "refuse")


@dataclass(frozen=True)
class PlanSettings:
    """How plans become references; SI units, angles in rad (docs/navigation.md)."""

    limits: Limits = field(default_factory=Limits)
    corridor: float = 0.04  # m: the driven path stays this close to the plan's polyline
    min_spacing: float = 1e-3  # m: poses closer than this to the previous one are dropped
    pivot_angle: float = 2.0  # rad: sharper corners are in-place turns, not fillets
    goal_yaw_tolerance: float = 0.05  # rad: goal yaw farther than this: turn in place
    cusps: str = "stop"  # "stop": stop and reverse at a cusp; "refuse": refuse such plans
    same_tolerance: float = 1e-3  # m and rad: a plan this close to the current one is kept
    max_join_distance: float = 1.0  # m: a plan farther from the join point is refused
    rejoin_distance: float = 0.25  # m: robot this far from the reference: join from robot
    blend_time: float = 2.0  # s: blends from another reference; the shortest speed_limit ramp
    blend_min_speed: float = 0.05  # m/s: slower than this during a blend: brake instead
    blend_max_heading: float = 0.5  # rad: larger heading change at a join: brake, turn
    torque_fraction: float = 0.5  # of max_wheel_torque the reference may demand
    max_defer: float = 1.0  # s: a plan that cannot be blended in yet is retried this long
    max_poses: int = 1_000_000
    identity_yaws: str = "auto"  # identity orientations but the last: plan_direction
    goal_yaw: bool = True  # the last pose's orientation is the goal yaw (false: none)

    def __post_init__(self):
        if not isinstance(self.limits, Limits):
            raise ConfigError("plan.limits: expected a Limits")
        if self.identity_yaws not in IDENTITY_CHOICES:
            raise ConfigError(
                f"plan.identity_yaws: expected one of {IDENTITY_CHOICES}, "
                f"got {self.identity_yaws!r}"
            )
        if not isinstance(self.goal_yaw, bool):
            raise ConfigError(f"plan.goal_yaw: expected true or false, got {self.goal_yaw!r}")
        if self.cusps not in CUSP_CHOICES:
            raise ConfigError(f"plan.cusps: expected one of {CUSP_CHOICES}, got {self.cusps!r}")
        for f in fields(self):
            if f.type == "float":  # every number of the settings is > 0
                positive(getattr(self, f.name), f"plan.{f.name}")
        if not 0.0 < self.pivot_angle <= math.pi:
            raise ConfigError(f"plan.pivot_angle: must be in (0, pi], got {self.pivot_angle!r}")
        if self.torque_fraction > 1.0:
            raise ConfigError(f"plan.torque_fraction: must be <= 1, got {self.torque_fraction!r}")
        if not isinstance(self.max_poses, int) or self.max_poses < 1:
            raise ConfigError(f"plan.max_poses: must be an integer >= 1, got {self.max_poses!r}")
