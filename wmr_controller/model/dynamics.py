"""Planar dynamics of a differential-drive WMR (Bearcat III), after eq. 1 of Alhaj Ali and Hall.

Geometry. Two driven wheels of radius ``r = wheel_radius`` on one axle, ``wheel_separation = 2b``
apart; a massless passive caster. The body's centre of gravity C lies ``d = cg_offset`` ahead of
the axle midpoint A, on the robot's x axis. The generalized coordinates are the paper's
q = [x_c, y_c, theta] of C.

Constraints. No lateral slip at the axle (the nonholonomic constraint) and no longitudinal slip
(rolling). With heading h = [cos theta, sin theta, 0]:

    A(q) dq = 0,         A(q) = [-sin theta, cos theta, -d]          (lateral speed of A)
    dq = S(q) nu,        S(q) = [[cos, -d sin], [sin, d cos], [0, 1]], nu = [v, omega]
    dphi_l = (v - b omega) / r,   dphi_r = (v + b omega) / r          (rolling)

v is the forward speed of A (and of C along h), omega the yaw rate.

Dynamics. Kinetic energy of body plus reflected wheel/rotor spin inertia J = wheel_inertia,
with the wheel angles eliminated through the rolling constraints:

    M(q) = diag(m, m, I_z) + (2 J / r^2) (h h^T + b^2 e3 e3^T)                      # eq. 1
    N(q, dq) = dM/dt dq - 1/2 d/dq (dq^T M dq) + F dq                               # eq. 1
    M(q) d2q + N(q, dq) + tau_d = B(q) tau + A(q)^T lambda                           # eq. 1
    B(q) = (1/r) [[cos, cos], [sin, sin], [-b, b]]   (tau = [tau_left, tau_right])

F is the viscous wheel friction c = wheel_viscous_friction seen in q. Projected with S^T
(S^T A^T = 0 removes the constraint force), the reduced (v, omega) dynamics are

    m_v dv/dt     =  m d omega^2   + (tau_l + tau_r) / r     - 2 c v / r^2       - g_d1
    I_w domega/dt = -m d omega v   + b (tau_r - tau_l) / r   - 2 c b^2 omega / r^2 - g_d2

with m_v = m + 2 J / r^2, I_w = I_z + m d^2 + 2 J b^2 / r^2 and g_d = S^T tau_d. These are what
the plant integrates; M, N, B, A, S are exposed for the computed-torque laws and for tests, which
check that S^T (M (S dnu + dS nu) + N) reproduces them.

Scalar methods use ``math`` (a single robot, fast). The reduced dynamics and their inverse are
plain arithmetic: they take floats or numpy arrays alike, and ``batch_model`` makes a model whose
parameters are (N,) arrays, one robot each (the batched laws and simulation use it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from types import SimpleNamespace

import numpy as np

from wmr_controller.common.angles import quaternion_yaw, yaw_quaternion
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import number

# name: (unit, what it is, strictly positive); None: any sign (cg_offset), else >= 0
ROBOT_PARAMETERS = {
    "mass": ("kg", "mass of the whole robot", True),
    "inertia_z": ("kg m^2", "yaw inertia about the CG", True),
    "wheel_radius": ("m", "driven wheel radius r", True),
    "wheel_separation": ("m", "distance 2b between the driven wheels' contact points", True),
    "cg_offset": ("m", "CG ahead of the axle midpoint, d (0: on the axle)", None),
    "wheel_inertia": ("kg m^2", "per wheel: wheel + rotor reflected through the gearbox", False),
    "wheel_viscous_friction": ("N m s/rad", "per wheel, viscous friction c", False),
    "max_wheel_torque": ("N m", "per wheel motor torque limit", True),
}


@dataclass(frozen=True)
class RobotParameters:
    """Physical parameters, SI units (ROBOT_PARAMETERS; config/bearcat_iii.yaml for the
    Bearcat III values)."""

    mass: float
    inertia_z: float
    wheel_radius: float
    wheel_separation: float
    cg_offset: float
    wheel_inertia: float
    wheel_viscous_friction: float
    max_wheel_torque: float

    def __post_init__(self):
        for name, (_, _, strict) in ROBOT_PARAMETERS.items():
            value = number(
                getattr(self, name),
                f"robot.{name}",
                None if strict is None else 0.0,
                exclusive_minimum=bool(strict),
            )
            object.__setattr__(self, name, value)

    @classmethod
    def from_mapping(cls, data, where: str = "robot") -> RobotParameters:
        if not isinstance(data, dict):
            raise ConfigError(f"{where}: expected a mapping of robot parameters, got {data!r}")
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ConfigError(f"{where}.{unknown[0]}: unknown robot parameter")
        missing = [n for n in names if n not in data]
        if missing:
            raise ConfigError(f"{where}.{missing[0]}: missing")
        try:
            return cls(**{n: data[n] for n in names})
        except ConfigError as exc:
            raise ConfigError(str(exc).replace("robot.", f"{where}.", 1)) from None

    def scaled(self, **factors: float) -> RobotParameters:
        """A copy with some parameters multiplied, e.g. ``scaled(mass=1.2)``."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        for name, factor in factors.items():
            values[name] *= factor
        return RobotParameters(**values)


def velocity_from_body_twist(yaw, vx_body, vy_body, omega):
    """dq = [R(yaw) [vx, vy], omega]: the world velocity of a point moving at (vx, vy) in the
    body frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * vx_body - s * vy_body, s * vx_body + c * vy_body, omega


class DiffDriveModel:
    """The one model of the robot: plant physics and the controller's computed torque."""

    def __init__(self, params: RobotParameters):
        self.params = params
        p = params
        self.r = p.wheel_radius
        self.b = 0.5 * p.wheel_separation
        self.d = p.cg_offset
        self.m = p.mass
        k = 2.0 * p.wheel_inertia / p.wheel_radius**2  # wheel spin inertia seen by v
        self.k_wheel = k
        self.reduced_mass = p.mass + k  # m_v
        self.reduced_inertia = p.inertia_z + p.mass * self.d**2 + k * self.b**2  # I_w
        self.f_wheel = 2.0 * p.wheel_viscous_friction / p.wheel_radius**2
        self.max_wheel_torque = p.max_wheel_torque

    # ---- matrices of eq. 1 in q = [x_c, y_c, theta] ---------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        c, s = math.cos(q[2]), math.sin(q[2])
        h = np.array([c, s, 0.0])
        M = np.diag([self.m, self.m, self.params.inertia_z])
        M += self.k_wheel * np.outer(h, h)
        M[2, 2] += self.k_wheel * self.b**2
        return M

    def nonlinear_terms(self, q, dq) -> np.ndarray:
        """N(q, dq): Coriolis/centripetal terms of M(q) plus viscous wheel friction."""
        c, s = math.cos(q[2]), math.sin(q[2])
        dx, dy, dth = dq
        v_h = c * dx + s * dy  # speed along the heading
        w_h = -s * dx + c * dy  # speed across it
        k = self.k_wheel
        f = self.f_wheel
        return np.array(
            [
                k * dth * (-s * v_h + c * w_h) + f * v_h * c,
                k * dth * (c * v_h + s * w_h) + f * v_h * s,
                -k * v_h * w_h + f * self.b**2 * dth,
            ]
        )

    def input_matrix(self, q) -> np.ndarray:
        """B(q): generalized force of [tau_left, tau_right]."""
        c, s = math.cos(q[2]), math.sin(q[2])
        return np.array([[c, c], [s, s], [-self.b, self.b]]) / self.r

    def constraint_matrix(self, q) -> np.ndarray:
        """A(q) (1x3): A dq is the lateral velocity of the axle midpoint."""
        return np.array([[-math.sin(q[2]), math.cos(q[2]), -self.d]])

    def admissible_basis(self, q) -> np.ndarray:
        """S(q) (3x2): dq = S nu for nu = [v, omega]; A S = 0."""
        c, s = math.cos(q[2]), math.sin(q[2])
        return np.array([[c, -self.d * s], [s, self.d * c], [0.0, 1.0]])

    # ---- reduced (v, omega) dynamics -----------------------------------------------------
    def reduced_acceleration(self, v, omega, tau_left, tau_right, g_d1=0.0, g_d2=0.0):
        """d[v, omega]/dt. Works on floats and on numpy arrays alike."""
        md = self.m * self.d
        force = (tau_left + tau_right) / self.r - self.f_wheel * v - g_d1
        moment = self.b * (tau_right - tau_left) / self.r - self.f_wheel * self.b**2 * omega - g_d2
        return (
            (md * omega * omega + force) / self.reduced_mass,
            (moment - md * omega * v) / self.reduced_inertia,
        )

    def inverse_reduced_dynamics(self, v, omega, dv, domega):
        """[tau_left, tau_right] giving d[v, omega]/dt = [dv, domega] with no disturbance: the
        inverse of ``reduced_acceleration`` (floats or arrays)."""
        md, r, b, f = self.m * self.d, self.r, self.b, self.f_wheel
        total = r * (self.reduced_mass * dv - md * omega * omega + f * v)
        diff = (r / b) * (self.reduced_inertia * domega + md * omega * v + f * b * b * omega)
        return 0.5 * (total - diff), 0.5 * (total + diff)

    def projected_disturbance(self, theta, tau_d):
        """g_d = S(q)^T tau_d for a generalized disturbance tau_d = [f_x, f_y, m_z]."""
        return self.projected_at(math.cos(theta), math.sin(theta), tau_d)

    def kinetic_energy(self, v, omega):
        return 0.5 * (self.reduced_mass * v * v + self.reduced_inertia * omega * omega)

    def velocity_from_twist(self, theta, v, omega):
        """dq = S(q) nu."""
        return self.velocity_at(math.cos(theta), math.sin(theta), v, omega)

    def velocity_at(self, c, s, v, omega):
        """dq = S(q) nu with c, s = cos, sin of the heading given (floats or arrays)."""
        return (v * c - self.d * omega * s, v * s + self.d * omega * c, omega)

    def twist_from_velocity(self, theta, dq):
        """nu from dq (least squares: exact when dq is admissible)."""
        c, s = math.cos(theta), math.sin(theta)
        return c * dq[0] + s * dq[1], dq[2]

    def body_twist(self, v, omega):
        """The CG's twist in base_link (the frame at the CG, x forward): what /odom carries.
        The CG, d ahead of the axle, moves sideways at d omega."""
        return v, self.d * omega, omega

    def measured(self, x, y, theta, v, omega):
        """(q, dq) of the CG as a controller reconstructs them from /odom: the yaw through its
        unit quaternion, dq from the body twist (velocity_from_body_twist). The offline loop
        measures the same way, so that lockstep runs equal it to the last bit."""
        yaw = quaternion_yaw(*yaw_quaternion(theta))
        return (x, y, yaw), velocity_from_body_twist(yaw, *self.body_twist(v, omega))

    def wheel_rates(self, v, omega):
        return (v - self.b * omega) / self.r, (v + self.b * omega) / self.r

    # ---- computed torque -------------------------------------------------------------------
    def generalized_force(self, q, dq, accel):
        """tau3 = M(q) accel + N(q, dq): the paper's eq. 4-6 before the wheel mapping."""
        return self.generalized_force_at(math.cos(q[2]), math.sin(q[2]), dq, accel)

    def generalized_force_at(self, c, s, dq, accel):
        """generalized_force with c, s = cos, sin of the heading given (floats or arrays)."""
        dx, dy, dth = dq
        ax, ay, ath = accel
        k, f, b = self.k_wheel, self.f_wheel, self.b
        v_h = c * dx + s * dy
        w_h = -s * dx + c * dy
        a_h = k * (c * ax + s * ay)  # k h h^T accel, along h
        return (
            self.m * ax + a_h * c + k * dth * (-s * v_h + c * w_h) + f * v_h * c,
            self.m * ay + a_h * s + k * dth * (c * v_h + s * w_h) + f * v_h * s,
            (self.params.inertia_z + k * b * b) * ath - k * v_h * w_h + f * b * b * dth,
        )

    def wheel_torques(self, theta, tau3):
        """tau_w = (S^T B)^-1 S^T tau3: the projection onto the admissible motions.

        S^T tau3 is the part of the generalized force that does work on admissible motions;
        the remainder, along A^T, is absorbed by the constraint (the tyres' lateral grip).
        """
        return self.wheel_torques_at(math.cos(theta), math.sin(theta), tau3)

    def wheel_torques_at(self, c, s, tau3):
        """wheel_torques with c, s = cos, sin of the heading given (floats or arrays)."""
        g1, g2 = self.projected_at(c, s, tau3)
        half_r = 0.5 * self.r
        return half_r * (g1 - g2 / self.b), half_r * (g1 + g2 / self.b)

    def projected_at(self, c, s, tau3):
        """S(q)^T tau3: a generalized force [f_x, f_y, m_z] on the admissible motions [v, omega]
        (c, s = cos, sin of the heading; floats or arrays)."""
        return c * tau3[0] + s * tau3[1], self.d * (-s * tau3[0] + c * tau3[1]) + tau3[2]

    def input_force_at(self, c, s, tau_left, tau_right):
        """B(q) tau: the generalized force of the wheel torques [left, right]."""
        total, diff = (tau_left + tau_right) / self.r, self.b * (tau_right - tau_left) / self.r
        return total * c, total * s, diff

    def saturate(self, tau_left, tau_right):
        lim = self.max_wheel_torque
        return min(max(tau_left, -lim), lim), min(max(tau_right, -lim), lim)


def batch_model(params_list) -> DiffDriveModel:
    """One DiffDriveModel whose parameters are (N,) arrays, one entry per RobotParameters."""
    names = [f.name for f in fields(RobotParameters)]
    arrays = {n: np.array([getattr(p, n) for p in params_list], dtype=float) for n in names}
    return DiffDriveModel(SimpleNamespace(**arrays))
