"""A reference given as sampled points, interpolated (what ct_controller receives)."""

from __future__ import annotations

import bisect

import numpy as np

from wmr_controller.common.errors import ConfigError
from wmr_controller.reference.base import Trajectory
from wmr_controller.reference.spline import quintic_derivatives, quintic_hermite

START_TOLERANCE = 1e-9  # s: SampledTrajectory accepts t this much before its first point


# ---- sampled reference ------------------------------------------------------------------------
class SampledTrajectory(Trajectory):
    """Reference points (times (n,), positions/velocities/accelerations (n, 3)), n >= 1.

    Between points: quintic Hermite per axis (matches q, dq, d2q at both ends, so knots are
    reproduced exactly and quintics in t exactly). At and after the last point: its values,
    held constant. Before the first point: that point if within START_TOLERANCE, else
    ValueError. theta is interpolated as a plain number (unwrap before). duration is
    times[-1] - times[0]; start_time / end_time give the absolute ends.
    """

    def __init__(self, times, positions, velocities, accelerations):
        self.times = self._array(times, "reference.times", (-1,))
        n = len(self.times)
        if n < 1:
            raise ConfigError("reference.times: need at least one point")
        if np.any(np.diff(self.times) <= 0.0):
            raise ConfigError("reference.times: must be strictly increasing")
        names = ("positions", "velocities", "accelerations")
        q, dq, d2q = (
            self._array(a, f"reference.{name}", (n, 3))
            for a, name in zip((positions, velocities, accelerations), names, strict=True)
        )
        self.points = (q, dq, d2q)
        self.start_time, self.end_time = float(self.times[0]), float(self.times[-1])
        self.duration = self.end_time - self.start_time
        h = np.diff(self.times)
        self.coeffs = quintic_hermite(q[:-1], dq[:-1], d2q[:-1], q[1:], dq[1:], d2q[1:], h)
        self._times_list, self._last_points, self._segments = None, None, {}

    @staticmethod
    def _array(value, name, shape):
        try:
            a = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"{name}: expected numbers, got {value!r}") from None
        if a.ndim != len(shape) or any(
            s not in (-1, m) for s, m in zip(shape, a.shape, strict=True)
        ):
            raise ConfigError(f"{name}: expected shape {shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"{name}: must be finite")
        return a

    def sample(self, t: float):
        """evaluate() for one float t, in plain Python (the controller's per-sample path):
        (q_d, dq_d, d2q_d) as lists. The same polynomials, evaluated the same way."""
        if not self._times_list:
            self._times_list = self.times.tolist()
            self._last_points = [a[-1].tolist() for a in self.points]
        if t < self.start_time - START_TOLERANCE:
            raise ValueError(f"reference: t={t!r} before the first point at {self.start_time!r}")
        t = max(t, self.start_time)  # first, as _evaluate: a one-point reference is its point
        if t >= self.end_time:
            return tuple(list(p) for p in self._last_points)
        k = bisect.bisect_right(self._times_list, t) - 1
        b = self._segment(k)
        u = t - self._times_list[k]
        q, d1, d2 = [], [], []
        for b0, b1, b2, b3, b4, b5 in b:
            q.append(((((b5 * u + b4) * u + b3) * u + b2) * u + b1) * u + b0)
            d1.append((((5.0 * b5 * u + 4.0 * b4) * u + 3.0 * b3) * u + 2.0 * b2) * u + b1)
            d2.append(((20.0 * b5 * u + 12.0 * b4) * u + 6.0 * b3) * u + 2.0 * b2)
        return q, d1, d2

    def _segment(self, k: int):
        cached = self._segments.get(k)
        if cached is None:
            cached = self._segments[k] = self.coeffs[k].T.tolist()  # 3 axes x 6 coefficients
        return cached

    def _evaluate(self, t):
        early = t < self.start_time - START_TOLERANCE
        if np.any(early):
            first = float(t[early][0])
            raise ValueError(
                f"reference: t={first!r} before the first point at {self.start_time!r}"
            )
        t = np.maximum(t, self.start_time)
        out = [np.tile(a[-1], (len(t), 1)) for a in self.points]
        inside = t < self.end_time
        if np.any(inside):
            ti = t[inside]
            k = np.searchsorted(self.times, ti, side="right") - 1
            p, d1, d2, _ = quintic_derivatives(self.coeffs[k], ti - self.times[k])
            for o, v in zip(out, (p, d1, d2), strict=True):
                o[inside] = v
        return tuple(out)
