"""The paper's computed-torque laws (eqs. 4-7) for N robots at once, one numpy array per number.

The same equations as ``wmr_controller.laws``, written for arrays of shape (N,): candidate i
has its own gains ``kp[i], kv[i], ki[i]`` (arrays (N, 3), columns x, y, theta) and possibly its
own controller model (a ``DiffDriveModel`` whose parameters are (N,) arrays, see
``model.dynamics.batch_model``; a scalar model is shared by all). ``test/sim/test_batch.py``
checks this second formulation against the scalar laws in closed loop.

    tau3 = M(q) (d2q_d + u_fb) + N(q, dq)                                           # eq. 4
    u_fb = Kv de + Kp e  (eq. 5, and eq. 7 sampled at t = kT),  + Ki int(e)  (eq. 6)
    tau_w = (S^T B)^-1 S^T tau3, saturated per wheel at max_wheel_torque

``compute`` takes q, dq as tuples of 3 arrays (N,) and the reference q_d, dq_d, d2q_d as tuples
of 3 floats (or arrays) and returns a ``BatchOutput``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from wmr_controller.common.angles import wrap_angles
from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError
from wmr_controller.model.dynamics import batch_model

TWO_PI = 2.0 * math.pi


class BatchOutput(NamedTuple):
    tau_left: np.ndarray  # (N,) N m, after the controller's saturation
    tau_right: np.ndarray
    tau3: tuple  # 3 x (N,) generalized force of eq. 4
    error: tuple  # 3 x (N,) e = q_d - q, heading wrapped to (-pi, pi]
    saturated: np.ndarray  # (N,) bool


def gain_columns(values, name: str, n: int | None = None) -> tuple:
    """(x, y, theta) columns of an (N, 3) gain array (or a length-3 sequence), finite, >= 0."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3 or (n is not None and arr.shape[0] not in (1, n)):
        raise ConfigError(f"{name}: expected shape (N, 3) or (3,), got {np.shape(values)}")
    for i, axis in enumerate(AXES):
        col = arr[:, i]
        if not np.all(np.isfinite(col)):
            raise ConfigError(f"{name}.{axis}: must be finite")
        if np.any(col < 0.0):
            raise ConfigError(f"{name}.{axis}: must be >= 0.0, got {col.min()!r}")
    return tuple(np.ascontiguousarray(arr[:, i]) for i in range(3))


class BatchPdComputedTorque:
    """PD computed torque, eq. 5 (eq. 7 when sampled), for N candidates."""

    name = "pd_ct"
    uses_ki = False

    def __init__(self, model, kp, kv, sample_period: float | None = None):
        self.model = model
        self.kp = gain_columns(kp, "gains.kp")
        n = len(self.kp[0])
        self.kv = gain_columns(kv, "gains.kv", n)
        if sample_period is not None and not (sample_period > 0.0 and math.isfinite(sample_period)):
            raise ConfigError(f"sample_period: must be > 0, got {sample_period!r}")
        self.sample_period = sample_period

    @property
    def robots(self) -> int:
        """N, the robots (candidates) this law is evaluated for."""
        return len(self.kp[0])

    def reset(self) -> None:
        """No state to forget."""

    def feedback(self, e, de, dt):
        kp, kv = self.kp, self.kv
        return tuple(kv[i] * de[i] + kp[i] * e[i] for i in range(3))

    def compute(self, q, dq, q_d, dq_d, d2q_d, dt: float = 0.0) -> BatchOutput:
        e = (q_d[0] - q[0], q_d[1] - q[1], wrap_angles(q_d[2] - q[2]))
        de = (dq_d[0] - dq[0], dq_d[1] - dq[1], dq_d[2] - dq[2])
        fb = self.feedback(e, de, dt)
        accel = (d2q_d[0] + fb[0], d2q_d[1] + fb[1], d2q_d[2] + fb[2])
        c, s = np.cos(q[2]), np.sin(q[2])
        tau3 = self.model.generalized_force_at(c, s, dq, accel)  # eq. 4, the model's own
        tl, tr = self.model.wheel_torques_at(c, s, tau3)
        lim = self.model.max_wheel_torque
        sl, sr = np.clip(tl, -lim, lim), np.clip(tr, -lim, lim)
        saturated = (sl != tl) | (sr != tr)
        self.after_output(saturated)
        return BatchOutput(sl, sr, tau3, e, saturated)

    def after_output(self, saturated) -> None:
        """Hook for laws with state."""


class BatchPidComputedTorque(BatchPdComputedTorque):
    """PID computed torque, eq. 6, with the scalar law's conditional-integration anti-windup."""

    name = "pid_ct"
    uses_ki = True

    def __init__(self, model, kp, kv, ki, sample_period=None, integral_limit=None):
        super().__init__(model, kp, kv, sample_period)
        self.ki = gain_columns(ki, "gains.ki", len(self.kp[0]))
        if integral_limit is not None and not (integral_limit > 0.0):
            raise ConfigError(f"integral_limit: must be > 0, got {integral_limit!r}")
        self.integral_limit = integral_limit
        self.reset()

    def reset(self) -> None:
        self.integral = [0.0, 0.0, 0.0]
        self._last_step = [0.0, 0.0, 0.0]

    def feedback(self, e, de, dt):
        lim = self.integral_limit
        for i in range(3):
            old = self.integral[i]
            new = old + e[i] * dt
            if lim is not None:
                new = np.clip(new, -lim, lim)
            self.integral[i] = new
            self._last_step[i] = new - old
        fb = super().feedback(e, de, dt)
        return tuple(fb[i] + self.ki[i] * self.integral[i] for i in range(3))

    def after_output(self, saturated):
        if not np.any(saturated):
            return
        for i in range(3):  # undo this step's integration where it winds up
            step, value = self._last_step[i], self.integral[i]
            self.integral[i] = np.where(saturated & (step * value > 0.0), value - step, value)


class BatchPdDigitalComputedTorque(BatchPdComputedTorque):
    """Sampled PD computed torque, eq. 7: evaluated at t = kT only, held in between."""

    name = "pd_digital"

    def __init__(self, model, kp, kv, sample_period: float = 0.02):
        if sample_period is None:
            raise ConfigError("sample_period: the digital law needs a sample period")
        super().__init__(model, kp, kv, sample_period)


BATCH_FORMS = {
    "pd_ct": BatchPdComputedTorque,
    "pid_ct": BatchPidComputedTorque,
    "pd_digital": BatchPdDigitalComputedTorque,
}


def make_batch_law(kind, model, kp, kv, ki=None, sample_period=None, integral_limit=None):
    """A batch law of the paper's by name; ki and integral_limit only for laws that integrate
    (laws/batch_forms.py builds every law's batched form from its mapping)."""
    cls = BATCH_FORMS.get(kind)
    if cls is None:
        raise ConfigError(f"controller.type: {kind!r} has no batch form")
    if cls.uses_ki:
        ki = np.zeros_like(np.asarray(kp, dtype=float)) if ki is None else ki
        return cls(model, kp, kv, ki, sample_period, integral_limit)
    if sample_period is None and cls is BatchPdDigitalComputedTorque:
        return cls(model, kp, kv)
    return cls(model, kp, kv, sample_period)


def batch_from_laws(law_list):
    """One batch law equivalent to a list of scalar laws of one type (each with its own gains
    and controller model); for tests and for comparing given gains side by side."""
    kinds = {law.name for law in law_list}
    if len(kinds) != 1:
        raise ConfigError(f"controller.type: expected one law type, got {sorted(kinds)}")
    first = law_list[0]
    for attr in ("sample_period", "integral_limit"):
        if len({getattr(law, attr, None) for law in law_list}) != 1:
            raise ConfigError(f"controller.{attr}: the laws differ in it")
    model = batch_model([law.model.params for law in law_list])
    gains = [law.gains for law in law_list]
    return make_batch_law(
        first.name,
        model,
        [g.kp for g in gains],
        [g.kv for g in gains],
        [g.ki for g in gains],
        first.sample_period,
        getattr(first, "integral_limit", None),
    )
