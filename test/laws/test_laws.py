"""Computed-torque laws in closed loop, against what the projected error dynamics predict.

The robot has two motors for three coordinates. What the paper's eq. 5 can impose is
S(q)^T M(q) (de2 + Kv de + Kp e) = 0 (two equations; the third direction is the constraint),
so the tests check: that projected equation, exact tracking of a feasible trajectory from a
consistent start, convergence of the components where it holds (heading with the CG on the
axle, along-track), and that a lateral offset is *not* removed.
"""

import dataclasses
import math

import numpy as np
import pytest

from wmr_controller.common.angles import wrap_angle
from wmr_controller.common.errors import ConfigError
from wmr_controller.laws.base import Gains
from wmr_controller.laws.paper import PdComputedTorque, PdDigitalComputedTorque, PidComputedTorque
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.flat import Circle, FigureEight, StraightLine
from wmr_controller.reference.paper import Hold
from wmr_controller.sim.closed_loop import simulate

BEARCAT = robot_from_parameter_file()
ON_AXLE = dataclasses.replace(BEARCAT, cg_offset=0.0)


def start_on(traj, model, offset=(0.0, 0.0, 0.0), dv=0.0, domega=0.0):
    q, dq, _ = traj.evaluate(0.0)
    v, w = model.twist_from_velocity(q[2], dq)
    return RobotState(q[0] + offset[0], q[1] + offset[1], q[2] + offset[2], v + dv, w + domega)


def test_exact_tracking_from_consistent_start_converges_with_step():
    """e == 0 solves the closed loop; the simulated error is only the integration error."""
    model = DiffDriveModel(BEARCAT)
    traj = FigureEight(size=2.0, peak_speed=0.5, cg_offset=BEARCAT.cg_offset)
    errors = []
    for h in (0.002, 0.001):
        law = PdComputedTorque(model, Gains.create(kp=4.0, kv=4.0))
        res = simulate(model, law, traj, 10.0, h, start_on(traj, model))
        assert not res.saturated.any()
        errors.append(np.max(np.abs(res.error)))
    assert errors[1] < 1e-4
    assert 1.6 < errors[0] / errors[1] < 2.5  # first order: the law is held over each step


def test_heading_error_follows_second_order_dynamics_with_cg_on_axle():
    """With d = 0 the heading row of S^T M (...) = 0 decouples: e_theta is the analytic ODE."""
    model = DiffDriveModel(ON_AXLE)
    traj = Circle(radius=3.0, speed=0.5, cg_offset=0.0)
    kp, kv = 6.0, 3.0
    law = PdComputedTorque(model, Gains.create(kp=kp, kv=kv))
    e0, de0 = 0.15, -0.1
    start = start_on(traj, model, offset=(0, 0, -e0), domega=-de0)
    res = simulate(model, law, traj, 6.0, 0.0005, start)
    assert not res.saturated.any()
    # e'' + kv e' + kp e = 0, underdamped: e = exp(-a t)(A cos(w t) + B sin(w t))
    a, w = kv / 2, math.sqrt(kp - kv**2 / 4)
    t = res.t
    expected = np.exp(-a * t) * (e0 * np.cos(w * t) + (de0 + a * e0) / w * np.sin(w * t))
    np.testing.assert_allclose(res.error[:, 2], expected, atol=2e-4)


@pytest.mark.parametrize("cg_offset", [0.0, 0.1, 0.3])
def test_projected_error_dynamics_hold(cg_offset):
    """S^T M (de2 + Kv de + Kp e) = 0 along the run, de2 by finite differences."""
    model = DiffDriveModel(dataclasses.replace(BEARCAT, cg_offset=cg_offset))
    traj = FigureEight(size=2.0, peak_speed=0.4, cg_offset=cg_offset)
    gains = Gains.create(kp=(3.0, 5.0, 4.0), kv=(2.0, 3.0, 4.0))
    law = PdComputedTorque(model, gains)
    res = simulate(model, law, traj, 4.0, 0.0005, start_on(traj, model, (0.1, 0.05, 0.1)))
    h = res.integration_step
    e, de = res.error, res.dq_d - res.dq
    dde = np.gradient(de, h, axis=0)
    kp, kv = np.array(gains.kp), np.array(gains.kv)
    worst, scale = 0.0, 0.0
    for k in range(10, len(res.t) - 10, 50):
        q = res.q[k]
        SM = model.admissible_basis(q).T @ model.mass_matrix(q)
        lhs = SM @ (dde[k] + kv * de[k] + kp * e[k])
        worst = max(worst, np.max(np.abs(lhs)))
        scale = max(scale, np.max(np.abs(SM @ (kp * e[k]))))
    assert worst < 2e-3 * scale


def test_along_track_and_heading_errors_converge_lateral_offset_persists():
    model = DiffDriveModel(ON_AXLE)
    traj = StraightLine(speed=0.5, heading=0.0, cg_offset=0.0)
    gains = Gains.create(kp=4.0, kv=4.0)
    # behind on the line (along-track error): converges on every axis
    res = simulate(
        model,
        PdComputedTorque(model, gains),
        traj,
        10.0,
        0.001,
        start_on(traj, model, offset=(-0.3, 0.0, 0.0)),
    )
    assert np.max(np.abs(res.error[-1])) < 1e-3
    # beside the line: the law cannot push sideways and keeps theta = theta_d, so the
    # lateral error stays (the paper's y axis, in miniature)
    res = simulate(
        model,
        PdComputedTorque(model, gains),
        traj,
        10.0,
        0.001,
        start_on(traj, model, offset=(0.0, 0.2, 0.0)),
    )
    assert res.error[-1, 1] == pytest.approx(-0.2, abs=1e-6)
    assert abs(res.error[-1, 0]) < 1e-3 and abs(res.error[-1, 2]) < 1e-6


def test_digital_law_approaches_continuous_as_period_shrinks():
    model = DiffDriveModel(BEARCAT)
    traj = FigureEight(size=2.0, peak_speed=0.4, cg_offset=BEARCAT.cg_offset)
    gains = Gains.create(kp=2.0, kv=1.0)
    start = start_on(traj, model, offset=(0.05, -0.03, 0.05))
    ref = simulate(model, PdComputedTorque(model, gains), traj, 8.0, 0.0005, start)
    gaps = []
    for period in (0.04, 0.02, 0.01, 0.005):
        law = PdDigitalComputedTorque(model, gains, sample_period=period)
        res = simulate(model, law, traj, 8.0, 0.0005, start)
        gaps.append(np.max(np.abs(res.q - ref.q)))
    assert all(a > b for a, b in zip(gaps, gaps[1:], strict=False))
    assert 1.5 < gaps[-2] / gaps[-1] < 2.6  # first order in T
    assert gaps[-1] < 1e-3


def test_saturation_is_honoured():
    model = DiffDriveModel(BEARCAT)
    law = PdComputedTorque(model, Gains.create(kp=500.0, kv=50.0))
    traj = StraightLine(speed=0.5, cg_offset=BEARCAT.cg_offset)
    res = simulate(model, law, traj, 3.0, 0.001, start_on(traj, model, offset=(-2.0, 1.0, 0.5)))
    assert res.saturated.any()
    assert np.max(np.abs(res.tau_wheels)) == pytest.approx(BEARCAT.max_wheel_torque)
    assert np.max(np.abs(res.tau_wheels)) <= BEARCAT.max_wheel_torque


def test_pid_removes_the_steady_heading_error_a_constant_disturbance_leaves_under_pd():
    """PD: e_ss = m_z / (I_w Kp) from e'' + Kv e' + Kp e = m_z / I_w; PID: e_ss = 0."""
    model = DiffDriveModel(ON_AXLE)
    traj = Hold((0.0, 0.0, 0.0))  # hold still
    m_z = 5.0
    pd = simulate(
        model,
        PdComputedTorque(model, Gains.create(kp=4.0, kv=4.0)),
        traj,
        20.0,
        0.002,
        RobotState(),
        disturbance=(0.0, 0.0, m_z),
    )
    expected = m_z / (model.reduced_inertia * 4.0)
    assert pd.error[-1, 2] == pytest.approx(expected, rel=1e-4)
    pid = simulate(
        model,
        PidComputedTorque(model, Gains.create(kp=4.0, kv=4.0, ki=2.0)),
        traj,
        20.0,
        0.002,
        RobotState(),
        disturbance=(0.0, 0.0, m_z),
    )
    assert abs(pid.error[-1, 2]) < 1e-3 * expected


def test_pid_anti_windup_stops_integrating_while_saturated():
    model = DiffDriveModel(BEARCAT)
    law = PidComputedTorque(model, Gains.create(kp=50.0, kv=10.0, ki=50.0))
    q, dq = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    far = (100.0, 0.0, 0.0)
    first = law.compute(q, dq, far, dq, dq, 0.02)
    assert first.saturated
    integral = list(law.integral)
    for _ in range(50):
        law.compute(q, dq, far, dq, dq, 0.02)
    assert law.integral == pytest.approx(integral)
    law.reset()
    assert law.integral == [0.0, 0.0, 0.0]


def test_wrap_angle():
    for a in (0.1, math.pi - 1e-9, 3 * math.pi, -7.0, 100.0):
        w = wrap_angle(a)
        assert -math.pi < w <= math.pi
        assert math.cos(w) == pytest.approx(math.cos(a)) and math.sin(w) == pytest.approx(
            math.sin(a), abs=1e-12
        )


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"kp": -1.0}, r"gains\.kp\.x"),
        ({"kv": [1.0, 2.0]}, r"gains\.kv: expected 3"),
        ({"ki": [1.0, float("nan"), 1.0]}, r"gains\.ki\.y"),
        ({"kp": "big"}, r"gains\.kp"),
        ({"kp": [1.0, -2.0, 0.0]}, r"gains\.kp\.y"),
    ],
)
def test_bad_gains_name_the_field(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        Gains.create(**kwargs)


def test_bad_law_inputs_are_refused():
    model = DiffDriveModel(BEARCAT)
    law = PdComputedTorque(model, Gains.create(kp=1.0))
    z = (0.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match=r"q\.theta"):
        law.compute((0.0, 0.0, float("nan")), z, z, z, z)
    with pytest.raises(ConfigError, match=r"dq_d\.x"):
        law.compute(z, z, z, (float("inf"), 0.0, 0.0), z)
    with pytest.raises(ConfigError, match="sample_period"):
        PdDigitalComputedTorque(model, Gains(), sample_period=0.0)
    with pytest.raises(ConfigError, match="sample_period"):
        PdDigitalComputedTorque(model, Gains(), sample_period=-0.02)
