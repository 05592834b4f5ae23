"""Feasibility of a reference q_d = [x_c, y_c, theta] of the CG, and the nearest feasible one.

A reference is feasible for a robot whose CG lies d = cg_offset ahead of the axle when the
axle midpoint it implies does not slide sideways (the constraint of model/dynamics.py):

    A(q_d) dq_d = -sin(th_d) dx_d + cos(th_d) dy_d - d dth_d = 0                    # (FR1)

The paper's test trajectories (sinusoid, quadratic, linear) violate it. Their nearest feasible
counterpart here keeps the CG position path (x_d, y_d)(t) and replaces the heading by the one
for which (FR1) holds, i.e. the heading the robot itself would take if its CG moved along that
path - the axle point is towed behind the CG like a trailer behind its hitch:

    dth = (-sin th dx_d + cos th dy_d) / d = |dc| sin(psi - th) / d                 # (FR2)
    d2th = (-sin th d2x_d + cos th d2y_d - dth (cos th dx_d + sin th dy_d)) / d      # (FR3)

with psi = atan2(dy_d, dx_d) the CG path tangent. Driving forwards (d > 0) the heading
relaxes to the path direction at the rate |dc| / d, and then the axle velocity dc - d dth n
points along the heading: theta is the direction of the axle-point velocity. (FR2) is
integrated from the previous sample with RK4 sub-steps (each <= 0.5 / rate), the CG velocity
over the interval the cubic Hermite of dq_d, d2q_d at both samples (first order from this
sample alone on the first step); dth and d2th are then (FR2), (FR3) at the new heading, so
every projected sample satisfies (FR1) to rounding. At rest (|dc| = 0) (FR2) holds the
heading by itself.

With the CG on the axle (d < AXLE_OFFSET) the heading is the path tangent itself,

    th = psi,  dth = (dx_d d2y_d - dy_d d2x_d) / |dc|^2                              # (FR4)

held (dth = 0) while |dc| < hold_speed, where psi is noise; d2th (it needs the jerk) is the
backward difference of dth over the sample period.

For d > 0 the first heading is the reference's own th_d (the projection starts where the
reference does); ``sync`` keeps it there while the reference is feasible, so a later switch
to the projection is continuous. d < 0 (CG behind the axle) is refused: (FR2) is then unstable
forwards and the "nearest" feasible heading would turn the robot round.
"""

from __future__ import annotations

import math

import numpy as np

from wmr_controller.common.errors import ConfigError

AXLE_OFFSET = 1e-4  # m: a CG closer to the axle than this is treated as on it (FR4)
MAX_SUBSTEPS = 200


def lateral_axle_speed(q_d, dq_d, cg_offset: float) -> float:
    """A(q_d) dq_d [m/s]: the sideways speed of the axle point the reference demands (FR1)."""
    th = q_d[2]
    return -math.sin(th) * dq_d[0] + math.cos(th) * dq_d[1] - cg_offset * dq_d[2]


def is_feasible(q_d, dq_d, cg_offset: float, tol: float = 1e-3) -> bool:
    """True when |A(q_d) dq_d| <= tol [m/s]."""
    return abs(lateral_axle_speed(q_d, dq_d, cg_offset)) <= tol


class NearestFeasibleReference:
    """Projects reference samples, one call per control sample, onto feasible ones."""

    def __init__(self, cg_offset: float, hold_speed: float = 1e-3):
        if not (math.isfinite(cg_offset) and cg_offset >= 0.0):
            raise ConfigError(
                f"cg_offset: the feasible-reference projection needs the CG on or ahead of "
                f"the axle (>= 0), got {cg_offset!r}"
            )
        if not (math.isfinite(hold_speed) and hold_speed >= 0.0):
            raise ConfigError(f"hold_speed: must be >= 0, got {hold_speed!r}")
        self.cg_offset = float(cg_offset)
        self.hold_speed = float(hold_speed)
        self.reset()

    def reset(self) -> None:
        self.theta = None  # projected heading, continuous (not wrapped)
        self.rate = 0.0  # its rate at the previous sample (FR4's backward difference)
        self.previous = None  # (dx_d, dy_d, d2x_d, d2y_d) at the previous sample

    def sync(self, q_d, dq_d, d2q_d) -> None:
        """Follow a feasible reference's own heading (no projection needed)."""
        self.theta, self.rate = float(q_d[2]), float(dq_d[2])
        self.previous = (dq_d[0], dq_d[1], d2q_d[0], d2q_d[1])

    def __call__(self, q_d, dq_d, d2q_d, dt: float):
        """(q, dq, d2q) of the nearest feasible reference at this sample; dt [s] since the
        previous call (0 on the first)."""
        if self.theta is None:
            self.theta, self.rate = float(q_d[2]), float(dq_d[2])
            dt = 0.0
        vx, vy, ax, ay = dq_d[0], dq_d[1], d2q_d[0], d2q_d[1]
        previous, self.previous = self.previous, (vx, vy, ax, ay)
        speed = math.hypot(vx, vy)
        d = self.cg_offset
        if d < AXLE_OFFSET:
            if speed > self.hold_speed:  # (FR4)
                psi = math.atan2(vy, vx)
                self.theta += _wrap(psi - self.theta)
                rate = (vx * ay - vy * ax) / (speed * speed)
            else:
                rate = 0.0
            accel = (rate - self.rate) / dt if dt > 0.0 else 0.0
        else:
            if dt > 0.0:
                self.theta = self._integrate(self.theta, previous, self.previous, dt)
            c, s = math.cos(self.theta), math.sin(self.theta)
            rate = (-s * vx + c * vy) / d  # (FR2)
            accel = (-s * ax + c * ay - rate * (c * vx + s * vy)) / d  # (FR3)
        self.rate = rate
        return (q_d[0], q_d[1], self.theta), (vx, vy, rate), (ax, ay, accel)

    def _integrate(self, theta, start, end, dt):
        """(FR2) over [t - dt, t]: RK4 sub-steps, the CG velocity the Hermite cubic between
        start and end = (dx, dy, d2x, d2y) (end's first-order expansion if start is None)."""
        d = self.cg_offset
        vx1, vy1, ax1, ay1 = end
        if start is None:
            start = (vx1 - dt * ax1, vy1 - dt * ay1, ax1, ay1)
        vx0, vy0, ax0, ay0 = start
        speed = max(math.hypot(vx0, vy0), math.hypot(vx1, vy1))
        speed += 0.25 * dt * max(math.hypot(ax0, ay0), math.hypot(ax1, ay1))  # Hermite bulge
        rate = speed / d  # bounds |d(dth)/dth| of (FR2)
        n = min(MAX_SUBSTEPS, max(1, math.ceil(2.0 * rate * dt)))
        h = dt / n
        for i in range(n):
            theta = heading_substep(theta, i * h, h, dt, start, end, d)
        return theta


def heading_substep(theta, tau, h, dt, start, end, d, sin=math.sin, cos=math.cos):
    """One RK4 step h of (FR2) from tau into an interval dt whose CG velocity is the Hermite
    cubic of start, end = (dx, dy, d2x, d2y): floats, or numpy arrays with numpy's sin, cos
    (laws/nonholonomic_batch.py projects N robots' references with it)."""
    vx0, vy0, ax0, ay0 = start
    vx1, vy1, ax1, ay1 = end

    def f(th, tau):  # (FR2) at time tau after the start of the interval
        s = tau / dt
        h00, h10, h01, h11 = (
            2 * s**3 - 3 * s * s + 1,
            s**3 - 2 * s * s + s,
            3 * s * s - 2 * s**3,
            s**3 - s * s,
        )
        ux = h00 * vx0 + h10 * dt * ax0 + h01 * vx1 + h11 * dt * ax1
        uy = h00 * vy0 + h10 * dt * ay0 + h01 * vy1 + h11 * dt * ay1
        return (-sin(th) * ux + cos(th) * uy) / d

    k1 = f(theta, tau)
    k2 = f(theta + 0.5 * h * k1, tau + 0.5 * h)
    k3 = f(theta + 0.5 * h * k2, tau + 0.5 * h)
    k4 = f(theta + h * k3, tau + h)
    return theta + h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def project_samples(q_d, dq_d, d2q_d, t, cg_offset: float, hold_speed: float = 1e-3):
    """Project a whole sampled reference (arrays (n, 3) at times t (n,)), for plots and tests:
    the same sequence a law sees when it runs at those instants."""
    proj = NearestFeasibleReference(cg_offset, hold_speed)
    out = [proj(q_d[k], dq_d[k], d2q_d[k], t[k] - t[k - 1] if k else 0.0) for k in range(len(t))]
    return tuple(np.array([o[i] for o in out], dtype=float) for i in range(3))
