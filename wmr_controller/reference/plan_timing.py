"""Time law s(t) along a path under speed, acceleration, curvature and yaw limits.

1. Bounds on the grid s_i: the speed bound
       v_lim = min(v_max, sqrt(a_lat / |kappa|), omega_max / |kappa|, sqrt(alpha_1 / |kappa'|),
                   cbrt(J_1 / |kappa''|))
   (lateral acceleration v^2 kappa, yaw rate kappa v, yaw acceleration's share kappa' v^2,
   yaw jerk's share kappa'' v^3, J = 2 alpha_max / tau, J_1 = J / 2) and the acceleration
   bound a_lim = min(a_max, alpha_2 / |kappa|) (the yaw acceleration's other share,
   kappa s''), alpha_1 = alpha_2 = alpha_max / 2.
2. The fastest profile under them, in x = v^2 (linear between grid points: constant
   acceleration per cell): forward x_{i+1} <= x_i + 2 a_lim ds, backward the same towards the
   rest at the end, each one cumulative minimum (vectorized). The start speed is v0 (a plan
   joined while moving) and the motion before 0 is taken as cruising at v0.
3. The acceleration a(t) of that profile is piecewise constant; the law used is its moving
   average over tau (``smoothing_time``) taken twice (a triangular window of 2 tau),
   computed exactly from the repeated integrals of the profile (piecewise polynomials):
       s~(t) = (S4(t + tau) - 2 S4(t) + S4(t - tau)) / tau^2,   S4 = int int s dt dt,
   and its derivatives the same second difference of S3 = int s, s, v (the jerk) and a.
   So acceleration and jerk are continuous (|jerk| <= 2 a_max / tau), s~ runs from 0 to
   the end at rest; v~ and a~ are weighted means of values the profile takes within +-tau,
   at arc lengths within 2 v_max tau of s~: speed and tangential acceleration keep their
   limits by construction, the demands of curvature may not where the bounds vary within
   that reach.
4. So the law is checked on a dense sample of its times where a demand could exceed its
   limit at all (at v_max, a_max, the largest jerk, within 2 v_max tau), yaw jerk included;
   where it overshoots, the bounds within what the smoothing averages from are divided by
   the overshoot (speed by its square root) and the profile built again, a few rounds
   (``path_time_law``). If that does not settle, the bounds are eroded instead (taken as
   their worst over +-2 v_max tau around each point: safe by 3, slow around every tight
   corner).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmr_controller.common.errors import ConfigError


@dataclass(frozen=True)
class Limits:
    """Limits of the reference, SI units (the torque check is in planned.py)."""

    max_speed: float = 0.5  # m/s
    max_acceleration: float = 0.5  # m/s^2, along the path
    max_lateral_acceleration: float = 1.0  # m/s^2, v^2 kappa
    max_yaw_rate: float = 1.5  # rad/s
    max_yaw_acceleration: float = 3.0  # rad/s^2
    smoothing_time: float = 0.5  # s, tau: the acceleration's moving-average window

    def __post_init__(self):
        for name, value in self.__dict__.items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"plan.{name}: expected a number, got {value!r}")
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"plan.{name}: must be finite and > 0, got {value!r}")

    def scaled(self, accel_factor: float) -> Limits:
        """Accelerations times accel_factor, speeds times its square root (a slower law)."""
        f, g = accel_factor, math.sqrt(accel_factor)
        return Limits(
            self.max_speed * g,
            self.max_acceleration * f,
            self.max_lateral_acceleration * f,
            self.max_yaw_rate * g,
            self.max_yaw_acceleration * f,
            self.smoothing_time,
        )


def window_extreme(s, values, half_width, maximum=False):
    """min (or max) of values over the grid points within half_width of each s_i."""
    values = np.asarray(values, dtype=float)
    if maximum:
        return -window_extreme(s, -values, half_width)
    lo = np.searchsorted(s, s - half_width, side="left")
    hi = np.searchsorted(s, s + half_width, side="right") - 1
    count = hi - lo + 1
    levels = [values]
    span = 1
    while 2 * span <= count.max():
        prev = levels[-1]
        levels.append(np.minimum(prev[:-span], prev[span:]))
        span *= 2
    k = np.floor(np.log2(count)).astype(int)
    out = np.empty_like(values)
    for j, table in enumerate(levels):
        sel = k == j
        if np.any(sel):
            w = 1 << j
            out[sel] = np.minimum(table[lo[sel]], table[hi[sel] - w + 1])
    return out


class TimeLaw:
    """s(t), v, a, jerk of a path of ``length`` (see the module doc); t from 0 to duration.

    s_grid: increasing arc lengths from 0 to length; v_limit (n,), a_limit (n,) at them.
    fixed: (x (k,), t_start): the profile's v^2 at the first k grid points is x, and t = 0
    is profile time t_start (a law continued from another's profile: ``continued``);
    ``feasible`` says whether the rest of the path lets it be so (no harder braking there).
    """

    def __init__(self, s_grid, v_limit, a_limit, tau, v0=0.0, erosion=None, fixed=None):
        s = np.asarray(s_grid, dtype=float)
        if len(s) < 2 or s[0] != 0.0 or np.any(np.diff(s) <= 0.0):
            raise ValueError("s_grid: need increasing arc lengths from 0")
        v_limit = np.asarray(v_limit, dtype=float)
        a_limit = np.asarray(a_limit, dtype=float)
        if erosion is not None:
            v_limit = window_extreme(s, v_limit, erosion)
            a_limit = window_extreme(s, a_limit, erosion)
        self.length = float(s[-1])
        self.tau = float(tau)
        ds = np.diff(s)
        c = 2.0 * np.minimum(a_limit[:-1], a_limit[1:]) * ds
        m = v_limit**2
        m[0] = v0 * v0
        m[-1] = 0.0
        if fixed is not None:
            m[: len(fixed[0])] = fixed[0]
        C = np.concatenate([[0.0], np.cumsum(c)])
        fwd = C + np.minimum.accumulate(m - C)
        B = np.concatenate([np.cumsum(c[::-1])[::-1], [0.0]])
        bwd = B + np.minimum.accumulate((m - B)[::-1])[::-1]
        x = np.maximum(np.minimum(fwd, bwd), 0.0)
        self.feasible = True
        if fixed is not None:
            k = len(fixed[0])
            # the continued profile may sit a little above this grid's bounds (another
            # sampling of the same curvature): within FIXED_SLACK of them it is kept
            self.feasible = bool(np.all(bwd[:k] >= fixed[0] * (1.0 - FIXED_SLACK) - 1e-12))
            x[:k] = fixed[0]
        v = np.sqrt(x)
        self.start_speed = float(v[0])  # < v0 when the path asks to brake harder than a_lim
        vs = v[:-1] + v[1:]
        if np.any(vs <= 0.0):
            raise ConfigError("plan: a speed limit of zero on the path; cannot time it")
        dt = 2.0 * ds / vs
        T = np.concatenate([[0.0], np.cumsum(dt)])
        a = np.diff(v) / dt
        S3 = np.concatenate([[0.0], np.cumsum(s[:-1] * dt + v[:-1] * dt**2 / 2 + a * dt**3 / 6)])
        S4 = np.concatenate(
            [
                [0.0],
                np.cumsum(S3[:-1] * dt + s[:-1] * dt**2 / 2 + v[:-1] * dt**3 / 6 + a * dt**4 / 24),
            ]
        )
        self._T, self._S, self._V, self._A, self._S3, self._S4 = T, s, v, a, S3, S4
        self._A_ext = np.concatenate([[0.0], a, [0.0]])  # by searchsorted index: 0 outside
        self._end = float(T[-1])
        self.t_start = -self.tau if v[0] == 0.0 else 0.0
        if fixed is not None:
            self.t_start = float(fixed[1])
        self.duration = self._end + self.tau - self.t_start
        self.profile_duration = self._end

    def _raw(self, t):
        """Unsmoothed a, v, s, S3, S4 at profile times t (array): before 0 cruising at the
        start speed, after the end at rest (each a Taylor expansion from the knot at or
        before t, with a = 0 outside the profile: no branches)."""
        T, k = self._T, np.searchsorted(self._T, t, side="right")
        b = np.maximum(k - 1, 0)  # the knot the expansion starts from
        a = self._A_ext[k]
        u = t - T[b]
        S, V, S3 = self._S[b], self._V[b], self._S3[b]
        v = V + a * u
        s = S + u * (V + 0.5 * a * u)
        s3 = S3 + u * (S + u * (0.5 * V + a * u / 6.0))
        s4 = self._S4[b] + u * (S3 + u * (0.5 * S + u * (V / 6.0 + a * u / 24.0)))
        return a, v, s, s3, s4

    def speed_at(self, s):
        """The unsmoothed profile's speed at arc lengths s (the grid's, interpolated)."""
        return np.interp(s, self._S, self._V)

    def sample_times(self, per_knot=2, cells=None):
        """Times (from 0) dense enough to check limits: per_knot per profile cell, both
        shifted by +-tau/2 (where the smoothed law's pieces join), and the ends; cells: a
        mask of the cells (grid i to i + 1) to sample, default all."""
        T = self._T
        t0, dt = T[:-1], np.diff(T)
        if cells is not None:
            t0, dt = t0[cells], dt[cells]
        inner = (t0[:, None] + dt[:, None] * (np.arange(per_knot) / per_knot)).ravel()
        h = self.tau
        t = np.concatenate([inner - h, inner, inner + h, [self._end + h]]) - self.t_start
        return np.unique(np.clip(t, 0.0, self.duration))

    def __call__(self, t):
        """(s, v, a, jerk) at times t (array, 0 = the start): smoothed (module doc, 3)."""
        t = np.asarray(t, dtype=float) + self.t_start
        tau = self.tau
        hi, mid, lo = self._raw(t + tau), self._raw(t), self._raw(t - tau)
        a, v, s, s3, s4 = (
            (h - 2.0 * m + low) / (tau * tau) for h, m, low in zip(hi, mid, lo, strict=True)
        )
        done = t - tau >= self._end  # at rest at the end: exactly (no rounding of differences)
        s4 = np.where(done, self.length, np.minimum(s4, self.length))
        s3 = np.where(done, 0.0, np.maximum(s3, 0.0))
        return s4, s3, np.where(done, 0.0, s), np.where(done, 0.0, v)


def path_time_law(
    path, limits: Limits, s_start=0.0, v0=0.0, spacing=0.02, cap=None, fixed=None
) -> TimeLaw:
    """The TimeLaw of ``path`` (a CurvePath) from arc length s_start, starting at speed v0.

    Its s counts from s_start; cap: (speed, length): no faster than speed over its first
    length m (a join blended in at a lower speed); fixed: (s (k,) from s_start, v (k,),
    t_start): the profile at its first k grid points, t = 0 at profile time t_start
    (``continued``), and optionally grid points (from s_start) to include: the old law's
    own, where the two paths agree. spacing: the grid step, coarsened for
    long paths so the grid keeps at most ~400 000 points. The bounds of the module doc, plus
    the yaw jerk's share kappa'' v^3 <= J / 2 (J = yaw_jerk_limit: the torque's rate
    follows it); the law of these bounds as they are is lowered where its smoothing
    overshoots any limit (checked on a dense sample), round by round. If that does not
    settle, the eroded laws of the module doc (by v_max tau: safe but slow around every
    tight corner; by tau times the safe law's speed nearby, when its limits hold on a
    dense sample).
    """
    spacing = max(spacing, path.length / 400_000)
    s = path.sample_parameters(spacing)
    head = np.array([0.0]) if fixed is None else np.asarray(fixed[0], dtype=float)
    if fixed is not None and len(fixed) > 3:  # the old law's own grid where the paths agree
        s = np.unique(np.concatenate([s, s_start + np.asarray(fixed[3], dtype=float)]))
    s = s[s > s_start + head[-1] + 1e-9]
    s = s[np.concatenate([[True], np.diff(s) > 1e-9])] if len(s) else s
    s = np.concatenate([s_start + head, s])
    pinned = None if fixed is None else (np.asarray(fixed[1], dtype=float) ** 2, fixed[2])
    _, _, kap, kr = path.evaluate(s, extrapolate=False, positions=False)
    ak, ar, a2 = np.abs(kap), np.abs(kr), np.abs(path.curvature_second(s))
    L = limits
    half = 0.5 * L.max_yaw_acceleration
    with np.errstate(divide="ignore"):
        v_lim = np.minimum.reduce(
            [
                np.full_like(s, L.max_speed),
                np.sqrt(L.max_lateral_acceleration / ak),
                L.max_yaw_rate / ak,
                np.sqrt(half / ar),
                np.cbrt(0.5 * yaw_jerk_limit(L) / a2),
            ]
        )
        a_lim = np.minimum(L.max_acceleration, half / ak)
    local = s - s_start
    if cap is not None:
        v_lim = np.where(local < cap[1], np.minimum(v_lim, cap[0]), v_lim)
    tau = L.smoothing_time
    wide = 2.0 * L.max_speed * tau
    # Where a demand could exceed its limit at all (at v_max, a_max, the largest jerk),
    # within what the smoothing averages from: elsewhere speed and acceleration, weighted
    # means of the profile's, keep their limits by construction (module doc, 3).
    jerk = 2.0 * L.max_acceleration / tau
    worst = np.maximum.reduce(
        [
            L.max_speed**2 * ak / L.max_lateral_acceleration,
            L.max_speed * ak / L.max_yaw_rate,
            (L.max_speed**2 * ar + L.max_acceleration * ak) / L.max_yaw_acceleration,
            (L.max_speed**3 * a2 + 3.0 * L.max_speed * L.max_acceleration * ar + jerk * ak)
            / yaw_jerk_limit(L),
        ]
    )
    risky = window_extreme(local, (worst > 1.0).astype(float), wide, maximum=True) > 0.0
    cells = risky[:-1] | risky[1:]
    # The law of the bounds as they are, lowered where its smoothing overshoots them (by
    # the overshoot, over what the smoothing averages from: 2 tau times the speed there);
    # then the narrowly eroded law; then the safe one. A continued profile (fixed) keeps
    # its own bounds: the smoothing's overshoot is lowered from where the new law is free.
    v_try, a_try = v_lim, a_lim
    for _ in range(REFINE_ROUNDS):
        law = TimeLaw(local, v_try, a_try, tau, v0, fixed=pinned)
        if not cells.any():
            return law
        reach = 2.0 * tau * window_extreme(local, np.maximum(law.speed_at(local), v0), wide, True)
        ratio = _overshoot(law, path, s_start, L, local, reach, cells)
        if ratio is None:
            return law
        v_try, a_try = v_try / np.sqrt(ratio), a_try / ratio
        if fixed is not None:  # a continued profile is the old law's: lowered after it only
            v_try[: len(head)], a_try[: len(head)] = v_lim[: len(head)], a_lim[: len(head)]
    safe = TimeLaw(local, v_lim, a_lim, tau, v0, wide, fixed=pinned)
    speed = np.maximum(safe.speed_at(local), v0)
    narrow = 2.0 * tau * window_extreme(local, speed, wide, maximum=True)
    fast = TimeLaw(local, v_lim, a_lim, tau, v0, narrow, fixed=pinned)
    if fast.duration < safe.duration and _within(fast, path, s_start, L):
        return fast
    return safe


REFINE_ROUNDS = 8  # tries of the refined law before the eroded ones
FIXED_SLACK = 0.03  # of v^2: how far a continued profile may sit above the new bounds


def profile_window(law: TimeLaw, t, before, after):
    """(profile times, s, v) of law's unsmoothed profile from its time t - before to
    t + after: both ends and the knots between, each arc length once (the last of equal
    ones): what a law continued from ``law`` at t keeps (its smoothing averages the profile
    over +- tau, so over +- tau of t the continued law equals law in every derivative)."""
    p = float(t) + law.t_start
    inner = law._T[(law._T > p - before) & (law._T < p + after)]
    times = np.concatenate([[p - before], inner, [p + after]])
    _, v, s, _, _ = law._raw(times)
    last = np.concatenate([np.diff(s) > 1e-9, [True]])
    return times[last], s[last], v[last]


def yaw_jerk_limit(limits: Limits) -> float:
    """J (rad/s^3): what an in-place turn's law reaches, 2 max_yaw_acceleration / tau."""
    return 2.0 * limits.max_yaw_acceleration / limits.smoothing_time


def _ratios(law, path, s_start, limits: Limits, jerk=True, cells=None):
    """(arc lengths, worst ratio of a demand to its limit) on a dense sample of the law (of
    its cells ``cells``); jerk: the yaw jerk kappa'' v^3 + 3 kappa' v a + kappa j too."""
    t = law.sample_times(cells=cells)
    s, v, a, j = law(t)
    _, _, kap, kr = path.evaluate(s + s_start, extrapolate=False, positions=False)
    L = limits
    demands = [
        v / L.max_speed,
        np.abs(a) / L.max_acceleration,
        v * v * np.abs(kap) / L.max_lateral_acceleration,
        np.abs(kap) * v / L.max_yaw_rate,
        np.abs(kr * v * v + kap * a) / L.max_yaw_acceleration,
    ]
    if jerk:
        k2 = path.curvature_second(s + s_start)
        demands.append(np.abs(k2 * v**3 + 3.0 * kr * v * a + kap * j) / yaw_jerk_limit(L))
    return s, np.maximum.reduce(demands)


def _within(law, path, s_start, limits: Limits, rel=1e-6) -> bool:
    """Whether the smoothed law keeps the limits on a dense sample of its times (the eroded
    laws: all but the yaw jerk, which their erosion does not bound)."""
    return bool(_ratios(law, path, s_start, limits, jerk=False)[1].max() <= 1.0 + rel)


def _overshoot(law, path, s_start, limits, grid, reach, cells=None, rel=1e-6):
    """None if the law keeps the limits (yaw jerk included) on its cells ``cells``; else,
    per grid point, the factor (>= 1, a little above the worst overshoot within ``reach``
    of it: where the smoothing averages it from) to divide its bounds by."""
    s, ratio = _ratios(law, path, s_start, limits, True, cells)
    if ratio.max() <= 1.0 + rel:
        return None
    on_grid = np.ones(len(grid))
    over = ratio > 1.0
    j = np.clip(np.searchsorted(grid, s[over]), 0, len(grid) - 1)
    np.maximum.at(on_grid, j, 1.02 * ratio[over])
    return window_extreme(grid, on_grid, np.maximum(reach, 1e-9), maximum=True)


def turn_time_law(angle: float, limits: Limits) -> TimeLaw:
    """Rest-to-rest TimeLaw of an in-place turn by |angle| rad (s is the angle turned)."""
    a = abs(angle)
    n = max(3, int(math.ceil(a / 0.01)) + 1)  # >= 3: a rest-to-rest profile needs a middle
    s = np.linspace(0.0, a, n)
    L = limits
    return TimeLaw(
        s,
        np.full(n, L.max_yaw_rate),
        np.full(n, L.max_yaw_acceleration),
        L.smoothing_time,
    )
