"""The textbook RK4 over the model's own reduced dynamics, for floats or numpy arrays: a second
formulation the plant's unrolled ``rk4_step_scalar`` is tested (and benchmarked) against, and
the N-robot plant built on it."""

from __future__ import annotations

import math

import numpy as np

from wmr_controller.common.errors import ConfigError
from wmr_controller.model.dynamics import DiffDriveModel


def _derivative(model: DiffDriveModel, s, tau_l, tau_r, g1, g2, sin, cos):
    """d(state)/dt as a tuple. Arithmetic only (plus sin/cos): floats or numpy arrays."""
    _, _, th, v, w, _, _ = s
    c, sn = cos(th), sin(th)
    dv, dw = model.reduced_acceleration(v, w, tau_l, tau_r, g1, g2)
    d = model.d
    return (
        v * c - d * w * sn,
        v * sn + d * w * c,
        w,
        dv,
        dw,
        (v - model.b * w) / model.r,
        (v + model.b * w) / model.r,
    )


def rk4_step(
    model: DiffDriveModel, state, tau_l, tau_r, h, g_d=(0.0, 0.0), sin=math.sin, cos=math.cos
):
    """One RK4 step of length h with [tau_l, tau_r] and g_d = S^T tau_d held (ZOH)."""
    g1, g2 = g_d
    k1 = _derivative(model, state, tau_l, tau_r, g1, g2, sin, cos)
    hh = 0.5 * h
    s2 = tuple(a + hh * b for a, b in zip(state, k1, strict=True))
    k2 = _derivative(model, s2, tau_l, tau_r, g1, g2, sin, cos)
    s3 = tuple(a + hh * b for a, b in zip(state, k2, strict=True))
    k3 = _derivative(model, s3, tau_l, tau_r, g1, g2, sin, cos)
    s4 = tuple(a + h * b for a, b in zip(state, k3, strict=True))
    k4 = _derivative(model, s4, tau_l, tau_r, g1, g2, sin, cos)
    h6 = h / 6.0
    return tuple(
        a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        for a, b1, b2, b3, b4 in zip(state, k1, k2, k3, k4, strict=True)
    )


class BatchPlant:
    """N robots advanced at once with numpy, for sweeps and tuning.

    Parameters may differ per robot: pass a ``DiffDriveModel`` built from arrays (see
    ``batch_model``). State arrays have shape (N,).
    """

    def __init__(self, model, states: np.ndarray, integration_step: float):
        states = np.asarray(states, dtype=float)
        if states.ndim != 2 or states.shape[1] != 7:
            raise ConfigError(f"states: expected shape (N, 7), got {states.shape}")
        if not np.all(np.isfinite(states)):
            raise ConfigError("states: must be finite")
        if not (integration_step > 0.0):
            raise ConfigError(f"integration_step: must be > 0, got {integration_step!r}")
        self.model = model
        self.integration_step = float(integration_step)
        self.s = tuple(states[:, i].copy() for i in range(7))

    @property
    def states(self) -> np.ndarray:
        return np.stack(self.s, axis=1)

    def step(self, tau_left, tau_right, g_d=(0.0, 0.0)):
        lim = self.model.max_wheel_torque
        tl = np.clip(tau_left, -lim, lim)
        tr = np.clip(tau_right, -lim, lim)
        self.s = rk4_step(self.model, self.s, tl, tr, self.integration_step, g_d, np.sin, np.cos)
