"""Physics of the Bearcat III model against independent expectations."""

import math

import numpy as np
import pytest
from rk4_reference import BatchPlant, rk4_step
from scipy.optimize import fsolve

from wmr_controller.common.errors import ConfigError
from wmr_controller.model.dynamics import DiffDriveModel, RobotParameters, batch_model
from wmr_controller.model.integrator import Plant, RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file

BEARCAT = robot_from_parameter_file()


def frictionless(params=BEARCAT):
    return params.scaled(wheel_viscous_friction=0.0)


def test_reduced_dynamics_equal_projected_eq1():
    """S^T (M (S dnu + dS nu) + N) = S^T B tau: the q-form of eq. 1 and the reduced model agree."""
    model = DiffDriveModel(BEARCAT)
    rng = np.random.default_rng(1)
    for _ in range(20):
        th, v, w = rng.uniform(-3, 3), rng.uniform(-2, 2), rng.uniform(-2, 2)
        tau = rng.uniform(-50, 50, 2)
        q = np.array([0.3, -0.2, th])
        S = model.admissible_basis(q)
        dq = S @ [v, w]
        dv, dw = model.reduced_acceleration(v, w, tau[0], tau[1])
        dS = (
            np.array(
                [
                    [-math.sin(th), -model.d * math.cos(th)],
                    [math.cos(th), -model.d * math.sin(th)],
                    [0.0, 0.0],
                ]
            )
            * w
        )
        d2q = S @ [dv, dw] + dS @ [v, w]
        lhs = S.T @ (model.mass_matrix(q) @ d2q + model.nonlinear_terms(q, dq))
        rhs = S.T @ model.input_matrix(q) @ tau
        np.testing.assert_allclose(lhs, rhs, atol=1e-9)
        # the residual of eq. 1 lies along A^T: it is the constraint force
        resid = (
            model.mass_matrix(q) @ d2q + model.nonlinear_terms(q, dq) - model.input_matrix(q) @ tau
        )
        A = model.constraint_matrix(q)
        lam = (A @ resid) / (A @ A.T)
        np.testing.assert_allclose(resid, (A.T @ lam).ravel(), atol=1e-9)


def test_nonlinear_terms_from_finite_differences_of_mass_matrix():
    """N = dM/dt dq - 1/2 d/dq(dq^T M dq) + friction, with M differentiated numerically."""
    params = frictionless()
    model = DiffDriveModel(params)
    q = np.array([1.0, 2.0, 0.7])
    dq = np.array([0.4, -0.3, 0.9])  # any dq, also off the constraint
    eps = 1e-6
    dM_dth = (model.mass_matrix(q + [0, 0, eps]) - model.mass_matrix(q - [0, 0, eps])) / (2 * eps)
    expected = dM_dth * dq[2] @ dq - np.array([0, 0, 0.5 * dq @ dM_dth @ dq])
    np.testing.assert_allclose(model.nonlinear_terms(q, dq), expected, atol=1e-7)


def test_scalar_computed_torque_equals_matrix_form():
    model = DiffDriveModel(BEARCAT)
    rng = np.random.default_rng(2)
    for _ in range(10):
        q, dq, acc = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        tau3 = model.mass_matrix(q) @ acc + model.nonlinear_terms(q, dq)
        np.testing.assert_allclose(model.generalized_force(q, dq, acc), tau3, atol=1e-10)
        S, B = model.admissible_basis(q), model.input_matrix(q)
        tau_w = np.linalg.solve(S.T @ B, S.T @ tau3)
        np.testing.assert_allclose(model.wheel_torques(q[2], tau3), tau_w, atol=1e-10)


def test_zero_torque_conserves_kinetic_energy():
    model = DiffDriveModel(frictionless())
    plant = Plant(model, RobotState(v=1.2, omega=0.8), integration_step=0.001)
    e0 = model.kinetic_energy(1.2, 0.8)
    for _ in range(5000):
        plant.advance(0.0, 0.0, plant.integration_step)
    s = plant.state
    assert model.kinetic_energy(s.v, s.omega) == pytest.approx(e0, rel=1e-9)
    assert s.omega != pytest.approx(0.8, rel=1e-3)  # the CG offset couples v and omega


def test_power_balance_with_torque_and_friction():
    """dE/dt = tau_l dphi_l + tau_r dphi_r - c (dphi_l^2 + dphi_r^2), integrated."""
    model = DiffDriveModel(BEARCAT)
    c = BEARCAT.wheel_viscous_friction
    plant = Plant(model, RobotState(v=0.3, omega=-0.2), integration_step=0.0005)
    tl, tr = 12.0, -5.0
    work = 0.0
    e0 = model.kinetic_energy(0.3, -0.2)
    for _ in range(4000):
        s0 = plant.state
        wl0, wr0 = model.wheel_rates(s0.v, s0.omega)
        plant.advance(tl, tr, plant.integration_step)
        s1 = plant.state
        wl1, wr1 = model.wheel_rates(s1.v, s1.omega)
        p0 = tl * wl0 + tr * wr0 - c * (wl0**2 + wr0**2)
        p1 = tl * wl1 + tr * wr1 - c * (wl1**2 + wr1**2)
        work += 0.5 * (p0 + p1) * 0.0005
    s = plant.state
    assert model.kinetic_energy(s.v, s.omega) - e0 == pytest.approx(work, rel=1e-6)


def test_constraint_residual_stays_zero():
    model = DiffDriveModel(BEARCAT)
    plant = Plant(model, RobotState(theta=0.4, v=0.5, omega=0.3), integration_step=0.002)
    worst = 0.0
    for k in range(3000):
        plant.advance(30.0 * math.sin(0.01 * k), -20.0, plant.integration_step)
        s = plant.state
        dq = model.velocity_from_twist(s.theta, s.v, s.omega)
        worst = max(worst, abs(model.constraint_matrix([s.x, s.y, s.theta]) @ dq).item())
    assert worst <= 1e-12


def test_constant_torques_settle_at_independent_steady_state():
    model = DiffDriveModel(BEARCAT)
    tl, tr = 8.0, 10.0
    p = BEARCAT
    r, b, d, c, m = (
        p.wheel_radius,
        p.wheel_separation / 2,
        p.cg_offset,
        p.wheel_viscous_friction,
        p.mass,
    )

    def steady(x):  # the right-hand sides of the reduced equations, set to zero
        v, w = x
        return [
            m * d * w**2 + (tl + tr) / r - 2 * c * v / r**2,
            -m * d * w * v + b * (tr - tl) / r - 2 * c * b**2 * w / r**2,
        ]

    v_ss, w_ss = fsolve(steady, [1.0, 0.1])
    plant = Plant(model, RobotState(), integration_step=0.01)
    plant.advance(tl, tr, 600.0)
    s = plant.state
    assert s.v == pytest.approx(v_ss, rel=1e-6)
    assert s.omega == pytest.approx(w_ss, rel=1e-6)


def test_saturation_is_applied_by_the_plant():
    model = DiffDriveModel(frictionless())
    plant = Plant(model, RobotState(), integration_step=0.001)
    plant.advance(1e6, 1e6, 0.5)  # saturated at max_wheel_torque: only then is v this
    expected_v = 2 * BEARCAT.max_wheel_torque / BEARCAT.wheel_radius * 0.5 / model.reduced_mass
    assert plant.state.v == pytest.approx(expected_v, rel=1e-9)


def test_batched_plant_matches_single_robots():
    variants = [BEARCAT, BEARCAT.scaled(mass=1.2, inertia_z=0.8), BEARCAT.scaled(cg_offset=0.0)]
    model = batch_model(variants)
    start = np.array([[0, 0, 0.1, 0.5, 0.2, 0, 0]] * 3, dtype=float)
    batch = BatchPlant(model, start, 0.001)
    singles = [Plant(DiffDriveModel(p), RobotState.from_tuple(start[0]), 0.001) for p in variants]
    tl, tr = np.array([10.0, -70.0, 3.0]), np.array([5.0, 20.0, 3.0])
    for _ in range(200):
        batch.step(tl, tr)
        for i, plant in enumerate(singles):
            plant.advance(tl[i], tr[i], plant.integration_step)
    expected = np.array([plant.state.as_tuple() for plant in singles])
    np.testing.assert_allclose(batch.states, expected, rtol=0, atol=1e-12)


def test_rk4_is_fourth_order():
    model = DiffDriveModel(BEARCAT)
    start = (0.0, 0.0, 0.3, 0.8, 0.5, 0.0, 0.0)

    def run(h):
        s = start
        for _ in range(round(2.0 / h)):
            s = rk4_step(model, s, 20.0, -10.0, h)
        return np.array(s)

    ref = run(0.0005)
    err1 = np.max(np.abs(run(0.02) - ref))
    err2 = np.max(np.abs(run(0.01) - ref))
    assert 12.0 < err1 / err2 < 20.0  # 2^4 = 16


@pytest.mark.parametrize(
    "field,value",
    [
        ("mass", -1.0),
        ("wheel_radius", 0.0),
        ("inertia_z", float("nan")),
        ("mass", "heavy"),
        ("wheel_inertia", -0.1),
        ("max_wheel_torque", float("inf")),
    ],
)
def test_bad_robot_parameters_name_the_field(field, value):
    values = {f: getattr(BEARCAT, f) for f in BEARCAT.__dataclass_fields__}
    values[field] = value
    with pytest.raises(ConfigError, match=rf"robot\.{field}"):
        RobotParameters.from_mapping(values)


def test_incomplete_robot_mapping_names_the_missing_field():
    values = {f: getattr(BEARCAT, f) for f in BEARCAT.__dataclass_fields__}
    del values["cg_offset"]
    with pytest.raises(ConfigError, match=r"robot\.cg_offset: missing"):
        RobotParameters.from_mapping(values)


def test_non_finite_state_is_refused():
    model = DiffDriveModel(BEARCAT)
    with pytest.raises(ConfigError, match=r"state\.v"):
        Plant(model, RobotState(v=float("nan")))
    plant = Plant(model)
    with pytest.raises(ConfigError, match="wheel torque"):
        plant.advance(float("inf"), 0.0, 0.01)
    with pytest.raises(ConfigError, match="integration_step"):
        Plant(model, integration_step=0.0)


def test_unrolled_scalar_rk4_equals_the_generic_one():
    from wmr_controller.model.integrator import rk4_step_scalar  # noqa: PLC0415

    model = DiffDriveModel(BEARCAT)
    rng = np.random.default_rng(5)
    for _ in range(50):
        s = tuple(rng.uniform(-3, 3, 7))
        tl, tr, h = rng.uniform(-60, 60), rng.uniform(-60, 60), rng.uniform(1e-4, 0.05)
        g = tuple(rng.uniform(-5, 5, 2))
        np.testing.assert_allclose(
            rk4_step_scalar(model, s, tl, tr, h, g),
            rk4_step(model, s, tl, tr, h, g),
            rtol=1e-13,
            atol=1e-13,
        )


def test_fused_rk4_steps_equal_single_steps_bit_for_bit():
    """Plant.advance runs n steps in one loop (rk4_steps_scalar): the same floats as n calls
    of the single step, and as the disturbed path with a zero disturbance (g_d = 0)."""
    from wmr_controller.model.integrator import rk4_step_scalar, rk4_steps_scalar  # noqa: PLC0415

    model = DiffDriveModel(BEARCAT)
    rng = np.random.default_rng(11)
    for _ in range(40):
        s0 = tuple(float(v) for v in rng.uniform(-3, 3, 7))
        tl, tr, h = rng.uniform(-60, 60), rng.uniform(-60, 60), rng.uniform(1e-4, 0.01)
        n = int(rng.integers(1, 30))
        s = s0
        for _ in range(n):
            s = rk4_step_scalar(model, s, tl, tr, h)
        assert rk4_steps_scalar(model, s0, tl, tr, h, n) == s
        plant = Plant(model, RobotState.from_tuple(s0), integration_step=h)
        plant.advance(tl, tr, n * h)  # saturated, in n steps of (n h) / n
        tl, tr = model.saturate(tl, tr)
        s, h = s0, n * h / n
        for _ in range(n):
            s = rk4_step_scalar(model, s, tl, tr, h)
        assert plant.state.as_tuple() == s
