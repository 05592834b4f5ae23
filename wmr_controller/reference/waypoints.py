"""The timing behind WaypointTrajectory: rest to rest along the spline's u (spline.py).

u(t) accelerates from rest to a cruise rate u_dot = V over t_r, cruises, and brakes to
rest at u = L:

    u_dot = V s(t / t_r),  s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5   (quintic smoothstep)

so u_dot, u_ddot and u_dddot are continuous (u is C^3) and all vanish at both ends.
fit_timing() picks V and t_r from the path's max |P'| and |P''|, then stretches time by the
factor lambda that brings the sampled axle speed |P'| u_dot and acceleration
|P'' u_dot^2 + P' u_ddot| under SAFETY * the limits (time stretching divides speeds by lambda and
accelerations by lambda^2), and re-checks on the midpoints of that sample, stretching again
until the true limits hold there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmr_controller.common.errors import ConfigError

SAFETY = 0.99  # design to 99 % of the limits on the sample, so they hold between samples


SAMPLES_PER_SEGMENT = 32


MIN_TANGENT = 0.05  # min |P'| (chord-length units): below this the path (nearly) has a cusp


@dataclass(frozen=True)
class RampCruiseTiming:
    """u(t) on [0, length]: smoothstep ramp of u_dot to `cruise` over t_ramp, cruise, ramp down.

    Needs cruise * t_ramp <= length (the two ramps cover cruise * t_ramp / 2 each).
    Before 0 it stays at u = 0, after `duration` at u = length, at rest.
    """

    length: float
    cruise: float
    t_ramp: float

    @property
    def duration(self) -> float:
        return 2.0 * self.t_ramp + (self.length - self.cruise * self.t_ramp) / self.cruise

    def stretched(self, factor: float) -> RampCruiseTiming:
        """u(t / factor): speeds / factor, accelerations / factor^2, same path."""
        return RampCruiseTiming(self.length, self.cruise / factor, self.t_ramp * factor)

    def __call__(self, t):
        """u, u_dot, u_ddot at t (n,)."""
        V, tr, T = self.cruise, self.t_ramp, self.duration
        t = np.clip(t, 0.0, T)
        up = np.clip(t / tr, 0.0, 1.0)  # tau of the ramp up
        dn = np.clip((T - t) / tr, 0.0, 1.0)  # tau of the ramp down (time to go)
        u = np.where(t < tr, V * tr * _smooth_integral(up), 0.5 * V * tr + V * (t - tr))
        u = np.where(t > T - tr, self.length - V * tr * _smooth_integral(dn), u)
        ud = V * np.where(t > T - tr, _smooth(dn), _smooth(up))
        udd = V / tr * np.where(t > T - tr, -_smooth_rate(dn), _smooth_rate(up))
        return u, ud, udd


def _smooth(x):
    return x**3 * (10.0 - 15.0 * x + 6.0 * x * x)


def _smooth_rate(x):
    return 30.0 * x * x * (1.0 - x) ** 2


def _smooth_integral(x):
    return x**4 * (2.5 - 3.0 * x + x * x)


SMOOTH_PEAK_RATE = 1.875  # max of _smooth_rate, at x = 1/2


def axle_limits_sample(spline, timing, t):
    """Max axle speed |P'| u_dot and acceleration |P'' u_dot^2 + P' u_ddot| over times t."""
    u, ud, udd = timing(t)
    _, d1, d2, _ = spline(u)
    speed = np.linalg.norm(d1, axis=1) * ud
    accel = np.linalg.norm(d2 * ud[:, None] ** 2 + d1 * udd[:, None], axis=1)
    return float(speed.max()), float(accel.max())


def fit_timing(spline, max_speed, max_acceleration, max_tangent, max_curvature):
    """The RampCruiseTiming of `spline` meeting the limits (see the module doc).

    max_tangent, max_curvature: max |P'| and |P''| of the spline (from a dense sample).
    """
    V = SAFETY * max_speed / max_tangent
    if max_curvature > 0.0:  # at cruise the acceleration is P'' V^2
        V = min(V, math.sqrt(SAFETY * max_acceleration / max_curvature))
    t_ramp = SMOOTH_PEAK_RATE * max_tangent * V / (SAFETY * max_acceleration)
    if V * t_ramp > spline.length:  # too short to reach V: shrink both, no cruise
        k = math.sqrt(spline.length / (V * t_ramp))
        V, t_ramp = V * k, t_ramp * k
    timing = RampCruiseTiming(spline.length, V, t_ramp)
    # Sample: the geometric grid (at its times) and a uniform grid in t (the ramps).
    u_grid = spline.dense_parameters()
    t_fine = np.linspace(0.0, timing.duration, 1024)
    t = np.union1d(t_fine, np.interp(u_grid, timing(t_fine)[0], t_fine))
    speed, accel = axle_limits_sample(spline, timing, t)
    factor = max(1.0, speed / (SAFETY * max_speed), math.sqrt(accel / (SAFETY * max_acceleration)))
    timing = timing.stretched(factor)
    t_check = 0.5 * (t[1:] + t[:-1]) * factor  # midpoints, in the stretched time
    for _ in range(20):
        speed, accel = axle_limits_sample(spline, timing, t_check)
        excess = max(speed / max_speed, math.sqrt(accel / max_acceleration))
        if excess <= 1.0:
            return timing
        timing = timing.stretched(excess * 1.001)
        t_check = t_check * excess * 1.001
    raise ConfigError("trajectory.points: could not fit the speed/acceleration limits")


def heading_reference(spline, u_grid):
    """Unwrapped tangent angle on u_grid; ConfigError if the path (nearly) stops: a cusp."""
    _, d1, _, _ = spline(u_grid)
    tangent = np.linalg.norm(d1, axis=1)
    worst = int(np.argmin(tangent))
    theta = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
    if tangent[worst] < MIN_TANGENT or np.abs(np.diff(theta)).max(initial=0.0) > 0.5 * math.pi:
        near = int(np.argmin(np.abs(spline.knots - u_grid[worst])))
        raise ConfigError(
            f"trajectory.points: the smooth path through the points (nearly) reverses near point "
            f"{near}; its tangent heading is undefined there (add points to round the turn)"
        )
    return theta
