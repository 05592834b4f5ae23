"""Rest-to-rest trajectories through waypoints of the axle point."""

from __future__ import annotations

import math

import numpy as np

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import is_sequence, positive, vector
from wmr_controller.reference.flat import FlatTrajectory
from wmr_controller.reference.spline import QuinticSpline
from wmr_controller.reference.waypoints import fit_timing, heading_reference


class WaypointTrajectory(FlatTrajectory):
    """Rest-to-rest through >= 2 (x, y) waypoints of the axle point, within the limits.

    Path: the C^4 quintic spline through the points, chord-length parameterized, zero curvature
    at both ends; timing: smoothstep ramps and a cruise, stretched until the axle speed
    |dp| <= max_speed and the full acceleration |d2p| <= max_acceleration on a dense sample
    (see wmr_controller.waypoints). It passes exactly through the waypoints (not at given times)
    and holds the final pose at rest beyond `duration`. The heading is unwrapped continuously
    (the same for scalar and array t). Errors name the scenario keys (trajectory.points, ...).
    """

    def __init__(self, waypoints, max_speed, max_acceleration, cg_offset=0.0):
        super().__init__(cg_offset)
        if not is_sequence(waypoints):
            raise ConfigError(f"trajectory.points: expected a list of [x, y], got {waypoints!r}")
        if len(waypoints) < 2:
            raise ConfigError(f"trajectory.points: need at least 2 points, got {len(waypoints)}")
        pts = np.array([vector(p, f"trajectory.points[{i}]", 2) for i, p in enumerate(waypoints)])
        same = np.flatnonzero(np.all(pts[1:] == pts[:-1], axis=1))
        if same.size:
            raise ConfigError(f"trajectory.points[{same[0] + 1}]: same as the previous point")
        self.max_speed = positive(max_speed, "trajectory.max_speed")
        self.max_acceleration = positive(max_acceleration, "trajectory.max_acceleration")
        self.waypoints = pts
        self.spline = QuinticSpline(pts)
        self._u_grid = self.spline.dense_parameters()
        self._theta_grid = heading_reference(self.spline, self._u_grid)
        _, d1, d2, _ = self.spline(self._u_grid)
        max_tangent = np.linalg.norm(d1, axis=1).max()
        max_curvature = np.linalg.norm(d2, axis=1).max()
        self._timing = fit_timing(
            self.spline, self.max_speed, self.max_acceleration, max_tangent, max_curvature
        )
        self.duration = self._timing.duration

    def path(self, u):
        return self.spline(u)

    def timing(self, t):
        return self._timing(t)

    def heading(self, u, d1):
        raw = np.arctan2(d1[:, 1], d1[:, 0])
        ref = np.interp(u, self._u_grid, self._theta_grid)
        return raw + 2.0 * math.pi * np.round((ref - raw) / (2.0 * math.pi))
