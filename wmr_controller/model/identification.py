"""Identification of the reduced dynamics from recorded wheel torques and body twists.

With the geometry measured (wheel radius r, half track b), the reduced dynamics of
model/dynamics.py are linear in theta = [m_v, m d, c, I_w]:

    m_v dv/dt - (m d) omega^2 + c (2 v / r^2)                  = (tau_l + tau_r) / r     (ID1)
    I_w domega/dt + (m d) omega v + c (2 b^2 omega / r^2)      = b (tau_r - tau_l) / r   (ID2)

Integrated over a window [t_a, t_b], the accelerations become differences of measured speeds,
so nothing is differentiated from noisy data (integrated regressors):

    m_v (v_b - v_a) - (m d) int omega^2 + c (2 / r^2) int v      = (1 / r) int (tau_l + tau_r)
    I_w (w_b - w_a) + (m d) int omega v + c (2 b^2 / r^2) int w  = (b / r) int (tau_r - tau_l)

Each window gives two rows of a linear least-squares problem A theta = y. The speeds are
integrated with the trapezoid rule on the sample grid (exact to O(h^2): the speeds are smooth
between samples under held torques). The torques are integrated as they acted: ``held`` (a
zero-order-hold plant such as plant_sim: the effort stamped t_k is the torque applied over
[t_{k-1}, t_k), the saturated value) or ``sampled`` (an instantaneous measurement: trapezoid).

Noise on the speeds enters the regressor as well (errors in variables). Two corrections keep
the estimate unbiased to first order: the mean of omega^2 is reduced by the noise variance of
omega (estimated from the samples' second differences), and the rows use non-overlapping
windows whose end speeds are averaged over ``edge`` samples. Rows of the two equations are
weighted by the inverse of their residual variance (two passes). Standard errors come from the
weighted residuals; the condition number of the column-scaled regressor says how well the data
excite every parameter (large: some parameter is barely seen).

Only combinations are identifiable: m_v = m + 2 J / r^2, m d, I_w = I_z + m d^2 + 2 J b^2 / r^2,
c. ``physical_parameters`` recovers m, d, I_z and J given one of m or J.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import number
from wmr_controller.model.dynamics import DiffDriveModel, RobotParameters

THETA_NAMES = ("reduced_mass", "mass_cg_offset", "wheel_viscous_friction", "reduced_inertia")
THETA_UNITS = ("kg", "kg m", "N m s/rad", "kg m^2")
EFFORT_HOLDS = ("held", "sampled")


@dataclass(frozen=True)
class Samples:
    """Recorded motion on a sample grid: times [s], forward speed v [m/s] and yaw rate omega
    [rad/s] of the robot, and the wheel torques [N m] stamped at the same instants."""

    t: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    tau_left: np.ndarray
    tau_right: np.ndarray

    def __post_init__(self):
        arrays = [np.asarray(getattr(self, n), dtype=float) for n in self._fields()]
        n = len(arrays[0])
        for name, a in zip(self._fields(), arrays, strict=True):
            if a.ndim != 1 or len(a) != n:
                raise ConfigError(f"samples.{name}: expected {n} values, got shape {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ConfigError(f"samples.{name}: must be finite")
            object.__setattr__(self, name, a)
        if n < 3:
            raise ConfigError(f"samples: need at least 3, got {n}")
        if not np.all(np.diff(arrays[0]) > 0):
            raise ConfigError("samples.t: must increase strictly")

    @staticmethod
    def _fields():
        return ("t", "v", "omega", "tau_left", "tau_right")

    def __len__(self) -> int:
        return len(self.t)

    def part(self, start: int, stop: int) -> Samples:
        """Samples [start, stop)."""
        return Samples(*(getattr(self, n)[start:stop] for n in self._fields()))

    def with_noise(self, sigma_v: float, sigma_omega: float, seed: int) -> Samples:
        """A copy with Gaussian noise on v and omega (seeded): what noisy odometry gives."""
        rng = np.random.default_rng(seed)
        n = len(self)
        return replace(
            self,
            v=self.v + rng.normal(0.0, sigma_v, n),
            omega=self.omega + rng.normal(0.0, sigma_omega, n),
        )


def reduced_parameters(robot: RobotParameters) -> np.ndarray:
    """theta = [m_v, m d, c, I_w] of a robot (eq. 1 reduced: model/dynamics.py)."""
    model = DiffDriveModel(robot)
    return np.array(
        [model.reduced_mass, robot.mass * robot.cg_offset, robot.wheel_viscous_friction,
         model.reduced_inertia]
    )  # fmt: skip


def noise_variance(x: np.ndarray) -> float:
    """White-noise variance of a smooth signal from its second differences: for x = s + n,
    var(x_{k+1} - 2 x_k + x_{k-1}) = 6 var(n) + O(h^4 s'''')."""
    d2 = np.diff(x, 2)
    return float(np.mean(d2 * d2) / 6.0)


def _torque_integral(t, tau, hold: str, a: int, b: int) -> float:
    """int tau dt over [t_a, t_b] from torques stamped on the grid."""
    dt = np.diff(t[a : b + 1])
    if hold == "held":  # tau[k] acted over [t_{k-1}, t_k)
        return float(np.dot(tau[a + 1 : b + 1], dt))
    return float(np.dot(0.5 * (tau[a:b] + tau[a + 1 : b + 1]), dt))


def _trapezoid(t, x, a: int, b: int) -> float:
    return float(np.trapezoid(x[a : b + 1], t[a : b + 1]))


def regression(
    samples: Samples,
    wheel_radius: float,
    half_track: float,
    window: float = 1.0,
    hold: str = "held",
    edge: int = 1,
    omega_noise_variance: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, y, equation) of the integrated regression (ID1, ID2) on non-overlapping windows of
    about ``window`` seconds; ``equation`` is 0 for an ID1 row, 1 for an ID2 row. The end
    speeds of a window are means over ``edge`` samples at each end (noise averaging)."""
    r = number(wheel_radius, "wheel_radius", 0.0, exclusive_minimum=True)
    bt = number(half_track, "half_track", 0.0, exclusive_minimum=True)
    if hold not in EFFORT_HOLDS:
        raise ConfigError(f"efforts: unknown {hold!r} (expected one of: {', '.join(EFFORT_HOLDS)})")
    t, v, w = samples.t, samples.v, samples.omega
    dt = float(np.median(np.diff(t)))
    per = max(2 * edge, int(round(window / dt)))
    rows, y, eq = [], [], []
    total = samples.tau_left + samples.tau_right
    diff = samples.tau_right - samples.tau_left
    w2 = w * w - omega_noise_variance
    wv = w * v
    for a in range(0, len(t) - per, per):
        b = a + per
        ends = (slice(a, a + edge), slice(b - edge + 1, b + 1))
        # the end speeds as means over `edge` samples, and the integrals over the same span
        # between the means' centres (each mean stands for its centre instant)
        ia, ib = a + (edge - 1) // 2, b - (edge - 1) // 2
        if edge % 2 == 0:
            ia, ib = a + edge // 2 - 1, b - edge // 2 + 1
        dv = float(np.mean(v[ends[1]]) - np.mean(v[ends[0]]))
        dw = float(np.mean(w[ends[1]]) - np.mean(w[ends[0]]))
        rows.append([dv, -_trapezoid(t, w2, ia, ib), 2.0 / r**2 * _trapezoid(t, v, ia, ib), 0.0])
        y.append(_torque_integral(t, total, hold, ia, ib) / r)
        eq.append(0)
        rows.append(
            [0.0, _trapezoid(t, wv, ia, ib), 2.0 * bt**2 / r**2 * _trapezoid(t, w, ia, ib), dw]
        )
        y.append(bt / r * _torque_integral(t, diff, hold, ia, ib))
        eq.append(1)
    if len(rows) < 8:
        raise ConfigError(
            f"samples: {len(rows) // 2} windows of {per * dt:g} s; need at least 4 (a longer "
            "recording or a shorter window)"
        )
    return np.array(rows), np.array(y), np.array(eq)


@dataclass
class Identification:
    """theta = [m_v, m d, c, I_w] with its standard errors, and how well it was seen."""

    theta: np.ndarray
    standard_error: np.ndarray
    covariance: np.ndarray
    condition: float  # of the column-scaled regressor: 1 ideal, >> 1 poorly excited
    residual_rms: tuple[float, float]  # per equation (ID1 [N s], ID2 [N m s])
    windows: int
    omega_noise_variance: float

    def as_dict(self) -> dict:
        return {
            "theta": {n: float(v) for n, v in zip(THETA_NAMES, self.theta, strict=True)},
            "standard_error": {
                n: float(v) for n, v in zip(THETA_NAMES, self.standard_error, strict=True)
            },
            "units": dict(zip(THETA_NAMES, THETA_UNITS, strict=True)),
            "condition": self.condition,
            "windows": self.windows,
            "residual_rms": list(self.residual_rms),
            "omega_noise_std": math.sqrt(self.omega_noise_variance),
        }


def identify(
    samples: Samples,
    wheel_radius: float,
    half_track: float,
    window: float = 1.0,
    hold: str = "held",
    noise_correction: bool = True,
) -> Identification:
    """Weighted least squares on the integrated regression (module docstring)."""
    var_w = noise_variance(samples.omega) if noise_correction else 0.0
    edge = 3 if noise_correction else 1
    A, y, eq = regression(samples, wheel_radius, half_track, window, hold, edge, var_w)
    scale = np.linalg.norm(A, axis=0)
    if np.any(scale == 0.0):
        missing = THETA_NAMES[int(np.argmin(scale))]
        raise ConfigError(f"samples: the motion does not excite {missing} at all")
    weights = np.ones(len(y))
    for _ in range(2):  # ordinary, then weighted by each equation's residual variance
        sw = np.sqrt(weights)
        theta, *_ = np.linalg.lstsq(A * sw[:, None], y * sw, rcond=None)
        residual = y - A @ theta
        rms = [float(np.sqrt(np.mean(residual[eq == k] ** 2))) for k in (0, 1)]
        weights = np.where(eq == 0, 1.0 / max(rms[0], 1e-300) ** 2, 1.0 / max(rms[1], 1e-300) ** 2)
    Aw = A * np.sqrt(weights)[:, None]
    dof = max(1, len(y) - len(theta))
    sigma2 = float(np.sum(weights * residual**2) / dof)
    covariance = sigma2 * np.linalg.pinv(Aw.T @ Aw)
    condition = float(np.linalg.cond(Aw / np.linalg.norm(Aw, axis=0)))
    return Identification(
        theta,
        np.sqrt(np.diag(covariance)),
        covariance,
        condition,
        (rms[0], rms[1]),
        len(y) // 2,
        var_w,
    )


# ---- from theta back to a robot file --------------------------------------------------------
FIXABLE = ("wheel_inertia", "mass")


def physical_parameters(theta, base: RobotParameters, fixed: str, value: float) -> RobotParameters:
    """The robot whose reduced parameters are theta, with the geometry and torque limit of
    ``base`` and ``fixed`` ('wheel_inertia' or 'mass') set to ``value``: m_v, m d, I_w and c
    leave one of m and J free."""
    m_v, md, c, i_w = (float(x) for x in theta)
    r, b = base.wheel_radius, 0.5 * base.wheel_separation
    if fixed == "wheel_inertia":
        wheel_inertia = number(value, "fix.wheel_inertia", 0.0)
        mass = m_v - 2.0 * wheel_inertia / r**2
    elif fixed == "mass":
        mass = number(value, "fix.mass", 0.0, exclusive_minimum=True)
        wheel_inertia = 0.5 * (m_v - mass) * r**2
    else:
        raise ConfigError(f"fix: unknown {fixed!r} (expected one of: {', '.join(FIXABLE)})")
    if not mass > 0.0:
        raise ConfigError(f"fix.{fixed}: {value!r} leaves a mass of {mass:g} kg (must be > 0)")
    if wheel_inertia < 0.0:
        raise ConfigError(f"fix.{fixed}: {value!r} leaves a wheel inertia of {wheel_inertia:g}")
    d = md / mass
    inertia_z = i_w - mass * d * d - 2.0 * wheel_inertia * b * b / r**2
    if not inertia_z > 0.0:
        raise ConfigError(
            f"fix.{fixed}: {value!r} leaves a yaw inertia of {inertia_z:g} kg m^2 (must be > 0)"
        )
    if c < 0.0:
        raise ConfigError(f"theta: a negative viscous friction {c:g} (the data do not fit)")
    return replace(
        base,
        mass=mass,
        inertia_z=inertia_z,
        cg_offset=d,
        wheel_inertia=wheel_inertia,
        wheel_viscous_friction=c,
    )


# ---- validation: how well a model predicts data it was not fitted on ------------------------
def _applied(samples: Samples, hold: str):
    """The torques acting over each interval [t_k, t_{k+1})."""
    if hold == "held":
        return samples.tau_left[1:], samples.tau_right[1:]
    return (
        0.5 * (samples.tau_left[:-1] + samples.tau_left[1:]),
        0.5 * (samples.tau_right[:-1] + samples.tau_right[1:]),
    )


def _rk4(model, v, w, tl, tr, h, steps=10):
    dt = h / steps
    for _ in range(steps):
        a1 = model.reduced_acceleration(v, w, tl, tr)
        a2 = model.reduced_acceleration(v + 0.5 * dt * a1[0], w + 0.5 * dt * a1[1], tl, tr)
        a3 = model.reduced_acceleration(v + 0.5 * dt * a2[0], w + 0.5 * dt * a2[1], tl, tr)
        a4 = model.reduced_acceleration(v + dt * a3[0], w + dt * a3[1], tl, tr)
        v = v + dt / 6.0 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0])
        w = w + dt / 6.0 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1])
    return v, w


def prediction_errors(model: DiffDriveModel, samples: Samples, hold: str = "held") -> dict:
    """RMS errors [m/s, rad/s] of ``model`` predicting v and omega: one sample ahead from each
    measured state (``one_step``), and from the first sample on under the recorded torques
    alone (``free_run``)."""
    tl, tr = _applied(samples, hold)
    h = np.diff(samples.t)
    v1, w1 = _rk4(model, samples.v[:-1], samples.omega[:-1], tl, tr, h)
    one = (samples.v[1:] - v1, samples.omega[1:] - w1)
    v, w = samples.v[0], samples.omega[0]
    free_v, free_w = [v], [w]
    for k in range(len(h)):
        v, w = _rk4(model, v, w, tl[k], tr[k], h[k])
        free_v.append(v)
        free_w.append(w)
    free = (samples.v - np.array(free_v), samples.omega - np.array(free_w))

    def rms(x):
        return float(np.sqrt(np.mean(np.asarray(x) ** 2)))

    return {
        "one_step": {"v": rms(one[0]), "omega": rms(one[1])},
        "free_run": {"v": rms(free[0]), "omega": rms(free[1])},
    }


def accelerations(model: DiffDriveModel, samples: Samples, hold: str = "held"):
    """(measured, predicted) mean accelerations over each interval, (n-1, 2) each: the
    measured ones as speed differences over the interval, the predicted ones the model's
    one-step prediction from the measured state (for the measured-vs-predicted plot)."""
    tl, tr = _applied(samples, hold)
    h = np.diff(samples.t)
    v1, w1 = _rk4(model, samples.v[:-1], samples.omega[:-1], tl, tr, h)
    measured = np.column_stack([np.diff(samples.v) / h, np.diff(samples.omega) / h])
    predicted = np.column_stack([(v1 - samples.v[:-1]) / h, (w1 - samples.omega[:-1]) / h])
    return measured, predicted


def model_of(theta, base: RobotParameters) -> DiffDriveModel:
    """A DiffDriveModel whose reduced (v, omega) dynamics are exactly theta's (geometry and
    torque limit from base; J taken 0, which the reduced dynamics do not see): for predictions."""
    return DiffDriveModel(physical_parameters(theta, base, "wheel_inertia", 0.0))
