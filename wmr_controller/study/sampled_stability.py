"""Stability of the sampled ("digital") PD computed-torque loop, eq. 7, in closed form.

With an exact model, computed torque turns every admissible error coordinate into a double
integrator driven by the held feedback (eqs. 3-5, 7):

    e''(t) = -u_k  on  [t_k, t_k + T),      u_k = kp e_j + kv de_j,

with j = k (the command computed at t_k is applied at once: zero-order hold, what
``simulation.simulate`` and the ROS lockstep do) or j = k - 1 (one sample of computation delay).
Writing a = kp T^2 / 2 and b = kv T:

* no delay, state [e, de]:
      A = [[1 - a, T - b T / 2], [-kp T, 1 - b]],   z^2 - (2 - a - b) z + (1 - b + a)
  Jury: P(1) = 2a > 0, P(-1) = 4 - 2b > 0, |P(0)| < 1  <=>  kp > 0 and kp T / 2 < kv < 2 / T.
* one-sample delay, state [e, de, u_{k-1}]:
      A = [[1, T, -T^2/2], [0, 1, -T], [kp, kv, 0]],   z^3 - 2 z^2 + (1 + a + b) z + (a - b)
  Jury: P(1) = 2a > 0, -P(-1) = 4 + 2b > 0, |a - b| < 1, 1 - (a - b)^2 > |1 + 3a - b|;
  the last one is binding and implies the others:  kp > 0 and (b - a)^2 < b - 3a, i.e.
      kp < (2 kv T - 3 + sqrt(9 - 8 kv T)) / T^2       (needs kv T < 1)
      (1 + 2a - sqrt(1 - 8a)) / 2 < kv T < (1 + 2a + sqrt(1 - 8a)) / 2   (needs a < 1/8).
  For small T: kp < 2 kv / (3 T) and kv < 1 / T, a third and a half of the no-delay limits.
"""

from __future__ import annotations

import math

import numpy as np

from wmr_controller.common.errors import ConfigError


def _check(kp, kv, period):
    for name, value in (("kp", kp), ("kv", kv)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ConfigError(f"{name}: must be finite and >= 0, got {value!r}")
    if not (math.isfinite(period) and period > 0.0):
        raise ConfigError(f"sample_period: must be > 0, got {period!r}")


def closed_loop_matrix(kp: float, kv: float, period: float, delay: bool = False) -> np.ndarray:
    """The sampled error map x_{k+1} = A x_k (2x2 without delay, 3x3 with one sample)."""
    _check(kp, kv, period)
    T = period
    if not delay:
        return np.array([[1.0 - kp * T * T / 2.0, T - kv * T * T / 2.0], [-kp * T, 1.0 - kv * T]])
    return np.array([[1.0, T, -T * T / 2.0], [0.0, 1.0, -T], [kp, kv, 0.0]])


def characteristic_polynomial(kp, kv, period, delay=False) -> np.ndarray:
    """Coefficients, highest power first, of det(z I - A) from the closed forms above."""
    _check(kp, kv, period)
    a, b = kp * period**2 / 2.0, kv * period
    if not delay:
        return np.array([1.0, -(2.0 - a - b), 1.0 - b + a])
    return np.array([1.0, -2.0, 1.0 + a + b, a - b])


def spectral_radius(kp, kv, period, delay=False) -> float:
    """Largest |eigenvalue| of the closed-loop matrix: < 1 stable, 1 marginal."""
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(kp, kv, period, delay)))))


def jury_stable(kp, kv, period, delay=False) -> bool:
    """The closed-form (Jury) conditions of the module docstring."""
    _check(kp, kv, period)
    a, b = kp * period**2 / 2.0, kv * period
    if kp <= 0.0:
        return False  # a double pole at z = 1 (kp = 0): not asymptotically stable
    if not delay:
        return kp * period / 2.0 < kv < 2.0 / period
    return (b - a) ** 2 < b - 3.0 * a


def kp_limit(kv, period, delay=False) -> float:
    """Largest stable kp for this kv and T (0.0 if no kp > 0 is stable)."""
    _check(0.0, kv, period)
    b = kv * period
    if not delay:
        return 2.0 * kv / period if b < 2.0 else 0.0
    if b >= 1.0:
        return 0.0
    return (2.0 * b - 3.0 + math.sqrt(9.0 - 8.0 * b)) / period**2


def kv_limits(kp, period, delay=False) -> tuple[float, float]:
    """The open interval (kv_min, kv_max) of stable kv for this kp > 0 and T, or (nan, nan)."""
    _check(kp, 0.0, period)
    a = kp * period**2 / 2.0
    if kp <= 0.0:
        return (math.nan, math.nan)
    if not delay:
        low, high = kp * period / 2.0, 2.0 / period
        return (low, high) if low < high else (math.nan, math.nan)
    if a >= 1.0 / 8.0:
        return (math.nan, math.nan)
    root = math.sqrt(1.0 - 8.0 * a)
    return ((1.0 + 2.0 * a - root) / (2.0 * period), (1.0 + 2.0 * a + root) / (2.0 * period))


def zoh_discretization(kp, kv, period, delay=False) -> np.ndarray:
    """A second formulation of closed_loop_matrix: the exact ZOH discretization of
    d/dt [e, de, u] = [[0, 1, 0], [0, 0, -1], [0, 0, 0]] [e, de, u] by the matrix exponential,
    closed with u = kp e + kv de sampled at t_k (no delay) or t_{k-1} (delay)."""
    from scipy.linalg import expm  # noqa: PLC0415 - only this check needs scipy

    _check(kp, kv, period)
    continuous = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0]])
    phi = expm(continuous * period)  # [e, de, u] -> one period later, u held
    plant, gamma = phi[:2, :2], phi[:2, 2:]
    gain = np.array([[kp, kv]])
    if not delay:
        return plant + gamma @ gain
    return np.block([[plant, gamma], [gain, np.zeros((1, 1))]])
