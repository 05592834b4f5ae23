"""``backstepping_ct`` and ``adaptive_ct`` for N robots at once, one numpy array per number.

The same equations as laws/nonholonomic.py and laws/adaptive.py (numbering of
docs/controllers.md), written for arrays of shape (N,): robot i has its own settings (each
double setting one value for all or an (N,) array; a choice or a switch one value for all) and
possibly its own controller model (``model.dynamics.batch_model``). Per robot the state is the
scalar law's: the feasible-reference projection (FR1-FR4) and, for adaptive_ct, theta_hat, the
RLS covariance (N, 4, 4) and the integrals of the window in progress. Each step is the scalar
law's arithmetic in the same order, so that each batch robot reproduces ``simulate`` with the
scalar law to rounding; ``test/sim/test_batch_nonholonomic.py`` checks it in closed loop.

``compute`` takes q, dq as tuples of 3 arrays (N,) and the reference q_d, dq_d, d2q_d as tuples
of 3 floats (or arrays) and returns a ``BatchOutput`` (laws/paper_batch.py).
"""

from __future__ import annotations

import numpy as np

from wmr_controller.common.angles import wrap_angles
from wmr_controller.common.errors import ConfigError
from wmr_controller.laws.adaptive import AdaptiveComputedTorque, add_interval, reduced_torques
from wmr_controller.laws.base import SAMPLE_PERIOD, check_setting
from wmr_controller.laws.nonholonomic import (
    RESYNC_HEADING,
    BacksteppingComputedTorque,
    Elementary,
    kanayama_command,
)
from wmr_controller.laws.paper_batch import BatchOutput
from wmr_controller.model.dynamics import batch_model
from wmr_controller.model.identification import THETA_NAMES
from wmr_controller.reference.feasibility import AXLE_OFFSET, MAX_SUBSTEPS, heading_substep

ARRAY = Elementary(np.sin, np.cos, wrap_angles, np.abs, lambda x: np.where(x >= 0.0, 1.0, -1.0))


def robot_count(model, values, robots=None, where="controller") -> int:
    """N: ``robots``, else the length of the (N,) arrays among the controller model's parameters
    and the settings (1 when all are scalars); a model of another length is refused."""
    sizes = {f"robot.{k}": np.size(v) for k, v in vars(model.params).items()}
    sizes.update({k: np.size(v) for k, v in values.items() if robots is None})
    sizes = {k: n for k, n in sizes.items() if n != 1}
    n = robots if robots is not None else max(sizes.values(), default=1)
    for name, size in sizes.items():
        if size != n:
            raise ConfigError(f"{where}.{name}: {size} values for {n} robots")
    return int(n)


def setting_values(law_class, values: dict, n: int, where: str = "controller") -> dict:
    """Every setting of ``law_class`` for N robots, checked by its own ParamSpec: a double as an
    (N,) array (one value, or one per robot), a choice or a switch as one value."""
    unknown = sorted(set(values) - {s.name for s in law_class.settings})
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]}: unknown setting of {law_class.name}")
    out = {}
    for spec in law_class.settings:
        value = values.get(spec.name, spec.default_value)
        if spec.type != "double":
            out[spec.name] = check_setting(spec, value, where)
            continue
        arr = np.asarray(value, dtype=float)
        if arr.ndim > 1 or arr.size not in (1, n):
            raise ConfigError(f"{where}.{spec.name}: expected one value or {n}, got {arr.shape}")
        for v in np.unique(arr):  # the scalar law's check, naming the setting
            check_setting(spec, float(v), where)
        out[spec.name] = np.ascontiguousarray(np.broadcast_to(arr.reshape(-1), (n,)))
    return out


def scale_to_limit(tau_left, tau_right, limit):
    """(SAT) per robot: both torques times min(1, limit / max |tau|), the ratio kept."""
    peak = np.maximum(np.abs(tau_left), np.abs(tau_right))
    saturated = ~(peak <= limit)
    if not saturated.any():
        return tau_left, tau_right, saturated
    k = limit / peak  # the products can round 1 ulp past the limit: clip that ulp
    left = np.where(saturated, np.minimum(np.maximum(tau_left * k, -limit), limit), tau_left)
    right = np.where(saturated, np.minimum(np.maximum(tau_right * k, -limit), limit), tau_right)
    return left, right, saturated


class BatchFeasibleReference:
    """reference/feasibility.NearestFeasibleReference for N robots: each its own projected
    heading, rate and previous sample, advanced only where ``project`` is asked for it."""

    def __init__(self, n: int, hold_speed):
        self.n, self.hold_speed = n, hold_speed
        self.reset()

    def reset(self) -> None:
        n = self.n
        self.started = np.zeros(n, bool)  # theta is not None
        self.theta, self.rate = np.zeros(n), np.zeros(n)
        self.has_previous = np.zeros(n, bool)
        self.previous = np.zeros((4, n))  # dx_d, dy_d, d2x_d, d2y_d at the previous sample

    def sync(self, mask, q_d, dq_d, d2q_d) -> None:
        """Robots in ``mask`` follow the (feasible) reference's own heading."""
        self.theta = np.where(mask, q_d[2], self.theta)
        self.rate = np.where(mask, dq_d[2], self.rate)
        sample = (dq_d[0], dq_d[1], d2q_d[0], d2q_d[1])
        for i, value in enumerate(sample):
            self.previous[i] = np.where(mask, value, self.previous[i])
        self.has_previous |= mask
        self.started |= mask

    def project(self, idx, q_d, dq_d, d2q_d, dt: float, cg_offset):
        """(theta, rate, accel) (each (len(idx),)) of the projected reference of robots ``idx``
        at this sample, their state advanced (FR2-FR4); ``cg_offset`` (len(idx),)."""
        n = len(idx)
        vx, vy, ax, ay = (np.broadcast_to(np.asarray(a, float), (self.n,))[idx]
                          for a in (dq_d[0], dq_d[1], d2q_d[0], d2q_d[1]))  # fmt: skip
        fresh = ~self.started[idx]
        theta, old_rate = self.theta[idx], self.rate[idx]
        if fresh.any():  # the first projected sample starts where the reference does
            theta = np.where(fresh, np.broadcast_to(q_d[2], (self.n,))[idx], theta)
            old_rate = np.where(fresh, np.broadcast_to(dq_d[2], (self.n,))[idx], old_rate)
        step = np.where(fresh, 0.0, dt)
        start = self.previous[:, idx]
        had_previous = self.has_previous[idx]
        speed = np.hypot(vx, vy)
        d = np.broadcast_to(cg_offset, (n,))
        on_axle = d < AXLE_OFFSET
        rate, accel = np.zeros(n), np.zeros(n)
        with np.errstate(divide="ignore", invalid="ignore"):
            if on_axle.any():  # (FR4)
                moving = on_axle & (speed > self.hold_speed[idx])
                psi = np.arctan2(vy, vx)
                turn = psi - theta
                theta = np.where(moving, theta + np.arctan2(np.sin(turn), np.cos(turn)), theta)
                rate = np.where(moving, (vx * ay - vy * ax) / (speed * speed), 0.0)
                accel = np.where(on_axle & (step > 0.0), (rate - old_rate) / step, 0.0)
            ahead = ~on_axle
            if ahead.any():  # (FR2), (FR3)
                moved = ahead & (step > 0.0)
                if moved.any():
                    end = (vx, vy, ax, ay)
                    first = tuple(end[i] - step * end[i + 2] for i in range(2)) + end[2:]
                    begin = tuple(np.where(had_previous, start[i], first[i]) for i in range(4))
                    theta = np.where(moved, _integrate(theta, begin, end, step, d, moved), theta)
                c, s = np.cos(theta), np.sin(theta)
                r2 = (-s * vx + c * vy) / d
                a2 = (-s * ax + c * ay - r2 * (c * vx + s * vy)) / d
                rate, accel = np.where(ahead, r2, rate), np.where(ahead, a2, accel)
        self.theta[idx], self.rate[idx] = theta, rate
        self.started[idx] = True
        self.previous[:, idx] = np.stack([vx, vy, ax, ay])
        self.has_previous[idx] = True
        return theta, rate, accel


def _integrate(theta, start, end, dt, d, active):
    """(FR2) over the last dt for each robot where ``active``: NearestFeasibleReference's RK4
    sub-steps (as many as each robot's own rate needs), the CG velocity its Hermite cubic."""
    (vx0, vy0, ax0, ay0), (vx1, vy1, ax1, ay1) = start, end
    speed = np.maximum(np.hypot(vx0, vy0), np.hypot(vx1, vy1))
    speed = speed + 0.25 * dt * np.maximum(np.hypot(ax0, ay0), np.hypot(ax1, ay1))
    rate = speed / d
    n = np.where(active, np.minimum(MAX_SUBSTEPS, np.maximum(1, np.ceil(2.0 * rate * dt))), 0)
    n = n.astype(np.int64)
    h = np.where(active, dt / np.maximum(n, 1), 0.0)
    span = np.where(active, dt, 1.0)  # robots not integrating: any finite interval
    for i in range(int(n.max(initial=0))):
        step = heading_substep(theta, i * h, h, span, start, end, d, np.sin, np.cos)
        theta = np.where(i < n, step, theta)
    return theta


class BatchBacksteppingComputedTorque:
    """backstepping_ct (BS1-BS7, then ID and SAT) for N robots; the reference projection of
    laws/nonholonomic.py per robot."""

    name = "backstepping_ct"
    law_class = BacksteppingComputedTorque  # whose settings (ParamSpecs) this takes

    def __init__(self, model, sample_period=None, robots=None, where="controller", **settings):
        if sample_period is not None:
            sample_period = check_setting(SAMPLE_PERIOD, sample_period, where)
        self.model, self.sample_period = model, sample_period
        self.robots = robot_count(model, settings, robots, where)
        for name, value in setting_values(self.law_class, settings, self.robots, where).items():
            setattr(self, name, value)
        if not np.all(np.asarray(model.d) >= 0.0):
            raise ConfigError(
                f"{where}.robot.cg_offset: {self.name} needs the CG on or ahead of the axle "
                f"(>= 0), got {float(np.min(model.d))!r}"
            )
        self.projector = BatchFeasibleReference(self.robots, self.hold_speed)
        self.reset()

    @classmethod
    def from_laws(cls, laws):
        """One batch law equivalent to scalar laws of this type, each with its own settings and
        controller model (for tests and comparisons)."""
        if {law.name for law in laws} != {cls.name}:
            raise ConfigError(f"controller.type: expected {cls.name} laws only")
        if len({law.sample_period for law in laws}) != 1:
            raise ConfigError("controller.sample_period: the laws differ in it")
        settings = {}
        for spec in cls.law_class.settings:
            values = [getattr(law, spec.name) for law in laws]
            if spec.type != "double" and len(set(values)) != 1:
                raise ConfigError(f"controller.{spec.name}: the laws differ in it")
            settings[spec.name] = values if spec.type == "double" else values[0]
        model = batch_model([law.model.params for law in laws])
        return cls(model, laws[0].sample_period, len(laws), **settings)

    def reset(self) -> None:
        """Forget internal state: projection, the infeasibility record."""
        n = self.robots
        self.projector.reset()
        self.projecting = np.zeros(n, bool)
        self.infeasible_reference_seen = np.zeros(n, bool)
        self.reference_infeasible = np.zeros(n, bool)

    # ---- the shared part (laws/nonholonomic.py NonholonomicComputedTorque) -----------------
    def reference(self, q_d, dq_d, d2q_d, dt):
        """Per robot the given reference, or its projection once it was infeasible."""
        d = self.axle_offset()
        th = q_d[2]
        lateral = -np.sin(th) * dq_d[0] + np.cos(th) * dq_d[1] - d * dq_d[2]  # (FR1)
        feasible = np.broadcast_to(np.abs(lateral) <= self.feasibility_tol, (self.robots,))
        self.reference_infeasible = ~feasible
        self.infeasible_reference_seen |= ~feasible
        self.projecting |= ~feasible
        if not self.projecting.any():
            self.projector.sync(True, q_d, dq_d, d2q_d)
            return q_d, dq_d, d2q_d
        self.projector.sync(~self.projecting, q_d, dq_d, d2q_d)
        idx = np.flatnonzero(self.projecting)
        offset = np.maximum(np.broadcast_to(d, (self.robots,))[idx], 0.0)
        theta, rate, accel = self.projector.project(idx, q_d, dq_d, d2q_d, dt, offset)
        given = np.broadcast_to(q_d[2], (self.robots,))[idx]
        joined = feasible[idx] & (np.abs(wrap_angles(given - theta)) < RESYNC_HEADING)
        if joined.any():  # feasible again and joined: back to it, continuously
            back = idx[joined]
            self.projecting[back] = False
            mask = np.zeros(self.robots, bool)
            mask[back] = True
            self.projector.sync(mask, q_d, dq_d, d2q_d)
            idx, theta, rate, accel = idx[~joined], theta[~joined], rate[~joined], accel[~joined]
        out = []
        for given_values, projected in ((q_d, theta), (dq_d, rate), (d2q_d, accel)):
            last = np.array(np.broadcast_to(given_values[2], (self.robots,)), dtype=float)
            last[idx] = projected
            out.append((given_values[0], given_values[1], last))
        return tuple(out)

    def compute(self, q, dq, q_d, dq_d, d2q_d, dt: float = 0.0) -> BatchOutput:
        """One evaluation for every robot (the scalar law's ``compute``)."""
        ref = self.reference(q_d, dq_d, d2q_d, dt)
        model = self.model
        c, s = np.cos(q[2]), np.sin(q[2])
        v, omega = c * dq[0] + s * dq[1], dq[2]
        dv, domega = self.accelerations(q, c, s, v, omega, ref, dt)
        tl, tr = self.inverse_dynamics(v, omega, dv, domega)  # (ID1), (ID2)
        tl, tr, saturated = scale_to_limit(tl, tr, model.max_wheel_torque)
        self.torques_out(tl, tr)
        self.after_output(saturated)
        tau3 = model.input_force_at(c, s, tl, tr)
        e = (q_d[0] - q[0], q_d[1] - q[1], wrap_angles(q_d[2] - q[2]))
        return BatchOutput(tl, tr, tau3, e, saturated)

    def axle_offset(self):
        """d per robot: how far the CG lies ahead of the axle point the law steers."""
        return self.model.d

    def inverse_dynamics(self, v, omega, dv, domega):
        return self.model.inverse_reduced_dynamics(v, omega, dv, domega)

    def torques_out(self, tau_left, tau_right) -> None:
        """Hook: the torques this sample commands."""

    def after_output(self, saturated) -> None:
        """Hook: after the sample's torques are out."""

    # ---- backstepping_ct -------------------------------------------------------------------
    def accelerations(self, q, c, s, v, omega, ref, dt):
        v_c, w_c, dv_c, dw_c = self.kinematic(q, c, s, v, omega, ref)
        return dv_c + self.k_v * (v_c - v), dw_c + self.k_omega * (w_c - omega)  # (BS7)

    def kinematic(self, q, c, s, v, omega, ref):
        """(v_c, omega_c, dv_c/dt, domega_c/dt) per robot (BS1-BS6)."""
        gains = (self.k_x, self.k_y, self.k_theta)
        return kanayama_command(q, c, s, v, omega, ref, self.axle_offset(), gains, ARRAY)


def _column(value, n):
    return np.broadcast_to(np.asarray(value, dtype=float), (n,))


class BatchAdaptiveComputedTorque(BatchBacksteppingComputedTorque):
    """adaptive_ct (AD1-AD4 on backstepping_ct's kinematic layer) for N robots: per robot
    theta_hat (N, 4), the RLS covariance (N, 4, 4) and the window's integrals."""

    name = "adaptive_ct"
    law_class = AdaptiveComputedTorque

    def __init__(self, model, sample_period=None, robots=None, where="controller", **settings):
        n = robot_count(model, settings, robots, where)
        m = model
        friction = 0.5 * m.f_wheel * m.r**2  # c, from f = 2 c / r^2
        theta_0 = [m.reduced_mass, m.m * m.d, friction, m.reduced_inertia]
        self.theta_0 = np.stack([_column(x, n) for x in theta_0], axis=1)
        t0 = self.theta_0
        self.scale = np.stack([t0[:, 0], t0[:, 0], np.maximum(t0[:, 2], 1.0), t0[:, 3]], axis=1)
        super().__init__(model, sample_period, n, where, **settings)
        lo, hi = self.min_factor, self.max_factor
        md_max = self.max_cg_offset * hi * t0[:, 0]
        self.lower = np.stack([lo * t0[:, 0], -md_max, np.zeros(n), lo * t0[:, 3]], axis=1)
        self.upper = np.stack([hi * t0[:, 0], md_max, hi * self.scale[:, 2], hi * t0[:, 3]],
                              axis=1)  # fmt: skip
        self.gamma = np.stack([getattr(self, f"gamma_{name}") for name in THETA_NAMES], axis=1)
        self.row_scale = np.stack([t0[:, 0], t0[:, 3]], axis=1)  # D^-1 of AD3
        self.rows_scale = self.scale[:, None, :] / self.row_scale[:, :, None]  # (N, 2, 4)
        self.k_wheel = _column(m.k_wheel, n)
        self.d_model = _column(m.d, n)

    def reset(self) -> None:
        super().reset()
        n = self.robots
        self.theta = self.theta_0.copy()
        self.covariance_matrix = np.eye(4)[None, :, :] * (self.covariance**2)[:, None, None]
        self._last = None  # (v, omega, u_1, u_2) of the previous sample
        self._window = None  # 9 running integrals (9, N) of the window in progress
        self.windows = np.zeros(n, np.int64)

    @property
    def estimate(self) -> dict:
        """theta_hat by name (THETA_NAMES), each (N,)."""
        return {name: self.theta[:, i].copy() for i, name in enumerate(THETA_NAMES)}

    def axle_offset(self):
        """d_hat = (m d)_hat / (m_v_hat - 2 J / r^2) per robot, J the model's wheel inertia."""
        mass = self.theta[:, 0] - self.k_wheel
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(mass > 0.0, self.theta[:, 1] / mass, self.d_model)

    # ---- AD4: the prediction-error term ------------------------------------------------------
    def _integrate(self, v, w, dt):
        last, win = self._last, self._window
        if last is None or not dt > 0.0:
            self._window = self._fresh_window(v, w)
            return
        add_interval(win, last, v, w, dt)
        due = win[8] >= self.window - 1e-9
        if due.any():
            idx = np.flatnonzero(due)
            self._close_window(idx, v[idx], w[idx])
            win[:, idx] = self._fresh_window(v, w)[:, idx]

    def _fresh_window(self, v, w):
        win = np.zeros((9, self.robots))
        win[0], win[1] = v, w
        return win

    def _close_window(self, idx, v, w):
        """The RLS step (AD4) of robots ``idx``, whose windows end at this sample."""
        va, wa, iw2, iv, iwv, iw, y1, y2, _ = self._window[:, idx]
        m = self.model
        r, b = _column(m.r, self.robots)[idx], _column(m.b, self.robots)[idx]
        zero = np.zeros(len(idx))
        rows = np.stack(
            [
                np.stack([v - va, -iw2, 2.0 / (r * r) * iv, zero], axis=1),
                np.stack([zero, iwv, 2.0 * b * b / (r * r) * iw, w - wa], axis=1),
            ],
            axis=1,
        )  # (k, 2, 4)
        y = np.stack([y1, y2], axis=1)
        ok = np.all(np.isfinite(rows), axis=(1, 2)) & np.all(np.isfinite(y), axis=1)
        if self.freeze or not ok.any():
            return
        idx, rows, y = idx[ok], rows[ok], y[ok]
        # in relative units: phi = theta / scale, each equation by m_v0 or I_w0 (D of AD3)
        rows = rows * self.rows_scale[idx]
        y = y / self.row_scale[idx]
        P, lam = self.covariance_matrix[idx], self.forgetting[idx]
        phi = self.theta[idx] / self.scale[idx]
        rows_t = np.swapaxes(rows, 1, 2)
        inner = lam[:, None, None] * np.eye(2) + rows @ P @ rows_t
        gain = P @ rows_t @ np.linalg.inv(inner)
        phi = phi + (gain @ (y - (rows @ phi[:, :, None])[:, :, 0])[:, :, None])[:, :, 0]
        P = (P - gain @ rows @ P) / lam[:, None, None]
        good = np.all(np.isfinite(phi), axis=1) & np.all(np.isfinite(P), axis=(1, 2))
        idx, phi, P = idx[good], phi[good], P[good]
        self.covariance_matrix[idx] = 0.5 * (P + np.swapaxes(P, 1, 2))
        self.theta[idx] = np.clip(phi * self.scale[idx], self.lower[idx], self.upper[idx])
        self.windows[idx] += 1

    # ---- the law -----------------------------------------------------------------------------
    def accelerations(self, q, c, s, v, omega, ref, dt):
        self._integrate(v, omega, dt)
        v_c, w_c, dv_c, dw_c = self.kinematic(q, c, s, v, omega, ref)
        s_v, s_w = v_c - v, w_c - omega
        a_v, a_w = dv_c + self.k_v * s_v, dw_c + self.k_omega * s_w  # (BS7)
        self._pending = (v, omega, a_v, a_w, s_v, s_w, dt)
        return a_v, a_w

    def inverse_dynamics(self, v, omega, dv, domega):
        """(AD1) with theta_hat."""
        return reduced_torques(self.theta.T, self.model.r, self.model.b, v, omega, dv, domega)

    def torques_out(self, tau_left, tau_right):
        v, w = self._pending[:2]
        r, b = self.model.r, self.model.b
        self._last = (v, w, (tau_left + tau_right) / r, b * (tau_right - tau_left) / r)

    def after_output(self, saturated) -> None:
        """(AD3), once the sample's torques are out."""
        v, w, a_v, a_w, s_v, s_w, dt = self._pending
        self._pending = None
        step = self.sample_period or dt
        if self.freeze or not step > 0.0:
            return
        adapt = ~saturated
        if self.robust == "dead_zone":
            adapt &= ~(np.hypot(s_v, s_w) < self.dead_zone)
        if not adapt.any():
            return
        r, b = self.model.r, self.model.b
        k = self.rows_scale  # Yhat = D Y diag(scale), (N, 2, 4)
        y00, y01, y02 = a_v * k[:, 0, 0], -w * w * k[:, 0, 1], 2.0 * v / (r * r) * k[:, 0, 2]
        y11, y12, y13 = w * v * k[:, 1, 1], 2.0 * b * b * w / (r * r) * k[:, 1, 2], a_w * k[:, 1, 3]
        y03, y10 = 0.0 * k[:, 0, 3], 0.0 * k[:, 1, 0]
        norm = 1.0 + (
            ((y00 * y00 + y01 * y01) + (y02 * y02 + y03 * y03))
            + ((y10 * y10 + y11 * y11) + (y12 * y12 + y13 * y13))
        )
        projected = np.stack(
            [y00 * s_v + y10 * s_w, y01 * s_v + y11 * s_w, y02 * s_v + y12 * s_w,
             y03 * s_v + y13 * s_w], axis=1,
        )  # fmt: skip
        grad = self.scale * self.gamma * projected / norm[:, None]  # (AD3)
        if self.robust == "sigma":
            grad -= self.sigma[:, None] * (self.theta - self.theta_0)
        theta = self.theta + step * grad
        adapt &= np.all(np.isfinite(theta), axis=1)
        self.theta = np.where(adapt[:, None], np.clip(theta, self.lower, self.upper), self.theta)


BATCH_FORMS = {
    "backstepping_ct": BatchBacksteppingComputedTorque,
    "adaptive_ct": BatchAdaptiveComputedTorque,
}
