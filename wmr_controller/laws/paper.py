"""The paper's computed-torque laws (eqs. 4-7) as plain objects with explicit state.

Every law forms the generalized force of eq. 4,

    tau3 = M(q) (d2q_d + u_fb) + N(q, dq),                                          # eq. 4

with u_fb = Kv de + Kp e (PD, eq. 5), + Ki int(e) (PID, eq. 6), or the PD evaluated only at
t = kT and held (digital, eq. 7), using the *controller's* model (its own parameter values).
e = q_d - q (eq. 2); the heading component is wrapped to (-pi, pi].

Two motors, three coordinates: tau3 is mapped to the wheels by projecting onto the admissible
motions, tau_w = (S^T B)^-1 S^T tau3. This is the only mapping under which the robot's own
dynamics S^T (M d2q + N) = S^T B tau_w reproduce S^T M (d2q_d + u_fb - d2q) = 0: the error
dynamics de2 + Kv de + Kp e = 0 hold along the two admissible directions S(q), and nothing can
be imposed along the constrained one (sideways). Wheel torques are saturated per wheel at
``max_wheel_torque``.
"""

from __future__ import annotations

from wmr_controller.common.angles import wrap_angle
from wmr_controller.common.constants import DEFAULT_SAMPLE_PERIOD
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import positive, require_finite
from wmr_controller.laws.base import ControlOutput, Gains, LawSpec
from wmr_controller.model.dynamics import DiffDriveModel


class PdComputedTorque(LawSpec):
    """PD computed torque, eq. 5: tau3 = M (d2q_d + Kv de + Kp e) + N."""

    name = "pd_ct"
    gain_terms = ("kp", "kv")

    def __init__(self, model: DiffDriveModel, gains: Gains, sample_period: float | None = None):
        self.model = model
        self.gains = gains
        # None: continuous (evaluated at every integration step offline); else sampled at kT.
        self.sample_period = (
            None if sample_period is None else positive(sample_period, "sample_period")
        )

    def reset(self) -> None:
        """Forget internal state (integrators); called when control resumes after a fault."""

    def feedback(self, e, de, dt):
        kp, kv = self.gains.kp, self.gains.kv
        return (
            kv[0] * de[0] + kp[0] * e[0],
            kv[1] * de[1] + kp[1] * e[1],
            kv[2] * de[2] + kp[2] * e[2],
        )

    def compute(self, q, dq, q_d, dq_d, d2q_d, dt: float = 0.0) -> ControlOutput:
        """One evaluation. q, dq: measured pose/velocity of the CG; q_d...: reference at the
        same instant; dt: time since the previous evaluation (integrating laws use it)."""
        for name, vec in (("q", q), ("dq", dq), ("q_d", q_d), ("dq_d", dq_d), ("d2q_d", d2q_d)):
            require_finite(name, vec)
        e = (q_d[0] - q[0], q_d[1] - q[1], wrap_angle(q_d[2] - q[2]))
        de = (dq_d[0] - dq[0], dq_d[1] - dq[1], dq_d[2] - dq[2])
        fb = self.feedback(e, de, dt)
        accel = (d2q_d[0] + fb[0], d2q_d[1] + fb[1], d2q_d[2] + fb[2])
        model = self.model
        tau3 = model.generalized_force(q, dq, accel)
        tl, tr = model.wheel_torques(q[2], tau3)
        sl, sr = model.saturate(tl, tr)
        saturated = sl != tl or sr != tr
        self.after_output(e, saturated, dt)
        return ControlOutput((sl, sr), tau3, e, de, saturated)

    def after_output(self, e, saturated: bool, dt: float) -> None:
        """Hook for laws with state (anti-windup needs to know the output saturated)."""


class PidComputedTorque(PdComputedTorque):
    """PID computed torque, eq. 6: adds Ki int(e) dt, with conditional-integration anti-windup.

    The integral is advanced by e dt at each evaluation (rectangle rule). While the wheel
    torques saturate, an axis whose error would grow its integral further does not integrate,
    and each axis' integral is bounded by ``integral_limit`` [m s or rad s] when given.
    """

    name = "pid_ct"
    gain_terms = ("kp", "kv", "ki")
    takes_integral_limit = True

    def __init__(self, model, gains, sample_period=None, integral_limit: float | None = None):
        super().__init__(model, gains, sample_period)
        if integral_limit is not None:
            integral_limit = positive(integral_limit, "integral_limit")
        self.integral_limit = integral_limit
        self.integral = [0.0, 0.0, 0.0]
        self._last_step = [0.0, 0.0, 0.0]

    def reset(self) -> None:
        self.integral = [0.0, 0.0, 0.0]

    def feedback(self, e, de, dt):
        lim = self.integral_limit
        integral = self.integral
        steps = []
        for i in range(3):
            old = integral[i]
            new = old + e[i] * dt
            if lim is not None:
                new = min(max(new, -lim), lim)
            integral[i] = new
            steps.append(new - old)
        self._last_step = steps
        fb = super().feedback(e, de, dt)
        ki = self.gains.ki
        return (
            fb[0] + ki[0] * integral[0],
            fb[1] + ki[1] * integral[1],
            fb[2] + ki[2] * integral[2],
        )

    def after_output(self, e, saturated, dt):
        if not saturated:
            return
        for i in range(3):  # undo this step's integration where it winds up
            if self._last_step[i] * self.integral[i] > 0.0:
                self.integral[i] -= self._last_step[i]


class PdDigitalComputedTorque(PdComputedTorque):
    """Sampled PD computed torque, eq. 7: evaluated at t = kT only, held in between."""

    name = "pd_digital"
    default_sample_period = DEFAULT_SAMPLE_PERIOD

    def __init__(self, model, gains, sample_period: float = DEFAULT_SAMPLE_PERIOD):
        if sample_period is None:
            raise ConfigError("sample_period: the digital law needs a sample period")
        super().__init__(model, gains, sample_period)
