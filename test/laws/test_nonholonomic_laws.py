"""point_ct and backstepping_ct (nonholonomic_laws.py) and the feasible reference.

Checked against independent expectations: the reduced dynamics run forwards (and the paper's
M, N, B formulation) for the inverse dynamics; the analytic second-order error of the
linearized point P; the analytic exponential decay of the backstepping velocity error, with
the Kanayama commands recomputed here from the trajectory's own axle motion; the projection
reproducing a feasible reference's heading; and the brief's figure-eight targets.
"""

import dataclasses
import math

import numpy as np
import pytest

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.laws.base import Gains
from wmr_controller.laws.nonholonomic import (
    BacksteppingComputedTorque,
    PointComputedTorque,
)
from wmr_controller.laws.paper import PdComputedTorque, PdDigitalComputedTorque, PidComputedTorque
from wmr_controller.laws.registry import LAW_TYPES, make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.feasibility import (
    NearestFeasibleReference,
    is_feasible,
    lateral_axle_speed,
    project_samples,
)
from wmr_controller.reference.flat import Circle, FigureEight
from wmr_controller.reference.paper import Hold, Quadratic, Sinusoid
from wmr_controller.sim.closed_loop import simulate
from wmr_controller.sim.scenario import load_scenario

BEARCAT = robot_from_parameter_file()
PLANT = DiffDriveModel(BEARCAT)
MISMATCH = DiffDriveModel(BEARCAT.scaled(mass=1.2, inertia_z=1.2))
EIGHT = FigureEight(size=2.0, peak_speed=0.5, cg_offset=BEARCAT.cg_offset)
T = 0.02


def point_law(model, period=T, **kw):
    kw.setdefault("gains", Gains.create(kp=49.0, kv=14.0))
    return PointComputedTorque(model, sample_period=period, **kw)


def backstepping_law(model, period=T, **kw):
    return BacksteppingComputedTorque(model, sample_period=period, **kw)


def start_on(traj, offset=(0.0, 0.0, 0.0), at_rest=False, dv=0.0, domega=0.0):
    q, dq, _ = traj.evaluate(0.0)
    v, w = (0.0, 0.0) if at_rest else PLANT.twist_from_velocity(q[2], dq)
    return RobotState(q[0] + offset[0], q[1] + offset[1], q[2] + offset[2], v + dv, w + domega)


def max_errors(res, t_from):
    keep = res.t >= t_from
    position = np.hypot(res.error[keep, 0], res.error[keep, 1]).max()
    return position, np.abs(res.error[keep, 2]).max()


def run_eight(law, start, duration=36.0, h=0.005):
    return simulate(PLANT, law, EIGHT, duration, h, start, control_period=T)


# ---- inverse dynamics ---------------------------------------------------------------------
def test_inverse_dynamics_inverts_the_reduced_dynamics_and_matches_the_paper_formulation():
    rng = np.random.default_rng(1)
    for d in (0.0, 0.1, 0.35):
        model = DiffDriveModel(dataclasses.replace(BEARCAT, cg_offset=d))
        for v, w, dv, dw, th in rng.uniform(-2.0, 2.0, (20, 5)):
            tl, tr = model.inverse_reduced_dynamics(v, w, dv, dw)
            assert model.reduced_acceleration(v, w, tl, tr) == pytest.approx((dv, dw), abs=1e-12)
            # second formulation: (S^T B)^-1 S^T (M d2q + N), d2q = S dnu + dS nu
            q = (0.3, -0.2, th)
            dq = model.velocity_from_twist(th, v, w)
            c, s = math.cos(th), math.sin(th)
            d2q = (
                c * dv - d * s * dw + w * (-s * v - d * c * w),
                s * dv + d * c * dw + w * (c * v - d * s * w),
                dw,
            )
            expected = model.wheel_torques(th, model.generalized_force(q, dq, d2q))
            assert (tl, tr) == pytest.approx(expected, rel=1e-10, abs=1e-9)


# ---- closed loop against analytic solutions -----------------------------------------------
def second_order(e0, de0, kp, kv, t):
    """e'' + kv e' + kp e = 0 (under- or critically damped)."""
    a = kv / 2.0
    w2 = kp - a * a
    if abs(w2) < 1e-12:
        return np.exp(-a * t) * (e0 + (de0 + a * e0) * t)
    w = math.sqrt(w2)
    return np.exp(-a * t) * (e0 * np.cos(w * t) + (de0 + a * e0) / w * np.sin(w * t))


def test_point_error_follows_the_decoupled_second_order_dynamics():
    """(PC3)-(PC5) with the exact model: each axis of P's error is the analytic ODE solution."""
    kp, kv, L = (9.0, 16.0, 0.0), (6.0, 5.0, 0.0), 0.25
    law = PointComputedTorque(PLANT, Gains.create(kp=kp, kv=kv), lookahead=L)
    start = start_on(EIGHT, offset=(0.02, -0.03, 0.04), dv=0.05, domega=-0.05)
    res = simulate(PLANT, law, EIGHT, 3.0, 0.0005, start)
    assert not res.saturated.any()
    ell = L - BEARCAT.cg_offset
    th, thd, w, wd = res.q[:, 2], res.q_d[:, 2], res.dq[:, 2], res.dq_d[:, 2]
    e = (
        res.q_d[:, :2]
        - res.q[:, :2]
        + ell * np.stack([np.cos(thd) - np.cos(th), np.sin(thd) - np.sin(th)], 1)
    )
    de = (
        res.dq_d[:, :2]
        - res.dq[:, :2]
        + ell * np.stack([-wd * np.sin(thd) + w * np.sin(th), wd * np.cos(thd) - w * np.cos(th)], 1)
    )
    for i in range(2):
        expected = second_order(e[0, i], de[0, i], kp[i], kv[i], res.t)
        np.testing.assert_allclose(e[:, i], expected, atol=2e-5)


def kanayama_commands(res, traj, kx, ky, kth):
    """(BS4) recomputed from the trajectory's axle motion (v_r = |dp|, omega_r = dth_d)."""
    d = BEARCAT.cg_offset
    p, dp, _ = traj.axle_motion(res.t)
    vr, wr = np.hypot(dp[:, 0], dp[:, 1]), res.dq_d[:, 2]
    th = res.q[:, 2]
    c, s = np.cos(th), np.sin(th)
    ex, ey = p[:, 0] - (res.q[:, 0] - d * c), p[:, 1] - (res.q[:, 1] - d * s)
    e1, e2 = c * ex + s * ey, -s * ex + c * ey
    e3 = np.angle(np.exp(1j * (res.q_d[:, 2] - th)))
    return vr * np.cos(e3) + kx * e1, wr + vr * (ky * e2 + kth * np.sin(e3))


def test_backstepping_velocity_error_decays_exponentially():
    """(BS7) with the exact model: d/dt (nu_c - nu) = -K4 (nu_c - nu), so each component is
    its initial value times exp(-k t) - which holds only if (BS6) is the true derivative."""
    gains = {"k_x": 3.0, "k_y": 36.0, "k_theta": 12.0, "k_v": 5.0, "k_omega": 4.0}
    law = BacksteppingComputedTorque(PLANT, **gains)
    start = start_on(EIGHT, offset=(0.015, -0.005, 0.1), dv=0.03)
    res = simulate(PLANT, law, EIGHT, 2.0, 0.0005, start)
    assert not res.saturated.any()
    v_c, w_c = kanayama_commands(res, EIGHT, gains["k_x"], gains["k_y"], gains["k_theta"])
    v = np.cos(res.q[:, 2]) * res.dq[:, 0] + np.sin(res.q[:, 2]) * res.dq[:, 1]
    zv, zw = v_c - v, w_c - res.dq[:, 2]
    assert abs(zv[0]) > 0.01 and abs(zw[0]) > 0.1  # a real transient
    np.testing.assert_allclose(zv, zv[0] * np.exp(-gains["k_v"] * res.t), atol=1e-4)
    np.testing.assert_allclose(zw, zw[0] * np.exp(-gains["k_omega"] * res.t), atol=1e-3)


@pytest.mark.parametrize("make", [point_law, backstepping_law])
def test_exact_tracking_from_consistent_start_is_integration_error(make):
    errors = []
    for h in (0.002, 0.001):
        law = make(PLANT, period=None)  # continuous: evaluated at every step
        res = simulate(PLANT, law, EIGHT, 8.0, h, start_on(EIGHT))
        errors.append(np.abs(res.error).max())
    assert errors[1] < 1e-4
    assert 1.6 < errors[0] / errors[1] < 2.5  # first order: the law is held over each step


@pytest.mark.parametrize("make", [point_law, backstepping_law])
def test_converges_from_an_initial_offset_through_saturation(make):
    """0.42 m and 0.3 rad off, at rest: position and heading converge (P's heading is its
    internal dynamics, stable driving forwards)."""
    law = make(PLANT)
    res = run_eight(law, start_on(EIGHT, offset=(-0.3, 0.3, 0.3), at_rest=True), duration=12.0)
    assert res.saturated[:50].any()
    position, heading = max_errors(res, 8.0)
    assert position < 1e-3 and heading < 5e-3


# ---- the brief's figure-eight targets -----------------------------------------------------
@pytest.fixture(scope="module")
def paper_best():
    """Best max position error (after 3 s) of the paper's laws, tuned kp = kv = 4, T = 20 ms."""
    best = {}
    for key, model in (("exact", PLANT), ("mismatch", MISMATCH)):
        laws = (
            PdComputedTorque(model, Gains.create(kp=4.0, kv=4.0), sample_period=T),
            PidComputedTorque(model, Gains.create(kp=4.0, kv=4.0, ki=1.0), sample_period=T),
            PdDigitalComputedTorque(model, Gains.create(kp=4.0, kv=4.0), sample_period=T),
        )
        start = start_on(EIGHT, at_rest=True)
        best[key] = min(max_errors(run_eight(law, start), 3.0)[0] for law in laws)
    return best


@pytest.mark.parametrize("make", [point_law, backstepping_law])
def test_figure_eight_targets_with_the_exact_model(make, paper_best):
    res = run_eight(make(PLANT), start_on(EIGHT, at_rest=True))
    position, heading = max_errors(res, 3.0)
    assert position <= 5e-3 and heading <= 5e-3
    assert position * 10.0 <= paper_best["exact"]


@pytest.mark.parametrize("make", [point_law, backstepping_law])
def test_figure_eight_targets_with_mass_and_inertia_20_percent_off(make, paper_best):
    res = run_eight(make(MISMATCH), start_on(EIGHT, at_rest=True))
    position, _ = max_errors(res, 3.0)
    assert position <= 2e-2
    assert position * 10.0 <= paper_best["mismatch"]


# ---- saturation and anti-windup -------------------------------------------------------------
@pytest.mark.parametrize("make", [point_law, backstepping_law])
def test_saturation_scales_both_torques_keeping_their_ratio(make):
    strong = DiffDriveModel(dataclasses.replace(BEARCAT, max_wheel_torque=1e9))
    q, dq = (0.0, 0.0, 0.3), PLANT.velocity_from_twist(0.3, 0.2, 0.1)
    q_d, dq_d, d2q_d = EIGHT.evaluate(0.0)
    q_d = (q_d[0] + 0.8, q_d[1] - 0.5, q_d[2])
    free = make(strong).compute(q, dq, q_d, dq_d, d2q_d, T)
    out = make(PLANT).compute(q, dq, q_d, dq_d, d2q_d, T)
    peak = max(abs(t) for t in free.tau_wheels)
    assert not free.saturated and peak > 2 * BEARCAT.max_wheel_torque
    assert out.saturated
    k = BEARCAT.max_wheel_torque / peak
    assert out.tau_wheels == pytest.approx([k * t for t in free.tau_wheels], rel=1e-12)
    assert max(abs(t) for t in out.tau_wheels) == pytest.approx(BEARCAT.max_wheel_torque)


def test_point_integrator_does_not_wind_up_while_saturated():
    law = point_law(PLANT, gains=Gains.create(kp=49.0, kv=14.0, ki=20.0))
    z = (0.0, 0.0, 0.0)
    far = (50.0, 20.0, 0.0)
    assert law.compute(z, z, far, z, z, T).saturated
    held = list(law.integral)
    for _ in range(50):
        assert law.compute(z, z, far, z, z, T).saturated
    assert law.integral == pytest.approx(held)
    near = (1e-3, 0.0, 0.0)
    assert not law.compute(z, z, near, z, z, T).saturated
    assert law.integral[0] > held[0]  # integrates again once unsaturated
    law.reset()
    assert law.integral == [0.0, 0.0]


def test_point_pid_removes_the_steady_error_pd_leaves_under_a_constant_force():
    """At rest on a held pose with a force f along the heading: PD leaves f / (m_v kp)."""
    force, kp = 30.0, 9.0
    hold = Hold((0.0, 0.0, 0.0))
    runs = {}
    for ki in (0.0, 4.0):
        law = point_law(PLANT, gains=Gains.create(kp=kp, kv=6.0, ki=ki))
        res = simulate(PLANT, law, hold, 25.0, 0.005, RobotState(), T, (force, 0.0, 0.0))
        runs[ki] = res.error[-1, 0]
    assert runs[0.0] == pytest.approx(force / (PLANT.reduced_mass * kp), rel=2e-3)
    assert abs(runs[4.0]) < 1e-3 * runs[0.0]


# ---- infeasible references ----------------------------------------------------------------
def test_lateral_axle_speed_is_the_trajectory_feasibility_residual():
    for traj in (Sinusoid(0.3), Quadratic(0.1, 0.2, 0.3), EIGHT):
        for t in (0.0, 0.7, 2.9):
            q, dq, _ = traj.evaluate(t)
            expected = traj.feasibility_residual(t, 0.1)
            assert lateral_axle_speed(q, dq, 0.1) == pytest.approx(float(expected), abs=1e-15)


def test_projection_of_a_feasible_reference_reproduces_its_heading():
    """(FR2) has a unique solution: started on the figure-eight's heading it stays on it, up
    to the Hermite/RK4 error, fourth order in the sample period."""
    gaps = []
    for period in (0.04, 0.02):
        t = np.arange(0.0, 20.0, period)
        q, dq, d2q = EIGHT.evaluate(t)
        pq, pdq, pd2q = project_samples(q, dq, d2q, t, BEARCAT.cg_offset)
        np.testing.assert_array_equal(pq[:, :2], q[:, :2])
        gaps.append([np.abs(a[:, 2] - b[:, 2]).max() for a, b in ((pq, q), (pdq, dq), (pd2q, d2q))])
    assert max(gaps[1]) < 1e-7
    assert all(a / b > 10.0 for a, b in zip(gaps[0], gaps[1], strict=True))


def test_projection_of_the_paper_sinusoid_is_feasible_and_consistent():
    d = BEARCAT.cg_offset
    t = np.arange(0.0, 30.0, T)
    q, dq, d2q = Sinusoid(0.01).evaluate(t)
    pq, pdq, pd2q = project_samples(q, dq, d2q, t, d)
    lateral = [lateral_axle_speed(a, b, d) for a, b in zip(pq, pdq, strict=True)]
    assert np.max(np.abs(lateral)) < 1e-15
    np.testing.assert_array_equal(pq[:, :2], q[:, :2])  # the CG path is kept
    # heading, rate and acceleration are consistent: the increments of theta are the
    # end-corrected trapezoid of its derivatives (exact for cubics), those of the rate the
    # trapezoid of d2theta, within T^3/12 max|d3theta| (d3theta by differences, doubled)
    th, w, a = pq[:, 2], pdq[:, 2], pd2q[:, 2]
    corrected = T * (w[1:] + w[:-1]) / 2 + T * T * (a[:-1] - a[1:]) / 12
    np.testing.assert_allclose(np.diff(th), corrected, rtol=0, atol=1e-9)
    bound = 2 * T**3 / 12 * np.abs(np.diff(a) / T).max()
    np.testing.assert_allclose(np.diff(w), T * (a[1:] + a[:-1]) / 2, rtol=0, atol=bound)


def test_projection_with_the_cg_on_the_axle_takes_the_tangent_and_holds_at_rest():
    circle = Circle(radius=2.0, speed=0.5, cg_offset=0.0)
    t = np.arange(0.0, 10.0, T)
    q, dq, d2q = circle.evaluate(t)
    pq, pdq, _ = project_samples(q, dq, d2q, t, 0.0)
    np.testing.assert_allclose(pq[:, 2], q[:, 2], atol=1e-12)
    np.testing.assert_allclose(pdq[:, 2], dq[:, 2], atol=1e-12)
    proj = NearestFeasibleReference(0.0, hold_speed=1e-3)
    proj((0.0, 0.0, 0.7), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    out = proj((0.0, 0.0, -2.0), (1e-4, -1e-4, 3.0), (0.0, 0.0, 0.0), T)
    assert out[0][2] == 0.7 and out[1][2] == 0.0  # below hold_speed: heading held


@pytest.mark.parametrize("make", [point_law, backstepping_law])
def test_infeasible_paper_sinusoid_is_detected_and_the_projection_tracked(make):
    traj = Sinusoid(0.01)
    q, dq, _ = traj.evaluate(math.pi / 2)
    assert not is_feasible(q, dq, BEARCAT.cg_offset, 1e-3)
    law = make(PLANT)
    res = simulate(PLANT, law, traj, 20.0, 0.005, RobotState(0.0, 0.01), T)
    assert law.infeasible_reference_seen and law.reference_infeasible
    assert np.all(np.isfinite(res.q)) and np.abs(res.q[:, :2]).max() < 0.05
    k = np.arange(0, len(res.t), round(T / res.integration_step))
    qd, dqd, d2qd = traj.evaluate(res.t[k])
    pq, _, _ = project_samples(qd, dqd, d2qd, res.t[k], BEARCAT.cg_offset)
    gap = pq - res.q[k]
    gap[:, 2] = np.angle(np.exp(1j * gap[:, 2]))
    late = res.t[k] >= 5.0
    assert np.abs(gap[late, :2]).max() < 1e-4 and np.abs(gap[late, 2]).max() < 2e-3
    assert np.abs(pq[:, 2] - qd[:, 2]).max() > 0.1  # the projection really differs


def test_projection_hands_back_to_a_feasible_reference_that_joins_it():
    law = backstepping_law(PLANT)
    q, dq, d2q = Sinusoid(0.3).evaluate(1.0)
    law.reference(q, dq, d2q, 0.0)
    assert law.projecting and law.infeasible_reference_seen
    (_, _, th), _, _ = law.reference(q, dq, d2q, T)
    joined = ((0.5, 0.2, th + 0.01), PLANT.velocity_from_twist(th + 0.01, 0.3, 0.1), (0, 0, 0))
    assert is_feasible(joined[0], joined[1], BEARCAT.cg_offset)
    assert law.reference(*joined, T)[0][2] != joined[0][2]  # 10 mrad apart: still projecting
    assert law.projecting
    th = law.projector.theta
    joined = ((0.5, 0.2, th), PLANT.velocity_from_twist(th, 0.3, 0.1), (0.0, 0.0, 0.0))
    assert law.reference(*joined, 0.0) == joined  # met (same instant): the given one again
    assert not law.projecting and law.infeasible_reference_seen
    law.reset()
    assert not law.infeasible_reference_seen


def test_feasible_reference_is_not_projected():
    law = backstepping_law(PLANT)
    run_eight(law, start_on(EIGHT), duration=5.0)
    assert not law.infeasible_reference_seen


# ---- configuration --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "spec,match",
    [
        ({"type": "point_ct", "kp": -1.0}, r"^controller\.kp\.x: must be >= 0"),
        ({"type": "point_ct", "kv": [1.0, -2.0, 0.0]}, r"^controller\.kv\.y"),
        ({"type": "point_ct", "lookahead": 0.0}, r"^controller\.lookahead: must be >= 0.001"),
        ({"type": "point_ct", "lookahead": -0.1}, r"^controller\.lookahead: must be >= 0.001"),
        ({"type": "point_ct", "integral_limit": -1.0}, r"^controller\.integral_limit"),
        ({"type": "point_ct", "sample_period": 0.0}, r"^controller\.sample_period"),
        ({"type": "point_ct", "feasibility_tol": 0.0}, r"^controller\.feasibility_tol"),
        ({"type": "backstepping_ct", "k_y": -1.0}, r"^controller\.k_y: must be >= 0"),
        ({"type": "backstepping_ct", "k_x": "fast"}, r"^controller\.k_x: expected a number"),
        ({"type": "backstepping_ct", "k_v": float("nan")}, r"^controller\.k_v"),
        ({"type": "backstepping_ct", "kp": 1.0}, r"^controller\.kp: unknown key"),
        ({"type": "backstepping_ct", "hold_speed": -1.0}, r"^controller\.hold_speed"),
    ],
)
def test_bad_settings_name_the_field(spec, match):
    with pytest.raises(ConfigError, match=match):
        make_law(spec, PLANT)


def test_cg_behind_the_axle_and_bad_inputs_are_refused():
    behind = DiffDriveModel(dataclasses.replace(BEARCAT, cg_offset=-0.05))
    with pytest.raises(ConfigError, match=r"^controller\.robot\.cg_offset"):
        make_law({"type": "backstepping_ct"}, behind)
    law = make_law({"type": "point_ct"}, PLANT)
    z = (0.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match=r"q\.theta"):
        law.compute((0.0, 0.0, float("nan")), z, z, z, z)


@pytest.mark.parametrize("kind", ["point_ct", "backstepping_ct"])
def test_settings_are_spec_keys_and_a_node_style_spec_builds(kind):
    cls = LAW_TYPES[kind]
    spec = {"type": kind, "sample_period": T}
    for st in cls.settings:
        assert st.name in cls.spec_keys()
        st.check(st.default_value)  # the default passes its own range
        spec[st.name] = st.default_value
    for key in ("kp", "kv", "ki"):
        if key in cls.spec_keys():
            spec[key] = [2.0, 2.0, 1.0]
    law = make_law(spec, PLANT)
    assert law.name == kind and law.sample_period == T


def test_shipped_controller_scenarios_load():
    files = sorted((CONFIG_DIR / "controllers").glob("*.yaml"))
    assert len(files) >= 6
    for path in files:
        scenario = load_scenario(path)
        assert scenario.law().sample_period == pytest.approx(T)
