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
