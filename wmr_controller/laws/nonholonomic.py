"""Computed-torque laws that respect the nonholonomic constraint: ``point_ct``, ``backstepping_ct``.

The paper's laws (laws.py) ask for three accelerations with two motors; along the constrained
(sideways) direction nothing is imposed, so a lateral error is never removed. These laws ask
for what the robot can do: two accelerations [dv, domega] of its reduced (v, omega) dynamics,
chosen so that the pose error still converges. Equation numbers refer to docs/controllers.md.

Both evaluate the model's reduced dynamics backwards (ID), with the *controller's* model:

    tau_l + tau_r = r (m_v dv - m d omega^2 + f v)                                  # (ID1)
    tau_r - tau_l = (r / b) (I_w domega + m d omega v + f b^2 omega)                 # (ID2)

(f = 2 c / r^2, m_v, I_w as in wmr_controller/model/dynamics.py). When a wheel would exceed
``max_wheel_torque`` both torques are scaled by the same factor (SAT), which keeps their ratio
and so the commanded curvature, instead of clipping each. A reference that violates the
constraint (|A(q_d) dq_d| > feasibility_tol) is replaced by its nearest feasible one
(feasible_reference.py) from then on; ``infeasible_reference_seen`` records it. The reported
error is e = q_d - q against the reference as given, like the paper's laws.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

from wmr_controller.common.angles import wrap_angle
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import positive, require_finite
from wmr_controller.common.params import ParamSpec, double
from wmr_controller.laws.base import ControlOutput, Gains, LawSpec, check_setting
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.reference.feasibility import NearestFeasibleReference, is_feasible

RESYNC_HEADING = 1e-4  # rad: projected and given heading this close: use the reference again


def scale_to_limit(tau_left, tau_right, limit) -> tuple[float, float, bool]:
    """Both torques times min(1, limit / max |tau|): ratio (curvature) kept (SAT)."""
    peak = max(abs(tau_left), abs(tau_right))
    if peak <= limit:
        return tau_left, tau_right, False
    k = limit / peak  # the products can round 1 ulp past the limit: clip that ulp
    return min(max(tau_left * k, -limit), limit), min(max(tau_right * k, -limit), limit), True


BASE_SETTINGS = (
    double(
        "feasibility_tol",
        1e-3,
        "Lateral axle speed |A(q_d) dq_d| above which the reference is projected",
        "m/s",
        1e-9,
        10.0,
    ),
    double(
        "hold_speed",
        1e-3,
        "CG on the axle: below this reference speed the projected heading is held",
        "m/s",
        0.0,
        10.0,
    ),
)


class NonholonomicComputedTorque(LawSpec):
    """Shared part: settings, reference projection, inverse dynamics, saturation.

    Subclasses implement ``accelerations(q, v, omega, ref, dt) -> (dv, domega)``.
    """

    name = ""
    settings: tuple[ParamSpec, ...] = BASE_SETTINGS

    def __init__(self, model: DiffDriveModel, sample_period=None, where="controller", **values):
        self.model = model
        if sample_period is not None:
            sample_period = positive(sample_period, f"{where}.sample_period")
        self.sample_period = sample_period
        for st in self.settings:
            setattr(self, st.name, check_setting(st, values.pop(st.name, st.default_value), where))
        if values:
            raise ConfigError(f"{where}.{sorted(values)[0]}: unknown setting")
        if not (model.d >= 0.0):
            raise ConfigError(
                f"{where}.robot.cg_offset: {self.name} needs the CG on or ahead of the axle "
                f"(>= 0), got {model.d!r}"
            )
        self.projector = NearestFeasibleReference(model.d, self.hold_speed)
        self.reset()

    def reset(self) -> None:
        """Forget internal state: projection, integrators, the infeasibility record."""
        self.projector.reset()
        self.projecting = False
        self.infeasible_reference_seen = False  # since construction or the last reset
        self.reference_infeasible = False  # at the last sample

    def reference(self, q_d, dq_d, d2q_d, dt):
        """The reference to track: the given one, or its projection once it was infeasible."""
        d = self.axle_offset()
        self.projector.cg_offset = max(d, 0.0)  # adaptive_ct's d moves with its estimate
        feasible = is_feasible(q_d, dq_d, d, self.feasibility_tol)
        self.reference_infeasible = not feasible
        if not feasible:
            self.infeasible_reference_seen = self.projecting = True
        if not self.projecting:
            self.projector.sync(q_d, dq_d, d2q_d)
            return q_d, dq_d, d2q_d
        ref = self.projector(q_d, dq_d, d2q_d, dt)
        if feasible and abs(wrap_angle(q_d[2] - ref[0][2])) < RESYNC_HEADING:
            self.projecting = False  # feasible again and joined: back to it, continuously
            self.projector.sync(q_d, dq_d, d2q_d)
            return q_d, dq_d, d2q_d
        return ref

    def compute(self, q, dq, q_d, dq_d, d2q_d, dt: float = 0.0) -> ControlOutput:
        """One evaluation, same inputs as the paper's laws: q, dq of the CG (dq = S(q) nu),
        the reference at the same instant, dt the time since the previous evaluation."""
        for name, vec in (("q", q), ("dq", dq), ("q_d", q_d), ("dq_d", dq_d), ("d2q_d", d2q_d)):
            require_finite(name, vec)
        ref = self.reference(q_d, dq_d, d2q_d, dt)
        model = self.model
        c, s = math.cos(q[2]), math.sin(q[2])
        v, omega = c * dq[0] + s * dq[1], dq[2]
        dv, domega = self.accelerations(q, v, omega, ref, dt)
        tl, tr = self.inverse_dynamics(v, omega, dv, domega)  # (ID1), (ID2)
        tl, tr, saturated = scale_to_limit(tl, tr, model.max_wheel_torque)
        self.torques_out(tl, tr)
        self.after_output(saturated)
        tau3 = model.input_force_at(c, s, tl, tr)  # B(q) tau: the generalized force applied
        e = (q_d[0] - q[0], q_d[1] - q[1], wrap_angle(q_d[2] - q[2]))
        de = (dq_d[0] - dq[0], dq_d[1] - dq[1], dq_d[2] - dq[2])
        return ControlOutput((tl, tr), tau3, e, de, saturated)

    def accelerations(self, q, v, omega, ref, dt):
        raise NotImplementedError

    def axle_offset(self) -> float:
        """d: how far the CG (the pose's point) lies ahead of the axle point the law steers."""
        return self.model.d

    def inverse_dynamics(self, v, omega, dv, domega):
        """The wheel torques for [dv, domega] (ID1, ID2) with the controller's model."""
        return self.model.inverse_reduced_dynamics(v, omega, dv, domega)

    def torques_out(self, tau_left: float, tau_right: float) -> None:
        """Hook: the torques this sample commands (held until the next)."""

    def after_output(self, saturated: bool) -> None:
        """Hook for anti-windup."""


class PointComputedTorque(NonholonomicComputedTorque):
    """Input-output linearization of a point P ``lookahead`` ahead of the axle midpoint
    (Yun & Yamamoto 1993; Sarkar, Yun & Kumar 1994), PD or PID on P's x, y error.

    The x and y entries of kp, kv, ki are used; theta's are ignored (the heading is P's
    internal dynamics, stable driving forwards, (PC7)). Anti-windup: while the torques
    saturate, an integral step that grows the integral is undone; ``integral_limit`` [m s]
    bounds each integral when given.
    """

    name = "point_ct"
    gain_terms = ("kp", "kv", "ki")
    takes_integral_limit = True
    settings = (
        double("lookahead", 0.2, "Distance of P ahead of the axle midpoint", "m", 1e-3, 10.0),
        *BASE_SETTINGS,
    )

    def __init__(self, model, gains=None, integral_limit=None, where="controller", **values):
        self.gains = gains or Gains()
        super().__init__(model, where=where, **values)
        if integral_limit is not None:
            integral_limit = positive(integral_limit, f"{where}.integral_limit")
        self.integral_limit = integral_limit

    def reset(self) -> None:
        super().reset()
        self.integral = [0.0, 0.0]
        self._step = [0.0, 0.0]

    def accelerations(self, q, v, omega, ref, dt):
        (xd, yd, thd), (dxd, dyd, wd), (axd, ayd, ad) = ref
        L = self.lookahead
        ell = L - self.model.d  # P = C + ell h: from the CG to P
        c, s = math.cos(q[2]), math.sin(q[2])
        cd, sd = math.cos(thd), math.sin(thd)
        # (PC1) reference point and its derivatives; (PC2) the robot's
        e = (xd + ell * cd - q[0] - ell * c, yd + ell * sd - q[1] - ell * s)
        de = (
            dxd - ell * wd * sd - (v * c - L * omega * s),
            dyd + ell * wd * cd - (v * s + L * omega * c),
        )
        d2p = (axd - ell * (ad * sd + wd * wd * cd), ayd + ell * (ad * cd - wd * wd * sd))
        kp, kv, ki = self.gains.kp, self.gains.kv, self.gains.ki
        lim = self.integral_limit
        a = []
        for i in range(2):  # (PC3)
            old = self.integral[i]
            new = old + e[i] * dt
            if lim is not None:
                new = min(max(new, -lim), lim)
            self.integral[i], self._step[i] = new, new - old
            a.append(d2p[i] + kv[i] * de[i] + kp[i] * e[i] + ki[i] * new)
        # (PC5): [dv, domega] = J^-1 (a - dJ nu), J = [h, L n]
        return c * a[0] + s * a[1] + L * omega * omega, (-s * a[0] + c * a[1] - v * omega) / L

    def after_output(self, saturated):
        if saturated:
            for i in range(2):  # conditional integration
                if self._step[i] * self.integral[i] > 0.0:
                    self.integral[i] -= self._step[i]


def _gain(name, default, what, unit, maximum, search_range):
    """A gain of backstepping_ct, in [0, maximum]; ``tune`` searches it in ``search_range``."""
    return double(name, default, what, unit, 0.0, maximum, search_range=search_range)


class BacksteppingComputedTorque(NonholonomicComputedTorque):
    """Kanayama et al. 1990 kinematic tracking law on the axle midpoint, backstepped into the
    reduced dynamics by computed torque (Fierro & Lewis 1997). Tracks x, y, theta."""

    name = "backstepping_ct"
    settings = (
        _gain("k_x", 4.0, "Along-track gain of the kinematic law", "1/s", 1e3, (0.5, 20.0)),
        _gain("k_y", 49.0, "Cross-track gain of the kinematic law", "1/m^2", 1e4, (1.0, 400.0)),
        _gain("k_theta", 14.0, "Heading gain of the kinematic law", "1/m", 1e3, (1.0, 60.0)),
        _gain("k_v", 15.0, "Forward-speed loop gain", "1/s", 1e3, (1.0, 50.0)),
        _gain("k_omega", 15.0, "Yaw-rate loop gain", "1/s", 1e3, (1.0, 50.0)),
        *BASE_SETTINGS,
    )

    def accelerations(self, q, v, omega, ref, dt):
        v_c, w_c, dv_c, dw_c = self.kinematic(q, v, omega, ref)
        return dv_c + self.k_v * (v_c - v), dw_c + self.k_omega * (w_c - omega)  # (BS7)

    def kinematic(self, q, v, omega, ref):
        """(v_c, omega_c, dv_c/dt, domega_c/dt): the kinematic law's command (BS4) and its
        derivative along the motion (BS6)."""
        c, s = math.cos(q[2]), math.sin(q[2])
        gains = (self.k_x, self.k_y, self.k_theta)
        return kanayama_command(q, c, s, v, omega, ref, self.axle_offset(), gains, SCALAR)


class Elementary(NamedTuple):
    """The elementary functions of the shared equations: math's for one robot (``SCALAR``),
    numpy's for N at once (laws/nonholonomic_batch.py)."""

    sin: Callable
    cos: Callable
    wrap: Callable  # an angle to (-pi, pi]
    abs: Callable
    sign: Callable  # 1 for x >= 0, else -1


SCALAR = Elementary(math.sin, math.cos, wrap_angle, abs, lambda x: 1.0 if x >= 0.0 else -1.0)


def kanayama_command(q, c, s, v, omega, ref, d, gains, ops: Elementary = SCALAR):
    """(v_c, omega_c, dv_c/dt, domega_c/dt) of Kanayama's law on the axle point d behind the CG
    (BS1-BS6): q the CG pose (c, s its heading's cos, sin), nu = (v, omega), ref (q_d, dq_d,
    d2q_d), gains (k_x, k_y, k_theta); floats, or arrays of N robots with numpy's ``ops``."""
    (xd, yd, thd), (dxd, dyd, wr), (axd, ayd, dwr) = ref
    cd, sd = ops.cos(thd), ops.sin(thd)
    # (BS1) the reference's axle point A_d = C_d - d h_d, its velocity and acceleration
    va = (dxd + d * wr * sd, dyd - d * wr * cd)
    aa = (axd + d * (dwr * sd + wr * wr * cd), ayd - d * (dwr * cd - wr * wr * sd))
    vr = cd * va[0] + sd * va[1]  # (BS2)
    dvr = cd * aa[0] + sd * aa[1] + wr * (-sd * va[0] + cd * va[1])
    # (BS3) error of the axle point in the body frame
    ex, ey = xd - d * cd - (q[0] - d * c), yd - d * sd - (q[1] - d * s)
    e1, e2, e3 = c * ex + s * ey, -s * ex + c * ey, ops.wrap(thd - q[2])
    kx, ky, kth = gains
    se, ce = ops.sin(e3), ops.cos(e3)
    avr, svr = ops.abs(vr), ops.sign(vr)  # |v_r|: stable in reverse too
    v_c = vr * ce + kx * e1  # (BS4)
    w_c = wr + vr * ky * e2 + avr * kth * se
    de1 = omega * e2 + c * va[0] + s * va[1] - v  # (BS5)
    de2 = -omega * e1 - s * va[0] + c * va[1]
    de3 = wr - omega
    dv_c = dvr * ce - vr * se * de3 + kx * de1  # (BS6)
    dw_c = dwr + dvr * (ky * e2 + svr * kth * se) + vr * ky * de2 + avr * kth * ce * de3
    return v_c, w_c, dv_c, dw_c
