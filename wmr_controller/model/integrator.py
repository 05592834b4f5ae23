"""Fixed-step RK4 with zero-order-hold input for the reduced (v, omega) dynamics.

State ``RobotState`` = pose of the CG [x_c, y_c, theta], twist [v, omega] and the two wheel
angles. Positions follow dq = S(q) nu, so the lateral-slip constraint A(q) dq = 0 holds at every
state to rounding (not just to the integration error), whatever the step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import double
from wmr_controller.model.dynamics import DiffDriveModel

# The RK4 step of every simulated plant: plant_sim's parameter, a scenario's key, tune's and
# sweep's option (default: the scenario's). One range and default for all of them.
INTEGRATION_STEP = double("integration_step", 0.001, "RK4 step of the plant", "s", 1e-6, 0.1)


@dataclass
class RobotState:
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    v: float = 0.0
    omega: float = 0.0
    phi_left: float = 0.0
    phi_right: float = 0.0

    def as_tuple(self):
        return (self.x, self.y, self.theta, self.v, self.omega, self.phi_left, self.phi_right)

    @classmethod
    def from_tuple(cls, values) -> RobotState:
        return cls(*(float(v) for v in values))

    def check_finite(self):
        for name, value in zip(_STATE_NAMES, self.as_tuple(), strict=True):
            if not math.isfinite(value):
                raise ConfigError(f"state.{name}: must be finite, got {value!r}")


_STATE_NAMES = ("x", "y", "theta", "v", "omega", "phi_left", "phi_right")


def rk4_step_scalar(model: DiffDriveModel, state, tau_l, tau_r, h, g_d=(0.0, 0.0)):
    """One RK4 step of length h with [tau_l, tau_r] and g_d = S^T tau_d held (ZOH), for one
    robot with floats, unrolled (test/model/rk4_reference.py holds the textbook RK4 over the
    model's reduced_acceleration that it is tested against)."""
    return rk4_steps_scalar(model, state, tau_l, tau_r, h, 1, g_d)


def rk4_steps_scalar(model: DiffDriveModel, state, tau_l, tau_r, h, n, g_d=(0.0, 0.0)):
    """``n`` RK4 steps of length h with [tau_l, tau_r] and g_d held: the same arithmetic as n
    calls of ``rk4_step_scalar`` (bit for bit), the model's constants read once.

    Only theta, v and omega enter the derivative; x, y and the wheel angles are quadratures.
    """
    x, y, th, v, w, pl, pr = state
    d, b, r = model.d, model.b, model.r
    md, fw = model.m * d, model.f_wheel
    force = (tau_l + tau_r) / r - g_d[0]
    moment = b * (tau_r - tau_l) / r - g_d[1]
    inv_m, inv_i, fb2 = 1.0 / model.reduced_mass, 1.0 / model.reduced_inertia, fw * b * b
    cos, sin = math.cos, math.sin
    hh = 0.5 * h
    h6 = h / 6.0
    for _ in range(n):
        # stage 1
        c1, s1 = cos(th), sin(th)
        a1 = (md * w * w + force - fw * v) * inv_m
        e1 = (moment - fb2 * w - md * w * v) * inv_i
        v2, w2, th2 = v + hh * a1, w + hh * e1, th + hh * w
        c2, s2 = cos(th2), sin(th2)
        a2 = (md * w2 * w2 + force - fw * v2) * inv_m
        e2 = (moment - fb2 * w2 - md * w2 * v2) * inv_i
        v3, w3, th3 = v + hh * a2, w + hh * e2, th + hh * w2
        c3, s3 = cos(th3), sin(th3)
        a3 = (md * w3 * w3 + force - fw * v3) * inv_m
        e3 = (moment - fb2 * w3 - md * w3 * v3) * inv_i
        v4, w4, th4 = v + h * a3, w + h * e3, th + h * w3
        c4, s4 = cos(th4), sin(th4)
        a4 = (md * w4 * w4 + force - fw * v4) * inv_m
        e4 = (moment - fb2 * w4 - md * w4 * v4) * inv_i
        dx = (
            (v * c1 - d * w * s1)
            + 2.0 * (v2 * c2 - d * w2 * s2)
            + 2.0 * (v3 * c3 - d * w3 * s3)
            + (v4 * c4 - d * w4 * s4)
        )
        dy = (
            (v * s1 + d * w * c1)
            + 2.0 * (v2 * s2 + d * w2 * c2)
            + 2.0 * (v3 * s3 + d * w3 * c3)
            + (v4 * s4 + d * w4 * c4)
        )
        sv = v + 2.0 * v2 + 2.0 * v3 + v4
        sw = w + 2.0 * w2 + 2.0 * w3 + w4
        x, y, th, v, w, pl, pr = (
            x + h6 * dx,
            y + h6 * dy,
            th + h6 * sw,
            v + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            w + h6 * (e1 + 2.0 * e2 + 2.0 * e3 + e4),
            pl + h6 * (sv - b * sw) / r,
            pr + h6 * (sv + b * sw) / r,
        )
    return (x, y, th, v, w, pl, pr)


class Plant:
    """A single simulated robot: holds the state, applies the motor limit, steps with RK4."""

    def __init__(
        self,
        model: DiffDriveModel,
        state: RobotState | None = None,
        integration_step: float = 0.001,
    ):
        if not (integration_step > 0.0 and math.isfinite(integration_step)):
            raise ConfigError(f"integration_step: must be > 0, got {integration_step!r}")
        self.model = model
        self.integration_step = float(integration_step)
        state = state or RobotState()
        state.check_finite()
        self._s = state.as_tuple()
        self.disturbance = (0.0, 0.0, 0.0)  # tau_d = [f_x, f_y, m_z], eq. 1 second form

    @property
    def state(self) -> RobotState:
        return RobotState.from_tuple(self._s)

    @property
    def values(self) -> tuple[float, ...]:
        """The state as RobotState.as_tuple() gives it, without building a RobotState."""
        return self._s

    @state.setter
    def state(self, value: RobotState):
        value.check_finite()
        self._s = value.as_tuple()

    def advance(self, tau_left: float, tau_right: float, duration: float) -> None:
        """Hold [tau_left, tau_right] (saturated at max_wheel_torque) for ``duration`` seconds,
        in n = round(duration / integration_step) equal RK4 steps."""
        if not (math.isfinite(tau_left) and math.isfinite(tau_right)):
            raise ConfigError(f"wheel torque: must be finite, got {[tau_left, tau_right]!r}")
        tl, tr = self.model.saturate(tau_left, tau_right)
        n = max(1, round(duration / self.integration_step))
        h = duration / n
        if not any(self.disturbance):  # g_d = 0, as the offline loop takes it (sim/closed_loop)
            self._s = rk4_steps_scalar(self.model, self._s, tl, tr, h, n)
            return
        s = self._s
        for _ in range(n):
            g = self.model.projected_disturbance(s[2], self.disturbance)
            s = rk4_step_scalar(self.model, s, tl, tr, h, g)
        self._s = s
