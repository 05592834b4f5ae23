"""A planned reference re-timed from an instant on: the same path, slower (a speed limit).

The new reference at time t (0 = the instant) is the old one at trajectory time sigma(t):
    sigma'(t) = f0 + (f1 - f0) b(t / T),   sigma(0) = tau0,
with b the blend's smoothstep7 (plan_join: b and its first three derivatives vanish at 0;
b = 1, the derivatives 0 at 1): the old reference runs f0 times as fast at the instant (1,
or a re-timed one's factor) and f1 times from T on. Every speed (linear and yaw) is then f1
times the old one at the same point of the path, and the path is the same, point for point.
Velocity, acceleration and jerk are continuous at t = 0 (acceleration a sigma'^2 + v sigma''
with sigma''(0) = 0): the wheel torque has no step. What the ramp adds to the acceleration,
v (f1 - f0) b'(x) / T, is at most ``RAMP_SLOPE`` |f1 - f0| v / T (``ramp_time`` keeps it
within an acceleration limit); after it, accelerations are f1^2 times the old ones.
"""

from __future__ import annotations

import copy
from types import SimpleNamespace

import numpy as np

from wmr_controller.reference.plan_join import smoothstep7
from wmr_controller.reference.planned import PlannedTrajectory

RAMP_SLOPE = 140.0 / 64.0  # max of smoothstep7's b'(x), at x = 1/2


def ramp_time(change: float, speed: float, max_acceleration: float, shortest: float) -> float:
    """The ramp T (s) whose added acceleration, for a factor changing by ``change`` on a
    reference of ``speed``, stays within max_acceleration; at least ``shortest``."""
    return max(shortest, RAMP_SLOPE * abs(change) * speed / max_acceleration)


def _b_integral(x):
    """int_0^x b(u) du, for x in [0, 1] (b = 35 u^4 - 84 u^5 + 70 u^6 - 20 u^7)."""
    return x**5 * (7.0 - 14.0 * x + 10.0 * x * x - 2.5 * x**3)


class Warp:
    """sigma(t) and its first three derivatives (module doc): speed factor f0 before 0, a
    ramp of ``ramp`` s to f1, then f1."""

    def __init__(self, tau0: float, f0: float, f1: float, ramp: float):
        if not (0.0 < f0 <= 1.0 and 0.0 < f1 <= 1.0 and ramp > 0.0):
            raise ValueError(f"retime: need factors in (0, 1], ramp > 0: {f0}, {f1}, {ramp}")
        self.tau0, self.f0, self.f1, self.ramp = float(tau0), float(f0), float(f1), float(ramp)
        self._after = self.ramp * (self.f0 + (self.f1 - self.f0) * _b_integral(1.0))

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        k, T = self.f1 - self.f0, self.ramp
        x = np.clip(t / T, 0.0, 1.0)
        b, b1, b2, _ = smoothstep7(x)
        inside = (t > 0.0) & (t < T)
        s1 = self.f0 + k * b
        s2 = np.where(inside, k * b1 / T, 0.0)
        s3 = np.where(inside, k * b2 / (T * T), 0.0)
        within = self.f0 * t + k * T * _b_integral(x)
        sigma = np.where(t <= T, within, self._after + self.f1 * (t - T))
        return self.tau0 + sigma, s1, s2, s3

    def inverse(self, sigma):
        """The new times t at which sigma(t) = sigma (increasing: bisection in the ramp)."""
        u = np.atleast_1d(np.asarray(sigma, dtype=float)) - self.tau0
        t = np.where(u <= 0.0, u / self.f0, self.ramp + (u - self._after) / self.f1)
        ramp = (u > 0.0) & (u < self._after)
        if np.any(ramp):
            lo, hi = np.zeros(ramp.sum()), np.full(ramp.sum(), self.ramp)
            target = u[ramp] + self.tau0
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                below = self(mid)[0] < target
                lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
            t[ramp] = 0.5 * (lo + hi)
        return t


class WarpedLaw:
    """A segment's time law (t -> s, v, a, jerk) through the warp: the segment starts at new
    time ``t0`` (old trajectory time ``old_t0``) and lasts ``duration``."""

    def __init__(self, law, warp: Warp, t0: float, old_t0: float, duration: float):
        self.law, self.warp, self.t0, self.old_t0 = law, warp, t0, old_t0
        self.duration, self.length = duration, getattr(law, "length", 0.0)

    def __call__(self, u):
        sigma, s1, s2, s3 = self.warp(np.asarray(u, dtype=float) + self.t0)
        s, v, a, j = self.law(sigma - self.old_t0)
        return s, v * s1, a * s1 * s1 + v * s2, j * s1**3 + 3.0 * a * s1 * s2 + v * s3

    def sample_times(self, per_knot=2):
        old = self.law.sample_times(per_knot) + self.old_t0
        ramp = np.linspace(0.0, self.warp.ramp, 201)
        t = np.concatenate([self.warp.inverse(old), ramp]) - self.t0
        return np.unique(np.clip(t, 0.0, self.duration))


class RetimedTrajectory(PlannedTrajectory):
    """``base`` (a PlannedTrajectory) from its time ``tau0`` on, its speed factor from f0 to
    f1 over a ramp of ``ramp`` s (module doc); t = 0 is base time tau0. Its segments are the
    base's still to run, on warped laws (what the plan core joins and brakes on); its motion
    is the base's motion through the warp, exactly (a blend of the base under way included).
    """

    def __init__(self, base: PlannedTrajectory, tau0: float, f0: float, f1: float, ramp: float):
        self.base, self.warp = base, Warp(tau0, f0, f1, ramp)
        segments = []
        for seg in base.segments:
            if seg.t1 <= tau0:
                continue
            t0, t1 = self.warp.inverse([seg.t0, seg.t1])
            out = copy.copy(seg)
            out.law = WarpedLaw(seg.law, self.warp, t0, seg.t0, t1 - t0)
            out.t0, out.t1 = float(t0), float(t1)
            segments.append(out)
        m = base.motion(np.array([tau0]))
        start = (m.p[0], float(m.heading[0]))
        super().__init__(segments, base.cg_offset, start)
        if not segments:
            self.end_pose = base.end_pose

    def motion(self, t, positions=True):
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, None)
        sigma, s1, s2, s3 = self.warp(np.minimum(t, self.duration))
        m = self.base.motion(sigma, positions)
        c = lambda x: x[:, None]  # noqa: E731
        return SimpleNamespace(
            p=m.p,
            dp=m.dp * c(s1),
            d2p=m.d2p * c(s1 * s1) + m.dp * c(s2),
            d3p=m.d3p * c(s1**3) + 3.0 * m.d2p * c(s1 * s2) + m.dp * c(s3),
            heading=m.heading,
            omega=m.omega * s1,
            alpha=m.alpha * s1 * s1 + m.omega * s2,
            speed=m.speed * s1,
            dspeed=m.dspeed * s1 * s1 + m.speed * s2,
        )

    def sample_times(self, curved_only=False, per_knot=2):
        old = self.base.sample_times(curved_only, per_knot)
        t = np.concatenate([self.warp.inverse(old), np.linspace(0.0, self.warp.ramp, 201)])
        return np.unique(np.clip(t, 0.0, self.duration))


def retimed_from(trajectory, tau: float, limit: float, accel: float, shortest: float):
    """The reference from its time tau under the speed ``limit`` (m/s): a RetimedTrajectory of
    the plan's own timing (a re-timed reference is re-timed from its base: a raised limit
    speeds it up again, never past the plan's own timing), or None when the speed factor
    stays as it is, or while a ramp is under way (its acceleration would step). ``accel``:
    the acceleration limit the ramp keeps; ``shortest``: the shortest ramp (s)."""
    base, tau_b, f0 = trajectory, tau, 1.0
    if isinstance(trajectory, RetimedTrajectory):
        w = trajectory.warp
        if 0.0 < tau < w.ramp:
            return None
        base, tau_b, f0 = trajectory.base, float(w(np.array([tau]))[0][0]), w.f1
    peak = remaining_peak_speed(base, tau_b)
    f1 = 1.0 if peak <= limit * (1.0 + 1e-9) else limit / peak
    if peak == 0.0 or abs(f1 - f0) <= 1e-9:
        return None
    return RetimedTrajectory(base, tau_b, f0, f1, ramp_time(f1 - f0, peak, accel, shortest))


def remaining_peak_speed(trajectory: PlannedTrajectory, tau: float, step: float = 0.02) -> float:
    """The largest |speed| (m/s) of the reference from its time tau to its end."""
    if tau >= trajectory.duration:
        return 0.0
    t = np.concatenate([np.arange(tau, trajectory.duration, step), [trajectory.duration]])
    return float(np.abs(trajectory.motion(t, positions=False).speed).max())
