"""Continuity across plans: blending the old reference into the new one, plan equality.

A new plan is joined at the switch time t_j without a jump: for tau_b (``blend_time``) the
axle point follows
    p(t) = (1 - b(x)) p_old(t) + b(x) p_new(t),  x = (t - t_j) / tau_b,
    b(x) = 35 x^4 - 84 x^5 + 70 x^6 - 20 x^7   (b, b', b'', b''' vanish at 0; b = 1,
                                                b', b'', b''' = 0 at 1)
and the heading the direction of its velocity (flatness: the blend is a feasible motion).
So p and its first three derivatives, hence the CG pose, velocity and acceleration of the
reference, equal the old ones at t_j and the new ones from t_j + tau_b. The new time law
starts at the old reference speed at the point of the new path nearest the old reference, so
the two motions differ little and the blend is gentle. The same blend on a common path
coordinate (s instead of p) joins two time laws on one path (braking on the old path).
"""

from __future__ import annotations

import numpy as np


def smoothstep7(x):
    """b(x) and its first three derivatives in x, for x clipped to [0, 1]."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    x2, x3 = x * x, x * x * x
    b = x2 * x2 * (35.0 - 84.0 * x + 70.0 * x2 - 20.0 * x3)
    b1 = 140.0 * x3 * (1.0 - x) ** 3
    b2 = 420.0 * x2 * (1.0 - x) ** 2 * (1.0 - 2.0 * x)
    b3 = 840.0 * x * (1.0 - x) * (1.0 - 5.0 * x + 5.0 * x2)
    return b, b1, b2, b3


def blend(old, new, x, duration):
    """Blend of value and three time derivatives: old, new are 4-tuples (arrays, same
    shape; a trailing axis allowed), x = elapsed / duration."""
    b, b1, b2, b3 = smoothstep7(x)
    inside = (np.asarray(x) > 0.0) & (np.asarray(x) < 1.0)
    b1, b2, b3 = (np.where(inside, bi, 0.0) / duration**k for k, bi in enumerate((b1, b2, b3), 1))
    if np.ndim(old[0]) > np.ndim(b):
        b, b1, b2, b3 = (c[..., None] for c in (b, b1, b2, b3))
    d0 = new[0] - old[0]
    d1 = new[1] - old[1]
    d2 = new[2] - old[2]
    d3 = new[3] - old[3]
    return (
        old[0] + b * d0,
        old[1] + b * d1 + b1 * d0,
        old[2] + b * d2 + 2 * b1 * d1 + b2 * d0,
        old[3] + b * d3 + 3 * b1 * d2 + 3 * b2 * d1 + b3 * d0,
    )


def same_plan(new_xy, new_yaw, old_xy, old_yaw, tolerance) -> bool:
    """The new plan equals the old one, or the old one with leading poses dropped (a planner
    trimming what was passed), within tolerance (m; the yaw within tolerance rad too)."""
    if old_xy is None or len(new_xy) > len(old_xy) or len(new_xy) == 0:
        return False
    tail_xy, tail_yaw = old_xy[len(old_xy) - len(new_xy) :], old_yaw[len(old_yaw) - len(new_yaw) :]
    dyaw = np.abs(np.angle(np.exp(1j * (new_yaw - tail_yaw))))
    return bool(np.abs(new_xy - tail_xy).max() <= tolerance and dyaw.max() <= tolerance)


class BlendedLaw:
    """Two time laws on one path coordinate, blended over ``duration`` from the first
    (``old``) to the second (``new``): callables t -> (s, v, a, jerk), s on the same path;
    new_law: the TimeLaw behind ``new`` (its duration, length and sample times)."""

    def __init__(self, old, new, duration, new_law):
        self.old, self.new, self.blend_time = old, new, float(duration)
        self.duration, self.length = new_law.duration, new_law.length
        self._new_law = new_law

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        return blend(self.old(t), self.new(t), t / self.blend_time, self.blend_time)

    def sample_times(self, per_knot=2):
        blend_t = np.linspace(0.0, self.blend_time, 201)
        return np.unique(np.concatenate([self._new_law.sample_times(per_knot), blend_t]))
