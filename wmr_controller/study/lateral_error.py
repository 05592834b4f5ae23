"""Why the paper's y error does not go away: a first-order model of the lateral error.

The robot cannot move sideways: the axle midpoint's lateral speed is zero (A(q) dq = 0). A
paper-style reference q_d(t) ignores that; along it the axle would have to move sideways at

    r(t) = -sin(th_d) dx_d + cos(th_d) dy_d - d dth_d        (Trajectory.feasibility_residual)

With the heading near th_d ~ 0, the only lateral motions the CG has are the rotation about the
axle, d dth, and the forward speed tilted by the heading, v th. The computed-torque law with the
same gains on y and theta drives the yaw-row combination E = m d e_y + I' e_th to zero (the
second row of S^T M (e'' + Kv e' + Kp e) = 0 at th ~ 0; I' = M[2, 2]), so the heading gives up
e_th = -k e_y with k = m d / I' to swing the CG towards y_d. Linearized, that leaves

    (1 + d k) de_y/dt = r(t) - v_d(t) k e_y,      e_th = -k e_y                      (*)

v_d the reference's forward speed. With the CG on the axle (d = 0): k = 0 and e_y(t) is the
integral of r, whatever the gains; the heading is free to follow th_d exactly. A fully actuated
(holonomic) robot under the same law would have e'' + kv e' + kp e (+ ki int e) = 0 on every
axis (eq. 5, 6) -- ``holonomic_error`` -- which from a start at rest on q_d(0) is zero for y on
the sinusoid, because dy_d(0) = 0.
"""

from __future__ import annotations

import math

import numpy as np

from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.reference.base import Trajectory


def lateral_gain(model: DiffDriveModel) -> float:
    """k = m d / I': heading error traded per metre of lateral error when E -> 0."""
    return model.m * model.d / float(model.mass_matrix((0.0, 0.0, 0.0))[2, 2])


def predicted_lateral_error(trajectory: Trajectory, model: DiffDriveModel, t, e0: float = 0.0):
    """e_y(t) of (*) by the trapezoidal rule on the grid t (from e_y(t[0]) = e0)."""
    t = np.asarray(t, dtype=float)
    q, dq, _ = trajectory.evaluate(t)
    th = q[:, 2]
    r = trajectory.feasibility_residual(t, model.d)
    v = np.cos(th) * dq[:, 0] + np.sin(th) * dq[:, 1]
    k = lateral_gain(model)
    scale = 1.0 + model.d * k
    alpha, beta = v * k / scale, r / scale
    e = np.empty_like(t)
    e[0] = e0
    for n in range(len(t) - 1):
        h = t[n + 1] - t[n]
        rhs = e[n] * (1.0 - 0.5 * h * alpha[n]) + 0.5 * h * (beta[n] + beta[n + 1])
        e[n + 1] = rhs / (1.0 + 0.5 * h * alpha[n + 1])
    return e


def demanded_drift(trajectory: Trajectory, cg_offset: float, t):
    """The lateral displacement the reference demands, the integral of r (trapezoid)."""
    t = np.asarray(t, dtype=float)
    r = trajectory.feasibility_residual(t, cg_offset)
    return np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(t))])


def holonomic_error(kp, kv, ki, e0, de0, t, period=None):
    """e(t) of e'' + kv e' + kp e + ki int(e) = 0 from e(0) = e0, e'(0) = de0, int = 0, on a
    uniform grid t; with ``period`` (PD only, ki = 0) the sampled loop at the grid's step.

    Exact: the matrix exponential of the companion matrix, or the ZOH closed-loop matrix.
    """
    from scipy.linalg import expm  # noqa: PLC0415

    from wmr_controller.study.sampled_stability import closed_loop_matrix  # noqa: PLC0415

    t = np.asarray(t, dtype=float)
    h = t[1] - t[0]
    if period is None:
        companion = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-ki, -kp, -kv]])
        step = expm(companion * h)
    else:
        if ki != 0.0 or abs(h - period) > 1e-12:
            raise ValueError("holonomic_error: the sampled loop is PD, on a grid of its period")
        step = np.zeros((3, 3))
        step[1:, 1:] = closed_loop_matrix(kp, kv, period)
    state = np.array([0.0, e0, de0])  # [int e, e, de]
    out = np.empty_like(t)
    for n in range(len(t)):
        out[n] = state[1]
        state = step @ state
    return out


class FeasibleSinusoid(Trajectory):
    """The paper's sinusoid with y_d replaced by what the constraint allows: x_d = c sin t,
    th_d = c sin t, dy_d = tan(th_d) dx_d + d dth_d / cos(th_d), y_d(0) = c (so r = 0).

    y_d is the integral of dy_d by the trapezoidal rule on a grid of ``step`` up to
    ``duration`` (linear interpolation between), dy_d and d2y_d analytic.
    """

    def __init__(self, c: float, cg_offset: float, duration: float, step: float = 1e-4):
        self.c, self.d = float(c), float(cg_offset)
        grid = np.linspace(0.0, duration, round(duration / step) + 1)
        dy = self._lateral(grid)[0]
        increments = 0.5 * (dy[1:] + dy[:-1]) * np.diff(grid)
        self._grid = grid
        self._y = self.c + np.concatenate([[0.0], np.cumsum(increments)])

    def _lateral(self, t):
        c, d = self.c, self.d
        th, dth = c * np.sin(t), c * np.cos(t)
        d2th = -c * np.sin(t)
        sec, tan = 1.0 / np.cos(th), np.tan(th)
        dx, d2x = c * np.cos(t), -c * np.sin(t)
        dy = tan * dx + d * dth * sec
        d2y = sec**2 * dth * dx + tan * d2x + d * (d2th * sec + dth * dth * sec * tan)
        return dy, d2y

    def _evaluate(self, t):
        if np.any(t > self._grid[-1] + 1e-12):
            raise ValueError(f"FeasibleSinusoid: t beyond its duration {self._grid[-1]}")
        c = self.c
        s, co = c * np.sin(t), c * np.cos(t)
        dy, d2y = self._lateral(t)
        y = np.interp(t, self._grid, self._y)
        return (
            np.stack([s, y, s], 1),
            np.stack([co, dy, co], 1),
            np.stack([-s, d2y, -s], 1),
        )


def max_abs(values) -> float:
    values = np.asarray(values, dtype=float)
    return float(np.max(np.abs(values))) if values.size else math.nan
