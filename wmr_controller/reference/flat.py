"""Desired trajectories q_d(t) = [x_c, y_c, theta] of the CG, with analytic dq_d and d2q_d.

* The paper's test trajectories (Sinusoid, Quadratic, Linear) give q directly in time. They
  ignore the no-side-slip constraint A(q) dq = -sin(th) dx_c + cos(th) dy_c - d dth = 0.
* Flat trajectories respect it for a given d = cg_offset: the axle midpoint follows p = P(u(t)),
  the heading the path tangent, theta = atan2(P'_y, P'_x), and the CG reference is
      q_d = [p + d (cos theta, sin theta), theta],
  so A(q_d) dq_d = (lateral speed of p) = 0.
* SampledTrajectory interpolates reference points (quintic Hermite per axis).

make_trajectory(spec, cg_offset) builds one from a scenario mapping. Constructor errors are
ConfigErrors naming the scenario key, e.g. ``trajectory.radius: must be > 0, got -1.0``.
"""

from __future__ import annotations

import math

import numpy as np

from wmr_controller.common.numbers import number, positive, vector
from wmr_controller.reference.base import Trajectory, _times


# ---- kinematically feasible (flat) trajectories ---------------------------------------------
class FlatTrajectory(Trajectory):
    """Axle path p = P(u(t)), heading along P'(u); CG reference q_d = [p + d h, theta].

    With ' = d/du, h = (cos th, sin th), n = (-sin th, cos th):
        th'  = (x'y'' - y'x'') / |P'|^2
        th'' = (x'y''' - y'x''') / |P'|^2 - 2 (x'y'' - y'x'') (x'x'' + y'y'') / |P'|^4
        dp = P' u_dot,          d2p = P'' u_dot^2 + P' u_ddot
        dth = th' u_dot,        d2th = th'' u_dot^2 + th' u_ddot
        dq_xy = dp + d dth n,   d2q_xy = d2p + d d2th n - d dth^2 h
    The heading uses P', not dp, so it is defined at rest (u_dot = 0). Subclasses provide
    path(u) -> P, P', P'', P''' (each (n, 2)), timing(t) -> u, u_dot, u_ddot and may override
    heading(u, P') with a continuous angle.
    """

    def __init__(self, cg_offset):
        self.cg_offset = number(cg_offset, "trajectory.cg_offset")

    def heading(self, u, d1):
        return np.arctan2(d1[:, 1], d1[:, 0])

    def axle_motion(self, t):
        """(p, dp, d2p) of the axle midpoint: each (2,) for a scalar t, (n, 2) for an array."""
        t, scalar = _times(t)
        u, ud, udd = self.timing(t)
        P, d1, d2, _ = self.path(u)
        out = (P, d1 * ud[:, None], d2 * ud[:, None] ** 2 + d1 * udd[:, None])
        return tuple(a[0] for a in out) if scalar else out

    def _evaluate(self, t):
        u, ud, udd = self.timing(t)
        P, d1, d2, d3 = self.path(u)
        th = self.heading(u, d1)
        sq = d1[:, 0] ** 2 + d1[:, 1] ** 2
        cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        cross3 = d1[:, 0] * d3[:, 1] - d1[:, 1] * d3[:, 0]
        dot = (d1 * d2).sum(1)
        th1 = cross / sq
        th2 = cross3 / sq - 2.0 * cross * dot / sq**2
        dth, d2th = th1 * ud, th2 * ud * ud + th1 * udd
        h = np.stack([np.cos(th), np.sin(th)], 1)
        n = np.stack([-h[:, 1], h[:, 0]], 1)
        d, col = self.cg_offset, (lambda a: a[:, None])
        xy = P + d * h
        dxy = d1 * col(ud) + d * col(dth) * n
        d2xy = d2 * col(ud * ud) + d1 * col(udd) + d * col(d2th) * n - d * col(dth * dth) * h
        return (
            np.column_stack([xy, th]),
            np.column_stack([dxy, dth]),
            np.column_stack([d2xy, d2th]),
        )


class _ConstantRate(FlatTrajectory):
    """u = rate * t."""

    rate = 1.0

    def timing(self, t):
        return self.rate * t, np.full_like(t, self.rate), np.zeros_like(t)


class StraightLine(_ConstantRate):
    """Axle point p = start + speed t (cos heading, sin heading)."""

    def __init__(self, speed, heading=0.0, start=(0.0, 0.0), cg_offset=0.0):
        super().__init__(cg_offset)
        self.rate = positive(speed, "trajectory.speed")
        self.direction = number(heading, "trajectory.heading")
        self.start = vector(start, "trajectory.start", 2)
        self._e = np.array([math.cos(self.direction), math.sin(self.direction)])

    def path(self, u):
        zero = np.zeros((len(u), 2))
        return self.start + u[:, None] * self._e, zero + self._e, zero, zero.copy()

    def heading(self, u, d1):
        return np.full_like(u, self.direction)


class Circle(_ConstantRate):
    """Axle point on the circle (center, radius), counter-clockwise from angle -pi/2, u = arc.

    p = center + R (sin(u/R), -cos(u/R)), theta = u / R (continuous), duration = one lap.
    """

    def __init__(self, radius, speed, center=(0.0, 0.0), cg_offset=0.0):
        super().__init__(cg_offset)
        self.radius = positive(radius, "trajectory.radius")
        self.rate = positive(speed, "trajectory.speed")
        self.center = vector(center, "trajectory.center", 2)
        self.duration = 2.0 * math.pi * self.radius / self.rate

    def path(self, u):
        R = self.radius
        s, c = np.sin(u / R), np.cos(u / R)
        P = self.center + R * np.stack([s, -c], 1)
        return P, np.stack([c, s], 1), np.stack([-s, c], 1) / R, np.stack([-c, -s], 1) / R**2

    def heading(self, u, d1):
        return u / self.radius


class FigureEight(_ConstantRate):
    """Gerono lemniscate of the axle point: p = (a sin u, a/2 sin 2u), u = w t.

    |dp| = a w sqrt(cos^2 u + cos^2 2u) peaks at a w sqrt(2) (u = 0), so w = peak / (a sqrt 2).
    The heading -pi/2 + atan2(x', -y') stays in [-5pi/4, pi/4]: continuous without unwrapping.
    """

    def __init__(self, size, peak_speed, cg_offset=0.0):
        super().__init__(cg_offset)
        self.size = positive(size, "trajectory.size")
        self.peak_speed = positive(peak_speed, "trajectory.peak_speed")
        self.rate = self.peak_speed / (self.size * math.sqrt(2.0))
        self.duration = 2.0 * math.pi / self.rate

    def path(self, u):
        a, s1, c1, s2, c2 = self.size, np.sin(u), np.cos(u), np.sin(2 * u), np.cos(2 * u)
        return (
            a * np.stack([s1, 0.5 * s2], 1),
            a * np.stack([c1, c2], 1),
            a * np.stack([-s1, -2.0 * s2], 1),
            a * np.stack([-c1, -4.0 * c2], 1),
        )

    def heading(self, u, d1):
        return -0.5 * math.pi + np.arctan2(d1[:, 0], -d1[:, 1])
