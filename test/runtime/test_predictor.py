"""The state predictor against closed-form motions and the plant core, and how the controller
core uses it (inert in lockstep, the law on the state and reference of the acting instant)."""

import math

import numpy as np
import pytest

from wmr_controller.laws.registry import make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.flat import Circle
from wmr_controller.reference.sampled import SampledTrajectory
from wmr_controller.runtime.controller import NS, Reference, TrackingController
from wmr_controller.runtime.controller_params import build_predictor, controller_spec
from wmr_controller.runtime.predictor import StatePredictor
from wmr_sim.plant import PlantSimulator

MODEL = DiffDriveModel(robot_from_parameter_file())
TAU = MODEL.reduced_mass / MODEL.f_wheel  # s: time constant of v under viscous friction


def cg_velocity(theta, v, omega):
    return MODEL.velocity_from_twist(theta, v, omega)


def test_a_zero_horizon_returns_the_odometry_itself():
    p = StatePredictor(MODEL, 0.0)
    p.command_sent(0, (10.0, -3.0))
    q, dq = (1.0, 2.0, 0.3), cg_velocity(0.3, 0.4, 0.1)
    for target in (5 * NS, 4 * NS):  # at the stamp, and before it
        got_q, got_dq = p.predict(5 * NS, q, dq, target)
        assert got_q is q and got_dq is dq
    assert p.predictions == 0


def test_coasting_straight_decays_as_viscous_friction_says():
    """No torque, omega = 0: v = v0 exp(-t / tau), x = x0 + v0 tau (1 - exp(-t / tau)) along
    the heading, tau = m_v / f (wmr_controller/model/dynamics.py)."""
    p = StatePredictor(MODEL)  # no command sent: zero torque
    theta, v0 = 0.7, 0.5
    q, dq = p.predict(0, (1.0, -1.0, theta), cg_velocity(theta, v0, 0.0), int(0.137 * NS))
    t = 0.137
    s = v0 * TAU * (1.0 - math.exp(-t / TAU))
    assert q[0] == pytest.approx(1.0 + s * math.cos(theta), abs=1e-12)
    assert q[1] == pytest.approx(-1.0 + s * math.sin(theta), abs=1e-12)
    assert q[2] == pytest.approx(theta, abs=1e-15)
    assert MODEL.twist_from_velocity(q[2], dq)[0] == pytest.approx(v0 * math.exp(-t / TAU), 1e-12)


def test_a_command_acts_from_its_sample_instant_plus_the_latency():
    """Straight line, torque T on each wheel from t_c = t_sent + L: v relaxes to
    v_inf = 2 T / (r f) from then on (closed form, piecewise)."""
    latency = 0.03
    p = StatePredictor(MODEL, latency)
    p.command_sent(int(0.05 * NS), (4.0, 4.0))  # acts from 0.08 s
    v_inf = 8.0 / (MODEL.r * MODEL.f_wheel)
    v0, t1 = 0.2, 0.2
    q, dq = p.predict(0, (0.0, 0.0, 0.0), cg_velocity(0.0, v0, 0.0), int(t1 * NS))
    tc = 0.08
    v_c = v0 * math.exp(-tc / TAU)
    x_c = v0 * TAU * (1 - math.exp(-tc / TAU))
    dt = t1 - tc
    v1 = v_inf + (v_c - v_inf) * math.exp(-dt / TAU)
    x1 = x_c + v_inf * dt + (v_c - v_inf) * TAU * (1 - math.exp(-dt / TAU))
    assert dq[0] == pytest.approx(v1, rel=1e-12)
    assert q[0] == pytest.approx(x1, rel=1e-11)
    assert q[1] == pytest.approx(0.0, abs=1e-15)


def test_steady_turn_stays_on_its_circle():
    """The torques of a steady turn (inverse dynamics at zero acceleration): the axle point
    runs on a circle of radius v / omega at omega, the CG d ahead of it."""
    v, omega = 0.4, 0.5
    tau = MODEL.inverse_reduced_dynamics(v, omega, 0.0, 0.0)
    p = StatePredictor(MODEL)
    p.command_sent(-NS, tau)
    theta0 = 0.2
    radius = v / omega
    axle0 = np.array([0.0, 0.0])
    centre = axle0 + radius * np.array([-math.sin(theta0), math.cos(theta0)])
    cg0 = axle0 + MODEL.d * np.array([math.cos(theta0), math.sin(theta0)])
    t = 1.234
    q, dq = p.predict(0, (*cg0, theta0), cg_velocity(theta0, v, omega), int(t * NS))
    th = theta0 + omega * t
    axle = centre + radius * np.array([math.sin(th), -math.cos(th)])
    cg = axle + MODEL.d * np.array([math.cos(th), math.sin(th)])
    assert q[2] == pytest.approx(th, abs=1e-10)
    assert np.hypot(q[0] - cg[0], q[1] - cg[1]) < 1e-9
    np.testing.assert_allclose(dq, cg_velocity(th, v, omega), atol=1e-10)


def test_prediction_equals_the_plant_core_fed_the_same_commands():
    """A turning, accelerating robot under switching commands: the prediction (2 ms RK4,
    split at the switches) against PlantSimulator (1 ms steps, advance_to / set_command)."""
    latency = 0.013
    p = StatePredictor(MODEL, latency)
    plant = PlantSimulator(MODEL, RobotState(0.3, -0.2, 1.0, 0.35, -0.2), 0.001, 10.0)
    commands = [(0, (12.0, 3.0)), (20, (-5.0, 20.0)), (40, (60.0, 61.0)), (60, (-70.0, 0.0))]
    for ms, tau in commands:
        p.command_sent(ms * 1_000_000, tau)
    s = plant.plant.state
    stamp = 25 * 1_000_000  # the odometry is stamped after the first switch
    events = [(ms * 1_000_000 + int(latency * NS), tau) for ms, tau in commands]
    plant.set_command(p.torque_at(stamp), 0)
    plant.time_ns = stamp
    q0 = (s.x, s.y, s.theta)
    target = 90 * 1_000_000
    for at, tau in events:
        if stamp < at < target:
            plant.advance_to(at)
            plant.set_command(MODEL.saturate(*tau), at)  # the law's output is saturated
    plant.advance_to(target)
    q, dq = p.predict(stamp, q0, cg_velocity(s.theta, s.v, s.omega), target)
    e = plant.plant.state
    np.testing.assert_allclose(q, (e.x, e.y, e.theta), atol=1e-9)
    np.testing.assert_allclose(dq, cg_velocity(e.theta, e.v, e.omega), atol=1e-9)


def test_the_history_keeps_what_a_prediction_can_need():
    p = StatePredictor(MODEL, 0.01)
    for k in range(10):
        p.command_sent(
            k * 20_000_000, (float(k), float(k)), keep_from_ns=k * 20_000_000 - 50_000_000
        )
    starts = [s for s, _ in p.commands()]
    # the command acting at the oldest usable instant (130 ms) and every later one
    assert starts[0] <= 130_000_000 < starts[1]
    assert p.torque_at(130_000_000) == (6.0, 6.0)
    assert p.torque_at(10**12) == (9.0, 9.0)
    # a shorter latency from now on: a new command acts before one already queued; that one
    # is superseded (the plant takes the newest command it receives)
    p.set_actuation_latency(0.0)
    p.command_sent(185_000_000, (-1.0, -1.0))
    assert p.commands()[-1] == (185_000_000, (-1.0, -1.0))
    assert p.torque_at(190_000_000) == (-1.0, -1.0)
    # saturated as the plant saturates
    p.command_sent(200_000_000, (1e3, -1e3))
    assert p.torque_at(200_000_000) == (MODEL.max_wheel_torque, -MODEL.max_wheel_torque)


# ---- in the controller core -----------------------------------------------------------------
CIRCLE = Circle(radius=1.0, speed=0.3, cg_offset=MODEL.d)
PD_DIGITAL = {"type": "pd_digital", "kp": 9.0, "kv": 6.0, "sample_period": 0.02}


def reference(start_ns=0, n=300, spacing=0.02):
    times = np.arange(n) * spacing
    q, dq, d2q = CIRCLE.evaluate(start_ns / NS + times)
    return Reference(start_ns, SampledTrajectory(times, q, dq, d2q))


def core(trigger="timer", latency=0.0, enabled=True):
    values = controller_spec().defaults()
    values.update({"prediction.actuation_latency": latency, "prediction.enabled": enabled})
    c = TrackingController(make_law(PD_DIGITAL, MODEL), 0.5, trigger)
    c.set_predictor(build_predictor(values))
    c.accept_reference(reference())
    return c


def feed(c, t_ns, x_off=0.0):
    q, dq, _ = CIRCLE.evaluate(t_ns / NS)
    th = q[2]
    v, omega = MODEL.twist_from_velocity(th, dq)
    quat = (0.0, 0.0, math.sin(th / 2), math.cos(th / 2))
    refused = c.accept_odometry(t_ns, q[0] + x_off, q[1], quat, v, MODEL.d * omega, omega, t_ns)
    assert refused is None


def test_in_lockstep_the_predictor_changes_nothing():
    """The odom trigger (lockstep) samples each odometry at its own stamp: a controller with
    the predictor on (and even a latency set) gives exactly the torques of one without."""
    plain = TrackingController(make_law(PD_DIGITAL, MODEL), 0.5, "odom")
    plain.accept_reference(reference())
    with_predictor = core("odom", latency=0.05)
    for k in range(40):
        t = k * 20_000_000
        for c in (plain, with_predictor):
            feed(c, t, x_off=0.01 * math.sin(k))
        a, b = plain.sample(t, 0.02), with_predictor.sample(t, 0.02)
        assert a.tau_wheels == b.tau_wheels and a.output.error == b.output.error
        assert b.error_ns == t
    assert with_predictor.predictor.predictions == 0


def test_the_law_runs_on_the_state_and_reference_of_the_acting_instant():
    latency = 0.015
    c = core(latency=latency)
    twin = core(enabled=False)  # the same law on the odometry as it is
    for k in range(20):  # odometry 7 ms old at each sample
        t_odom = k * 20_000_000
        for x in (c, twin):
            feed(x, t_odom, x_off=0.002)
        now = t_odom + 7_000_000
        r, r_twin = c.sample(now, 0.02), twin.sample(now, 0.02)
    acting = now + int(latency * NS)
    assert r.error_ns == acting and r_twin.error_ns == now
    assert c.predictor.last_horizon_ns == acting - t_odom
    # the error the law saw is the reference at the acting instant minus the prediction
    q_pred, _ = c.predictor.predict(t_odom, *odom_state(c), acting)
    q_d = c.reference.trajectory.sample((acting - c.reference.stamp_ns) / NS)[0]
    assert r.output.error[0] == pytest.approx(q_d[0] - q_pred[0], abs=1e-15)
    assert r.tau_wheels != r_twin.tau_wheels
    # switched off, the predictor still learns the commands (switching it on mid-run works)
    assert twin.predictor.predictions == 0 and len(twin.predictor.commands()) > 0


def odom_state(c):
    return c.odometry.q, c.odometry.dq


def test_a_window_that_ends_before_the_acting_instant_is_a_fault():
    c = core(latency=0.1)
    c.accept_reference(reference(n=10))  # covers [0, 0.18] s
    feed(c, 60_000_000)
    assert c.sample(60_000_000, 0.02).fault is None  # acts at 0.16 s
    feed(c, 100_000_000)
    r = c.sample(100_000_000, 0.02)  # would act at 0.2 s
    assert r.tau_wheels == (0.0, 0.0) and r.fault.kind == "reference_ended"
    # and the zero it commanded is one of the commands the next prediction applies
    assert c.predictor.torque_at(10**12) == (0.0, 0.0)


def test_a_prediction_that_overflows_gives_zero_torque_with_the_reason():
    """Odometry far outside any robot's range (accepted up to 1e9): the model's quadratic
    terms overflow within the horizon. No torque is computed from it."""
    c = core()
    c.accept_reference(reference())
    quat = (0.0, 0.0, 0.0, 1.0)
    assert c.accept_odometry(0, 0.0, 0.0, quat, 1e9, MODEL.d * 1e3, 1e3, 0) is None
    assert c.predictor.predict(0, c.odometry.q, c.odometry.dq, 20_000_000) is None
    r = c.sample(20_000_000, 0.02)
    assert r.tau_wheels == (0.0, 0.0) and r.fault.kind == "prediction" and c.faulted
    # good odometry again: the law runs, from its reset state
    feed(c, 40_000_000)
    assert c.sample(40_000_000, 0.02).fault is None
