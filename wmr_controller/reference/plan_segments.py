"""Motion segments of a planned reference and the trajectory made of them.

A ``DriveSegment`` moves the axle point along a CurvePath by a time law (forwards or in
reverse), a ``TurnSegment`` turns in place; a ``PlannedTrajectory`` is segments in time from 0
(the switch), at rest at its end pose after them, optionally blended from an old motion over
its first ``blend_time`` (plan_join). The CG reference is the axle motion d ahead of it
(``cg_reference``).
"""

from __future__ import annotations

import copy
import math
from types import SimpleNamespace

import numpy as np

from wmr_controller.reference.base import Trajectory
from wmr_controller.reference.plan_geometry import CurvePath
from wmr_controller.reference.plan_join import blend
from wmr_controller.reference.plan_timing import TimeLaw, window_extreme


def _motion(p, dp, d2p, d3p, heading, omega, alpha, speed, dspeed):
    return SimpleNamespace(
        p=p,
        dp=dp,
        d2p=d2p,
        d3p=d3p,
        heading=heading,
        omega=omega,
        alpha=alpha,
        speed=speed,
        dspeed=dspeed,
    )


class DriveSegment:
    """Along ``path`` from arc length s_offset by ``law`` (from t0), forwards or reversed.

    heading = path tangent angle + heading_offset (pi, +- 2 pi k, in reverse)."""

    kind = "drive"

    def __init__(self, t0, path: CurvePath, s_offset, law: TimeLaw, reverse, heading_offset):
        self.t0, self.path, self.s_offset, self.law = float(t0), path, float(s_offset), law
        self.reverse, self.heading_offset = bool(reverse), float(heading_offset)
        self.t1 = self.t0 + law.duration

    def shifted(self, dt):
        """The same motion dt later."""
        out = copy.copy(self)
        out.t0, out.t1 = self.t0 + dt, self.t1 + dt
        return out

    def motion(self, t, positions=True):
        s, v, a, j = self.law(np.asarray(t) - self.t0)
        p, th, k, kr = self.path.evaluate(self.s_offset + s, positions=positions)
        if p is None:
            p = np.zeros((len(th), 2))
        T = np.stack([np.cos(th), np.sin(th)], 1)
        N = np.stack([-T[:, 1], T[:, 0]], 1)
        c = lambda x: x[:, None]  # noqa: E731
        d3 = c(kr * v**3 + 3 * k * v * a) * N + c(j - k * k * v**3) * T
        sign = -1.0 if self.reverse else 1.0
        return _motion(
            p,
            c(v) * T,
            c(k * v * v) * N + c(a) * T,
            d3,
            th + self.heading_offset,
            k * v,
            kr * v * v + k * a,
            sign * v,
            sign * a,
        )

    def curved_sample_times(self, per_knot=2):
        """The law's sample times in cells within 2 tau v_max of a curve (None: a law
        without a grid, a blend of two: all of its times)."""
        law = self.law
        if not isinstance(law, TimeLaw):
            return None
        _, _, k, _ = self.path.evaluate(self.s_offset + law._S, positions=False)
        reach = 2.0 * law.tau * float(law._V.max()) + 1e-9
        curved = window_extreme(law._S, (k != 0.0).astype(float), reach, maximum=True) > 0.0
        cells = curved[:-1] | curved[1:]
        if not cells.any():
            return np.array([0.0, law.duration])
        return law.sample_times(per_knot, cells)

    def end_pose(self):
        s_end = self.s_offset + float(self.law(np.array([self.law.duration]))[0][0])
        p, th, _, _ = self.path.evaluate(np.array([s_end]))
        return p[0], float(th[0] + self.heading_offset)


class TurnSegment:
    """In place at ``point``: heading from theta0 by ``angle`` (signed) by ``law``."""

    kind = "turn"

    def __init__(self, t0, point, theta0, angle, law: TimeLaw):
        self.t0, self.point, self.theta0, self.angle = float(t0), np.asarray(point), theta0, angle
        self.law, self.t1 = law, float(t0) + law.duration

    def shifted(self, dt):
        """The same motion dt later."""
        out = copy.copy(self)
        out.t0, out.t1 = self.t0 + dt, self.t1 + dt
        return out

    def motion(self, t, positions=True):
        s, v, a, _ = self.law(np.asarray(t) - self.t0)
        sign = 1.0 if self.angle >= 0.0 else -1.0
        n = len(s)
        zero = np.zeros((n, 2))
        return _motion(
            zero + self.point,
            zero,
            zero.copy(),
            zero.copy(),
            self.theta0 + sign * s,
            sign * v,
            sign * a,
            np.zeros(n),
            np.zeros(n),
        )

    def end_pose(self):
        return self.point, self.theta0 + self.angle


def stop_profile(v0, a0, decel, start_jerk, end_jerk):
    """(duration, f): the fastest stop from speed v0 >= 0 and acceleration a0 with the
    deceleration at most ``decel``, reached at ``start_jerk`` (math.inf: at once) and ramped
    down to 0 before rest at ``end_jerk`` (constant jerk, then constant deceleration, then
    constant jerk); f(t) = (v, a, jerk) arrays, at rest after the duration. From a0 = 0 at
    once: distance v0^2 / (2 decel) + decel^3 / (24 end_jerk^2)."""
    v0, a0, A = float(v0), min(float(a0), float(decel)), float(decel)
    k_s = 0.0 if math.isinf(start_jerk) else 0.5 / start_jerk  # dv = -k A^2 over a ramp
    k_e = 0.5 / end_jerk
    peak = A
    if v0 + k_s * a0 * a0 - (k_s + k_e) * A * A < 0.0:  # too slow to reach decel
        peak = math.sqrt(max(v0 + k_s * a0 * a0, 0.0) / (k_s + k_e))
    if peak < -a0:  # braking harder already: ramp down from it, ending at rest
        peak, k_s = -a0, 0.0
        end_jerk = a0 * a0 / (2.0 * v0) if v0 > 0.0 else end_jerk
        k_e = 0.5 / end_jerk
    r1 = 0.0 if k_s == 0.0 else (a0 + peak) / start_jerk
    v1 = v0 + a0 * r1 - 0.5 * start_jerk * r1 * r1 if r1 > 0.0 else v0
    r3 = peak / end_jerk if peak > 0.0 else 0.0
    r2 = max(0.0, (v1 - k_e * peak * peak) / peak) if peak > 0.0 else 0.0
    v2 = v1 - peak * r2
    t1, t2, t3 = r1, r1 + r2, r1 + r2 + r3

    def f(t):
        t = np.asarray(t, dtype=float)
        u1 = np.clip(t, 0.0, t1)
        u2 = np.clip(t - t1, 0.0, r2)
        u3 = np.clip(t - t2, 0.0, r3)
        v = np.where(
            t < t1,
            v0 + a0 * u1 - 0.5 * start_jerk * u1 * u1 if r1 > 0.0 else v0,
            np.where(t < t2, v1 - peak * u2, v2 - peak * u3 + 0.5 * end_jerk * u3 * u3),
        )
        a = np.where(
            t < t1,
            a0 - start_jerk * u1 if r1 > 0.0 else -peak,
            np.where(t < t2, -peak, -peak + end_jerk * u3),
        )
        jerk = np.where(t < t1, -start_jerk if r1 > 0.0 else 0.0, np.where(t < t2, 0.0, end_jerk))
        done = t >= t3
        return (
            np.where(done, 0.0, np.maximum(v, 0.0)),
            np.where(done, 0.0, a),
            np.where(done, 0.0, jerk),
        )

    return t3, f


class StopSegment:
    """The motion ``base`` slowed to rest on its own path: base time sigma(t) (sigma' <= 1,
    never back) such that the speed |v_b(sigma)| sigma' follows ``stop_profile`` from the
    base's speed and acceleration at t0 (or the base's own speed where that is lower), up to
    the base time
    ``u_end`` at most (the end of the drive under way). base(u, positions) is the axle motion
    at base time u >= 0 (u = 0 at t0), as PlannedTrajectory.motion; heading, path and
    direction are the base's: a stop is the same route, slower."""

    kind = "stop"
    STEP = 0.002  # s: the table of sigma

    def __init__(self, t0, base, u_end, decel, start_jerk, end_jerk):
        self.t0, self.base, self.u_end = float(t0), base, float(u_end)
        m0 = base(np.zeros(1), False)
        self.reverse = bool(m0.speed[0] < 0.0)
        self.v0 = abs(float(m0.speed[0]))
        a0 = float(m0.dspeed[0]) * (-1.0 if self.reverse else 1.0)  # d|v| / dt
        self.stop_time, self.profile = stop_profile(self.v0, a0, decel, start_jerk, end_jerk)
        # sigma on a grid: sigma' = min(1, v(t) / V(sigma)), V the base speed (interpolated
        # from a fine grid of base times; the motion itself is evaluated exactly)
        n = max(2, int(math.ceil(self.stop_time / self.STEP)) + 1)
        self._t = np.linspace(0.0, self.stop_time, n)
        horizon = max(min(self.u_end, self.stop_time), 1e-9)
        ug = np.linspace(0.0, horizon, 4 * n)
        vg = np.abs(base(ug, False).speed)
        v_target = self.profile(self._t)[0]
        h = self._t[1] - self._t[0]

        def rate(k, s):
            V = np.interp(s, ug, vg)
            if s >= horizon or V <= 0.0:
                return 0.0 if s >= horizon else 1.0
            return min(1.0, v_target[k] / V)

        sig = np.zeros(n)
        dsig = np.ones(n)
        for k in range(n - 1):  # Heun's method
            guess = min(sig[k] + h * dsig[k], horizon)
            r1 = rate(k + 1, guess)
            sig[k + 1] = min(sig[k] + 0.5 * h * (dsig[k] + r1), horizon)
            dsig[k + 1] = rate(k + 1, sig[k + 1])
        dsig[-1] = 0.0
        self._sig, self._dsig = sig, dsig
        self.sigma_end = float(sig[-1])
        self.t1 = self.t0 + self.stop_time
        self.duration = self.stop_time  # the segment's own law-like API
        self.law = self

    def shifted(self, dt):
        """The same motion dt later."""
        out = copy.copy(self)
        out.t0, out.t1 = self.t0 + dt, self.t1 + dt
        return out

    def sigma(self, t):
        """Base time at segment times t (cubic Hermite of the table; the end after it)."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.stop_time)
        T, S, D = self._t, self._sig, self._dsig
        k = np.clip(np.searchsorted(T, t, side="right") - 1, 0, len(T) - 2)
        h = T[k + 1] - T[k]
        x = (t - T[k]) / h
        h00, h10 = 2 * x**3 - 3 * x**2 + 1, x**3 - 2 * x**2 + x
        h01, h11 = -2 * x**3 + 3 * x**2, x**3 - x**2
        return h00 * S[k] + h10 * h * D[k] + h01 * S[k + 1] + h11 * h * D[k + 1]

    def sample_times(self, per_knot=2):
        return np.linspace(0.0, self.stop_time, max(3, int(self.stop_time / 0.01) + 1))

    def motion(self, t, positions=True):
        t = np.asarray(t, dtype=float) - self.t0
        u = self.sigma(t)
        m = self.base(u, positions)
        v, a, jerk = self.profile(t)
        V = np.abs(m.speed)
        sign = np.where(m.speed < 0.0, -1.0, 1.0)
        Ab = sign * m.dspeed  # d|v_b| / du
        moving = (V > 1e-12) & (t < self.stop_time) & (u < self.u_end)
        slower = moving & (v < V)  # on the stop's profile, else on the base's own
        safe = np.where(slower, V, 1.0)
        sp = np.where(slower, v / safe, np.where(moving, 1.0, 0.0))
        s2 = np.where(slower, (a - Ab * sp * sp) / safe, 0.0)
        s3 = np.where(slower, (jerk - 3.0 * Ab * sp * s2) / safe, 0.0)
        c = lambda x: x[:, None]  # noqa: E731
        return _motion(
            m.p,
            m.dp * c(sp),
            m.d2p * c(sp * sp) + m.dp * c(s2),
            m.d3p * c(sp**3) + 3.0 * m.d2p * c(sp * s2) + m.dp * c(s3),
            m.heading,
            m.omega * sp,
            m.alpha * sp * sp + m.omega * s2,
            m.speed * sp,
            m.dspeed * sp * sp + m.speed * s2,
        )

    def end_pose(self):
        m = self.base(np.array([self.sigma_end]))
        return m.p[0], float(m.heading[0])


class PlannedTrajectory(Trajectory):
    """Segments in time from 0 (the switch) to ``duration``, at rest at the end pose after
    it; optionally a blend from an old motion over [0, blend_time] (plan_join)."""

    def __init__(
        self, segments, cg_offset, start_pose, old_axle=None, blend_time=0.0, blend_t0=0.0
    ):
        self.segments = list(segments)
        self.cg_offset = float(cg_offset)
        self.start_pose = (np.asarray(start_pose[0], dtype=float), float(start_pose[1]))
        self.old_axle, self.blend_time = old_axle, float(blend_time)
        self.blend_t0 = float(blend_t0)  # the blend runs over [blend_t0, blend_t0 + blend_time]
        self.duration = self.segments[-1].t1 if self.segments else 0.0
        self._t1 = np.array([s.t1 for s in self.segments])
        self.end_pose = self.segments[-1].end_pose() if self.segments else self.start_pose

    def segment_index(self, t):
        return np.clip(np.searchsorted(self._t1, t, side="right"), 0, len(self.segments) - 1)

    def motion(self, t, positions=True):
        """Axle point p and its first three derivatives (n, 2), heading, yaw rate and
        acceleration, signed speed and its rate, at trajectory times t (n,); positions=False
        (no blend): p is not computed (zeros), the rest is."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, None)
        n = len(t)
        if not self.segments:
            zero = np.zeros((n, 2))
            p, th = self.start_pose
            z = np.zeros(n)
            return _motion(zero + p, zero, zero, zero, z + th, z, z, z, z)
        t = np.minimum(t, self.duration)
        k = self.segment_index(t)
        out = None
        positions = positions or self.old_axle is not None
        for j in np.unique(k):
            sel = k == j
            m = self.segments[j].motion(t[sel], positions)
            if out is None:
                out = {key: np.empty((n,) + val.shape[1:]) for key, val in vars(m).items()}
            for key, val in vars(m).items():
                out[key][sel] = val
        out = SimpleNamespace(**out)
        if self.old_axle is not None:
            inside = (t >= self.blend_t0) & (t < self.blend_t0 + self.blend_time)
            if np.any(inside):
                self._blend(out, t, inside)
        done = t >= self.duration  # at rest at the end pose: exactly (no rounding residue)
        if np.any(done):
            for key in ("dp", "d2p", "d3p", "omega", "alpha", "speed", "dspeed"):
                getattr(out, key)[done] = 0.0
        return out

    def _blend(self, out, t, inside):
        ti = t[inside]
        old = self.old_axle(ti)
        new = (out.p[inside], out.dp[inside], out.d2p[inside], out.d3p[inside])
        x = (ti - self.blend_t0) / self.blend_time
        p, dp, d2p, d3p = blend(old, new, x, self.blend_time)
        cross = lambda a, b: a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]  # noqa: E731
        sq = (dp * dp).sum(1)
        if np.any(sq <= 0.0):  # at rest inside a blend (not built so): the new motion
            keep = sq > 0.0
            inside = inside.copy()
            inside[np.flatnonzero(inside)[~keep]] = False
            ti, p, dp, d2p, d3p, sq = ti[keep], p[keep], dp[keep], d2p[keep], d3p[keep], sq[keep]
        speed = np.sqrt(sq)
        reverse = out.speed[inside] < 0.0
        th = np.arctan2(dp[:, 1], dp[:, 0]) + np.where(reverse, np.pi, 0.0)
        th = th + 2 * np.pi * np.round((out.heading[inside] - th) / (2 * np.pi))
        w = cross(dp, d2p) / sq
        alpha = cross(dp, d3p) / sq - 2.0 * cross(dp, d2p) * (dp * d2p).sum(1) / sq**2
        sign = np.where(reverse, -1.0, 1.0)
        out.p[inside], out.dp[inside], out.d2p[inside], out.d3p[inside] = p, dp, d2p, d3p
        out.heading[inside], out.omega[inside], out.alpha[inside] = th, w, alpha
        out.speed[inside] = sign * speed
        out.dspeed[inside] = sign * (dp * d2p).sum(1) / speed

    def path_samples(self, step):
        """(times, axle points) every ``step`` s over [0, duration], computed once."""
        cached = getattr(self, "_path_samples", None)
        if cached is None or cached[0] != step:
            t = np.concatenate([np.arange(0.0, self.duration, step), [self.duration]])
            cached = self._path_samples = (step, t, self.motion(t).p)
        return cached[1], cached[2]

    def axle(self, t):
        """(p, dp, d2p, d3p) of the axle point at times t: the old motion of a blend."""
        m = self.motion(t)
        return m.p, m.dp, m.d2p, m.d3p

    def _evaluate(self, t):
        return cg_reference(self.motion(t), self.cg_offset)

    def sample_times(self, curved_only=False, per_knot=2):
        """Times dense enough to check limits on (each segment's and the blend's);
        curved_only: of drives, only where the path curves (and what the smoothing averages
        from around there): straight on, only speed and tangential acceleration act."""
        parts = [
            (seg.curved_sample_times(per_knot) if curved_only and seg.kind == "drive" else None)
            for seg in self.segments
        ]
        parts = [
            (seg.law.sample_times(per_knot) if part is None else part) + seg.t0
            for seg, part in zip(self.segments, parts, strict=True)
        ]
        if self.old_axle is not None:
            parts.append(np.linspace(0.0, self.blend_time, 201) + self.blend_t0)
        return np.unique(np.clip(np.concatenate(parts or [np.zeros(1)]), 0.0, self.duration))


def cg_reference(m, d):
    """(q, dq, d2q) of the CG, d ahead of the axle point, from an axle motion."""
    h = np.stack([np.cos(m.heading), np.sin(m.heading)], 1)
    n = np.stack([-h[:, 1], h[:, 0]], 1)
    w, a = m.omega[:, None], m.alpha[:, None]
    xy = m.p + d * h
    dxy = m.dp + d * w * n
    d2xy = m.d2p + d * a * n - d * w * w * h
    return (
        np.column_stack([xy, m.heading]),
        np.column_stack([dxy, m.omega]),
        np.column_stack([d2xy, m.alpha]),
    )


def axle_from_cg(q, dq, d2q, d):
    """Axle p, dp, d2p (each (2,)) and heading, yaw rate, signed speed of a CG reference."""
    th, w, a = q[2], dq[2], d2q[2]
    h, n = np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])
    p = q[:2] - d * h
    dp = dq[:2] - d * w * n
    d2p = d2q[:2] - d * a * n + d * w * w * h
    return p, dp, d2p, float(th), float(w), float(h @ dp)


class Taylor:
    """An axle motion extrapolated from its value and two derivatives at t = 0."""

    def __init__(self, p, dp, d2p):
        self.p, self.dp, self.d2p = (np.asarray(x, dtype=float) for x in (p, dp, d2p))

    def __call__(self, t):
        t = np.asarray(t, dtype=float)[:, None]
        zero = np.zeros_like(t) + np.zeros(2)
        return (
            self.p + self.dp * t + 0.5 * self.d2p * t * t,
            self.dp + self.d2p * t,
            zero + self.d2p,
            zero,
        )


class AnalyticAxle:
    """The axle motion of a CG reference (any Trajectory) from its time tau on, as
    PlannedTrajectory.motion gives it (the jerk d3p by a central difference)."""

    H = 1e-4  # s

    def __init__(self, trajectory: Trajectory, tau: float, d: float):
        self.trajectory, self.tau, self.d = trajectory, float(tau), float(d)

    def _axle(self, t):
        q, dq, d2q = self.trajectory.evaluate(np.asarray(t, dtype=float) + self.tau)
        q, dq, d2q = np.atleast_2d(q), np.atleast_2d(dq), np.atleast_2d(d2q)
        th, w, al = q[:, 2], dq[:, 2], d2q[:, 2]
        h = np.stack([np.cos(th), np.sin(th)], 1)
        n = np.stack([-h[:, 1], h[:, 0]], 1)
        d = self.d
        p = q[:, :2] - d * h
        dp = dq[:, :2] - d * w[:, None] * n
        d2p = d2q[:, :2] - d * al[:, None] * n + d * (w * w)[:, None] * h
        return p, dp, d2p, th, w, al, h

    def __call__(self, u, positions=True):
        u = np.atleast_1d(np.asarray(u, dtype=float))
        p, dp, d2p, th, w, al, h = self._axle(u)
        d3p = (self._axle(u + self.H)[2] - self._axle(u - self.H)[2]) / (2.0 * self.H)
        speed = (h * dp).sum(1)
        dspeed = (h * d2p).sum(1)  # the tangential acceleration (dp is along h)
        return _motion(p, dp, d2p, d3p, th, w, al, speed, dspeed)


class Shifted:
    """The axle motion of a PlannedTrajectory at its times t + tau: the old motion of a
    blend (``PlannedTrajectory.axle``), with every blend already over dropped (``prune``),
    so that a chain of joins under way keeps only the motions still blended."""

    def __init__(self, trajectory: PlannedTrajectory, tau: float, used_from: float = 0.0):
        self.tau = float(tau)  # used from our time used_from on: pruned at its time then
        self.trajectory = prune(trajectory, self.tau + used_from)

    def __call__(self, t):
        return self.trajectory.axle(np.asarray(t) + self.tau)


def prune(trajectory: PlannedTrajectory, tau: float) -> PlannedTrajectory:
    """The trajectory as seen from its time tau on: without its blend when that is over."""
    old = trajectory.old_axle
    if old is None:
        return trajectory
    if tau >= trajectory.blend_t0 + trajectory.blend_time:
        old = None
    elif isinstance(old, Shifted):
        old = Shifted(old.trajectory, old.tau, tau)
    else:
        return trajectory
    return PlannedTrajectory(
        trajectory.segments,
        trajectory.cg_offset,
        trajectory.start_pose,
        old,
        trajectory.blend_time,
        trajectory.blend_t0,
    )


class OffsetPath:
    """A window [s_from, s_from + length] of a CurvePath, as a path from 0 (same API)."""

    def __init__(self, path, s_from, length):
        self.base, self.s_from, self.length = path, float(s_from), float(length)
        self.phi, self.s0 = path.phi, path.s0 - s_from
        self.piece_length = path.piece_length
        p, th, _, _ = path.evaluate(np.array([s_from, s_from + length]), extrapolate=False)
        self.start_point, self.start_heading = p[0], float(th[0])
        self.end_point, self.end_heading = p[1], float(th[1])

    def evaluate(self, s, extrapolate=True, positions=True):
        return self.base.evaluate(np.asarray(s) + self.s_from, extrapolate, positions)

    def curvature_second(self, s):
        return self.base.curvature_second(np.asarray(s) + self.s_from)

    def pieces_at(self, s):
        return self.base.pieces_at(np.asarray(s) + self.s_from)

    def sample_parameters(self, spacing, per_fillet=16):
        s = self.base.sample_parameters(spacing, per_fillet) - self.s_from
        s = s[(s > 0.0) & (s < self.length)]
        return np.concatenate([[0.0], s, [self.length]])
