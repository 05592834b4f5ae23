"""``adaptive_ct``: backstepping computed torque that learns the robot's reduced dynamics online.

The kinematic layer is backstepping_ct's (Kanayama's law on the axle point, BS1-BS6): it gives
the velocity command nu_c = [v_c, omega_c] and its derivative. The dynamic layer is computed
torque on the reduced dynamics, which are linear in theta = [m_v, m d, c, I_w]
(model/identification.py, ID1-ID2). With the velocity error s = nu_c - nu and the desired
accelerations a = dnu_c + K s (K = diag(k_v, k_omega)):

    u = [(tau_l + tau_r) / r, b (tau_r - tau_l) / r] = Y(nu, a) theta_hat               (AD1)
    Y(nu, a) = [[a_v, -omega^2, 2 v / r^2, 0], [0, omega v, 2 b^2 omega / r^2, a_omega]]
    M (ds + K s) = -Y theta_tilde,   theta_tilde = theta_hat - theta, M = diag(m_v, I_w)  (AD2)

theta_hat adapts by Slotine and Li's composite law: the tracking-error gradient of the adaptive
computed torque of Lewis et al., and a prediction-error term, the recursive form of the
identification (integrated regressors W, integrated torques y over windows of ``window`` s):

    dtheta_hat = Gamma Y^T s / (1 + |Y|_n^2)                      (each sample)           (AD3)
    theta_hat += P W^T (y - W theta_hat),  P <- RLS covariance     (each window)           (AD4)

|Y|_n^2 normalizes the gradient (each column by its parameter's model value), so a large
transient cannot throw theta_hat out in one step. By default Gamma = 0: the prediction-error
term alone converges to theta within a lap of the figure-eight, while the gradient, fed by
noisy odometry and unmodelled forces, drifts (test/laws/test_adaptive_ct.py); the gains
``gamma_*`` turn it on, with ``robust`` against that drift. docs/controllers.md gives the stability
argument and what it does not cover. Every update is followed by P: each component clipped to
its physical box (m_v and I_w in [min_factor, max_factor] times the model's, |m d| up to
max_cg_offset times the largest m_v, 0 <= c <= max_factor max(c_0, 1)), which keeps
theta_hat bounded whatever the data. The kinematic layer steers the estimated axle point,
d_hat = (m d)_hat / (m_v_hat - 2 J / r^2), with the model's wheel inertia J (theta leaves J
free). ``robust`` adds, to AD3, sigma-modification (a leak of rate ``sigma`` towards theta_0)
or a dead zone (no gradient step while hypot(s_v, s_omega) < ``dead_zone``). Nothing adapts
while the torques saturate (the applied torque is not u then), nor while ``freeze`` is set.
``restart()`` (control resumed after zero-torque samples) forgets the loop's state and keeps
theta_hat and P; ``continue_from(law)`` (ct_controller's new parameters) takes over another
adaptive_ct's estimate unless ``keep_estimate`` is off; ``reset()`` returns to the model's
theta_0. ``estimated_model()`` is the robot of theta_hat (the model's wheel inertia), which
ct_controller's latency prediction integrates.
"""

from __future__ import annotations

import math

import numpy as np

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import boolean, choice, double
from wmr_controller.laws.nonholonomic import BacksteppingComputedTorque
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.identification import THETA_NAMES, physical_parameters

ROBUST_MODES = ("none", "sigma", "dead_zone")


def _gain(name, default, what):
    return double(f"gamma_{name}", default, f"Gradient adaptation gain of {what}", "1/s", 0, 1e6,
                  search_range=(1e-4, 10.0))  # fmt: skip


def add_interval(win, last, v, w, dt) -> None:
    """Add the interval since the previous sample, ``last`` = (v, omega, u_1, u_2) there, to a
    window's integrals ``win`` (AD4: trapezoids of omega^2, v, omega v, omega; the torques as
    held over it; the length): a list of floats, or the rows of a (9, N) array for N robots."""
    v0, w0, u1, u2 = last
    half = 0.5 * dt
    win[2] += half * (w0 * w0 + w * w)  # int omega^2
    win[3] += half * (v0 + v)  # int v
    win[4] += half * (w0 * v0 + w * v)  # int omega v
    win[5] += half * (w0 + w)  # int omega
    win[6] += u1 * dt  # int u_1: the torques held over the interval
    win[7] += u2 * dt
    win[8] += dt


def reduced_torques(theta, r, b, v, omega, dv, domega):
    """(AD1): [tau_l, tau_r] giving [dv, domega] by the reduced dynamics of theta = (m_v, m d,
    c, I_w) (floats, or one array each for N robots)."""
    m_v, md, c, i_w = theta
    f = 2.0 * c / (r * r)
    total = r * (m_v * dv - md * omega * omega + f * v)
    diff = (r / b) * (i_w * domega + md * omega * v + f * b * b * omega)
    return 0.5 * (total - diff), 0.5 * (total + diff)


class AdaptiveComputedTorque(BacksteppingComputedTorque):
    """backstepping_ct whose model of the reduced dynamics adapts online (AD1-AD4)."""

    name = "adaptive_ct"
    settings = (
        *BacksteppingComputedTorque.settings[:5],
        _gain("reduced_mass", 0.0, "m_v (relative to its model value)"),
        _gain("mass_cg_offset", 0.0, "m d (relative to m_v)"),
        _gain("wheel_viscous_friction", 0.0, "c (relative to its model value)"),
        _gain("reduced_inertia", 0.0, "I_w (relative to its model value)"),
        double(
            "window",
            1.0,
            "Window of the prediction-error term (AD4)",
            "s",
            0.05,
            60.0,
            search_range=(0.2, 5.0),
        ),  # fmt: skip
        double(
            "covariance",
            100.0,
            "Initial standard deviation of AD4's estimate, relative to "
            "each parameter's scale (large: the model's theta_0 is a weak prior)",
            "",
            0.0,
            1e6,
            search_range=(1.0, 1e4),
        ),  # fmt: skip
        double("forgetting", 1.0, "Forgetting factor of AD4 per window (1: none)", "", 0.5, 1.0),
        choice("robust", "none", ROBUST_MODES, "Robustness of AD3: none, sigma, dead_zone"),
        double("sigma", 0.01, "sigma-modification leak towards theta_0", "1/s", 0.0, 1e3),
        double("dead_zone", 1e-3, "No AD3 step while hypot(s_v, s_omega) is below", "", 0, 10),
        double("min_factor", 0.25, "m_v, I_w at least this times the model's", "", 1e-3, 1.0),
        double("max_factor", 4.0, "m_v, I_w, c at most this times the model's", "", 1.0, 1e3),
        double("max_cg_offset", 0.5, "|m d| at most this times the largest m_v", "m", 0.0, 10.0),
        boolean("freeze", False, "Hold the estimate (no adaptation)"),
        boolean(
            "keep_estimate",
            True,
            "On ct_controller, new law parameters continue from the estimate learnt so far "
            "(false: from the model's; setting it false resets the estimate)",
        ),
        *BacksteppingComputedTorque.settings[5:],
    )

    def __init__(self, model, sample_period=None, where="controller", **values):
        m = model
        friction = 0.5 * m.f_wheel * m.r**2  # c, from f = 2 c / r^2
        self.theta_0 = np.array([m.reduced_mass, m.m * m.d, friction, m.reduced_inertia])
        # each parameter's scale: m d is measured against m_v (d ~ 1 m at most)
        self.scale = np.array(
            [self.theta_0[0], self.theta_0[0], max(friction, 1.0), self.theta_0[3]]
        )
        super().__init__(model, sample_period, where, **values)
        lo, hi = self.min_factor, self.max_factor
        md_max = self.max_cg_offset * hi * self.theta_0[0]
        self.lower = np.array([lo * self.theta_0[0], -md_max, 0.0, lo * self.theta_0[3]])
        self.upper = np.array(
            [hi * self.theta_0[0], md_max, hi * self.scale[2], hi * self.theta_0[3]]
        )
        self.gamma = np.array([getattr(self, f"gamma_{n}") for n in THETA_NAMES], dtype=float)
        self._row_scale = np.array([self.theta_0[0], self.theta_0[3]])  # D^-1 of AD3

    def reset(self) -> None:
        """Forget everything: the loop's state, and the estimate (back to theta_0)."""
        self.restart()
        self.theta = np.array(self.theta_0, dtype=float)
        self.covariance_matrix = np.eye(4) * self.covariance**2  # of phi = theta / scale
        self.windows = 0  # AD4 updates so far
        self._estimated = None  # (theta, its model) of estimated_model()

    def restart(self) -> None:
        """Forget the loop's state (projection, the window in progress) after a gap in
        control; theta_hat and P are kept: nothing was learnt or lost while it was held."""
        super().reset()
        self._pending = None
        self._last = None  # (v, omega, u_1, u_2) of the previous sample
        self._window = None  # running integrals of the window in progress

    def continue_from(self, previous) -> None:
        """Start from ``previous``'s estimate and covariance (another adaptive_ct on the same
        model), clipped to this law's box; with ``keep_estimate`` off, or another law or
        model, from theta_0."""
        if not (
            self.keep_estimate
            and isinstance(previous, AdaptiveComputedTorque)
            and np.array_equal(previous.theta_0, self.theta_0)
        ):
            return
        self.theta = np.clip(previous.theta, self.lower, self.upper)
        self.covariance_matrix = np.array(previous.covariance_matrix)
        self.windows = previous.windows

    @property
    def estimate(self) -> dict:
        """The current theta_hat by name (THETA_NAMES)."""
        return {n: float(v) for n, v in zip(THETA_NAMES, self.theta, strict=True)}

    def estimated_model(self) -> DiffDriveModel:
        """The robot whose reduced parameters are theta_hat, with the model's geometry, torque
        limit and wheel inertia J; the last such robot (at first the model) while theta_hat
        has none (a yaw inertia <= 0 with that J)."""
        cached = self._estimated
        if cached is not None and np.array_equal(cached[0], self.theta):
            return cached[1]
        try:
            robot = physical_parameters(
                self.theta, self.model.params, "wheel_inertia", self.model.params.wheel_inertia
            )
            model = DiffDriveModel(robot)
        except ConfigError:
            model = self.model if cached is None else cached[1]
        self._estimated = (self.theta.copy(), model)
        return model

    def axle_offset(self) -> float:
        """d_hat = (m d)_hat / (m_v_hat - 2 J / r^2), J the model's wheel inertia."""
        mass = self.theta[0] - self.model.k_wheel
        return float(self.theta[1] / mass) if mass > 0.0 else self.model.d

    # ---- AD4: the prediction-error term, on the samples as they come -----------------------
    def _integrate(self, v, w, dt):
        """Add the interval since the previous sample to the window; close it when due."""
        last, win = self._last, self._window
        if last is None or not dt > 0.0:
            self._window = [v, w, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            return
        if win is None:
            win = self._window = [last[0], last[1], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        add_interval(win, last, v, w, dt)
        if win[8] >= self.window - 1e-9:
            self._close_window(v, w)
            self._window = [v, w, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

    def _close_window(self, v, w):
        va, wa, iw2, iv, iwv, iw, y1, y2, _ = self._window
        r, b = self.model.r, self.model.b
        rows = np.array(
            [
                [v - va, -iw2, 2.0 / (r * r) * iv, 0.0],
                [0.0, iwv, 2.0 * b * b / (r * r) * iw, w - wa],
            ]
        )
        y = np.array([y1, y2])
        if self.freeze or not np.all(np.isfinite(rows)) or not np.all(np.isfinite(y)):
            return
        # in relative units: phi = theta / scale, each equation by m_v0 or I_w0 (D of AD3)
        rows = rows * (self.scale / self._row_scale[:, None])
        y = y / self._row_scale
        P, lam, phi = self.covariance_matrix, self.forgetting, self.theta / self.scale
        gain = P @ rows.T @ np.linalg.inv(lam * np.eye(2) + rows @ P @ rows.T)
        phi = phi + gain @ (y - rows @ phi)
        P = (P - gain @ rows @ P) / lam
        if np.all(np.isfinite(phi)) and np.all(np.isfinite(P)):
            self.covariance_matrix = 0.5 * (P + P.T)
            self.theta = np.clip(phi * self.scale, self.lower, self.upper)
            self.windows += 1

    # ---- the law ---------------------------------------------------------------------------
    def accelerations(self, q, v, omega, ref, dt):
        self._integrate(v, omega, dt)
        v_c, w_c, dv_c, dw_c = self.kinematic(q, v, omega, ref)
        s_v, s_w = v_c - v, w_c - omega
        a_v, a_w = dv_c + self.k_v * s_v, dw_c + self.k_omega * s_w  # (BS7)
        self._pending = (v, omega, a_v, a_w, s_v, s_w, dt)
        return a_v, a_w

    def inverse_dynamics(self, v, omega, dv, domega):
        """(AD1) with theta_hat."""
        return reduced_torques(self.theta, self.model.r, self.model.b, v, omega, dv, domega)

    def torques_out(self, tau_left, tau_right):
        v, w = (self._pending or (0.0, 0.0))[:2]
        r, b = self.model.r, self.model.b
        self._last = (v, w, (tau_left + tau_right) / r, b * (tau_right - tau_left) / r)

    def after_output(self, saturated: bool) -> None:
        """(AD3), once the sample's torques are out."""
        pending, self._pending = self._pending, None
        if pending is None or saturated or self.freeze:
            return
        v, w, a_v, a_w, s_v, s_w, dt = pending
        step = self.sample_period or dt
        if not step > 0.0:
            return
        if self.robust == "dead_zone" and math.hypot(s_v, s_w) < self.dead_zone:
            return
        # Yhat = D Y diag(scale): rows by m_v0, I_w0 (accelerations), columns by each
        # parameter's scale, so the gains are relative rates (docs/controllers.md)
        r, b = self.model.r, self.model.b
        y_hat = np.array(
            [
                [a_v, -w * w, 2.0 * v / (r * r), 0.0],
                [0.0, w * v, 2.0 * b * b * w / (r * r), a_w],
            ]
        ) * (self.scale / self._row_scale[:, None])
        norm = 1.0 + float(np.sum(y_hat * y_hat))
        grad = self.scale * self.gamma * (y_hat.T @ np.array([s_v, s_w])) / norm  # (AD3)
        if self.robust == "sigma":
            grad -= self.sigma * (self.theta - self.theta_0)
        theta = self.theta + step * grad
        if np.all(np.isfinite(theta)):
            self.theta = np.clip(theta, self.lower, self.upper)
