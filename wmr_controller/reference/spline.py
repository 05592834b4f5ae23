"""The path behind WaypointTrajectory: a C^4 quintic spline through the waypoints.

P(u) is the interpolating quintic spline through the waypoints p_0..p_{N-1}, parameterized
by chord length (u_0 = 0, u_{k+1} = u_k + |p_{k+1} - p_k|, so |P'| is close to 1). Each segment is
the quintic Hermite polynomial of its end values P, P', P''; the unknown knot slopes and
curvatures follow from continuity of P''' and P'''' at the inner knots, plus

    P'' = 0 and P'''' = 0 at both ends

(zero curvature at start and end; these make the spline unique for any N >= 2: it minimizes
the integral of |P'''|^2 among C^2 interpolants with P'' = 0 at the ends; two points give the line).
Its timing along u is in waypoints.py.
"""

from __future__ import annotations

import numpy as np

from wmr_controller.reference.waypoints import SAMPLES_PER_SEGMENT


def quintic_hermite(p0, v0, a0, p1, v1, a1, h):
    """Coefficients b_0..b_5 (shape (m, 6, k)) of p(s) = sum b_j s^j on s in [0, h].

    p, p', p'' equal p0, v0, a0 at s = 0 (exactly: b_0 = p0, b_1 = v0, 2 b_2 = a0) and
    p1, v1, a1 at s = h. Arguments are (m, k) arrays, h is (m,).
    """
    h = np.asarray(h, dtype=float)[:, None]
    dp = p1 - p0
    c3 = 10.0 * dp - h * (6.0 * v0 + 4.0 * v1) - h * h * (1.5 * a0 - 0.5 * a1)
    c4 = -15.0 * dp + h * (8.0 * v0 + 7.0 * v1) + h * h * (1.5 * a0 - a1)
    c5 = 6.0 * dp - 3.0 * h * (v0 + v1) - 0.5 * h * h * (a0 - a1)
    return np.stack([p0, v0, 0.5 * a0, c3 / h**3, c4 / h**4, c5 / h**5], axis=1)


def quintic_derivatives(b, s):
    """p, p', p'', p''' of the quintics b (n, 6, k) at local parameters s (n,), by Horner."""
    s = s[:, None]
    b0, b1, b2, b3, b4, b5 = (b[:, j] for j in range(6))
    p = ((((b5 * s + b4) * s + b3) * s + b2) * s + b1) * s + b0
    d1 = (((5.0 * b5 * s + 4.0 * b4) * s + 3.0 * b3) * s + 2.0 * b2) * s + b1
    d2 = ((20.0 * b5 * s + 12.0 * b4) * s + 6.0 * b3) * s + 2.0 * b2
    d3 = (60.0 * b5 * s + 24.0 * b4) * s + 6.0 * b3
    return p, d1, d2, d3


class QuinticSpline:
    """C^4 interpolating quintic spline P(u) through points (N, 2), u = chord length."""

    def __init__(self, points):
        points = np.asarray(points, dtype=float)
        h = np.linalg.norm(np.diff(points, axis=0), axis=1)
        self.knots = np.concatenate([[0.0], np.cumsum(h)])
        self.length = float(self.knots[-1])
        v, a = _solve_slopes(points, h)
        self.coeffs = quintic_hermite(points[:-1], v[:-1], a[:-1], points[1:], v[1:], a[1:], h)

    def __call__(self, u):
        """P, P', P'', P''' at u (n,), each (n, 2); u is clipped to [0, length]."""
        u = np.clip(u, 0.0, self.length)
        k = np.clip(np.searchsorted(self.knots, u, side="right") - 1, 0, len(self.knots) - 2)
        return quintic_derivatives(self.coeffs[k], u - self.knots[k])

    def dense_parameters(self, per_segment=SAMPLES_PER_SEGMENT):
        """per_segment equally spaced u in each segment, plus the end."""
        s = np.arange(per_segment) / per_segment
        u = self.knots[:-1, None] + np.diff(self.knots)[:, None] * s
        return np.append(u.ravel(), self.length)


def _solve_slopes(points, h):
    """Knot slopes v_k and curvatures a_k (each (N, 2)) of the spline; see the module doc.

    On a segment of length h with chord dp, in u:
        P'''  at start/end = (60 dp - h (36 v0 + 24 v1) - h^2 (9 a0 - 3 a1)) / h^3 and
                             (60 dp - h (24 v0 + 36 v1) - h^2 (3 a0 - 9 a1)) / h^3,
        P'''' at start/end = (-360 dp + h (192 v0 + 168 v1) + h^2 (36 a0 - 24 a1)) / h^4 and
                             ( 360 dp - h (168 v0 + 192 v1) - h^2 (24 a0 - 36 a1)) / h^4.
    Knot k's two equations (P''', P'''' continuity, scaled by hm^2 and hm^3 for the local mean
    length hm; at the ends P'' = 0 and P'''' = 0) couple x_k = (v_k, a_k) to its neighbours:
    L_k x_{k-1} + D_k x_k + U_k x_{k+1} = r_k, solved by block elimination in O(N), no LAPACK
    (whose first call and thread start-up can cost more than this whole fit).
    """
    n = len(points)
    dp = np.diff(points, axis=0)
    L, D, U, r = (np.zeros((n, 2, 2)) for _ in range(4))
    hl, hr = h[:-1], h[1:]
    hm = 0.5 * (hl + hr)
    k = slice(1, n - 1)
    q2, q3 = hm**2, hm**3
    L[k, 0] = np.stack([-24.0 * q2 / hl**2, -3.0 * q2 / hl], 1)
    D[k, 0] = np.stack([36.0 * q2 * (1 / hr**2 - 1 / hl**2), 9.0 * q2 * (1 / hl + 1 / hr)], 1)
    U[k, 0] = np.stack([24.0 * q2 / hr**2, -3.0 * q2 / hr], 1)
    r[k, 0] = 60.0 * q2[:, None] * (dp[1:] / hr[:, None] ** 3 - dp[:-1] / hl[:, None] ** 3)
    L[k, 1] = np.stack([-168.0 * q3 / hl**3, -24.0 * q3 / hl**2], 1)
    D[k, 1] = np.stack(
        [-192.0 * q3 * (1 / hl**3 + 1 / hr**3), 36.0 * q3 * (1 / hl**2 - 1 / hr**2)], 1
    )
    U[k, 1] = np.stack([-168.0 * q3 / hr**3, 24.0 * q3 / hr**2], 1)
    r[k, 1] = -360.0 * q3[:, None] * (dp[:-1] / hl[:, None] ** 4 + dp[1:] / hr[:, None] ** 4)
    D[0, 0] = D[-1, 0] = [0.0, 1.0]  # P'' = 0 at both ends
    D[0, 1], U[0, 1] = [192.0, 36.0 * h[0]], [168.0, -24.0 * h[0]]
    r[0, 1] = 360.0 * dp[0] / h[0]
    L[-1, 1], D[-1, 1] = [-168.0, -24.0 * h[-1]], [-192.0, 36.0 * h[-1]]
    r[-1, 1] = -360.0 * dp[-1] / h[-1]
    inv = [_inv2(D[0])]  # block Thomas: forward elimination ...
    for i in range(1, n):
        W = L[i] @ inv[-1]
        D[i] -= W @ U[i - 1]
        r[i] -= W @ r[i - 1]
        inv.append(_inv2(D[i]))
    x = np.zeros((n, 2, 2))
    x[-1] = inv[-1] @ r[-1]
    for i in range(n - 2, -1, -1):  # ... and back substitution
        x[i] = inv[i] @ (r[i] - U[i] @ x[i + 1])
    return x[:, 0], x[:, 1]


def _inv2(m):
    (a, b), (c, d) = m
    return np.array([[d, -b], [-c, a]]) / (a * d - b * c)
