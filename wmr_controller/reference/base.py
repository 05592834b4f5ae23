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

import numpy as np

from wmr_controller.common.numbers import number


def _times(t):
    t = np.asarray(t, dtype=float)
    if t.ndim > 1:
        raise ValueError(f"t: expected a float or a 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t: must be finite")
    return np.atleast_1d(t), t.ndim == 0


class Trajectory:
    """A reference q_d(t) = [x_c, y_c, theta]; subclasses implement _evaluate(t (n,))."""

    duration: float | None = None  # natural length in s, None if unbounded

    def evaluate(self, t):
        """(q_d, dq_d, d2q_d): each (3,) for a scalar t, (n, 3) for a 1-D array t."""
        t, scalar = _times(t)
        q, dq, d2q = self._evaluate(t)
        return (q[0], dq[0], d2q[0]) if scalar else (q, dq, d2q)

    def feasibility_residual(self, t, cg_offset):
        """Lateral axle speed demanded, -sin(th) dx_c + cos(th) dy_c - d dth: shape () or (n,)."""
        d = number(cg_offset, "cg_offset")
        q, dq, _ = self.evaluate(t)
        th = q[..., 2]
        return -np.sin(th) * dq[..., 0] + np.cos(th) * dq[..., 1] - d * dq[..., 2]

    def _evaluate(self, t):
        raise NotImplementedError
