"""The controller's sample logic without ROS: watchdog, refusal, resume with reset, metrics."""

import math

import numpy as np
import pytest

from wmr_controller.laws.base import Gains
from wmr_controller.laws.paper import PidComputedTorque
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.flat import StraightLine
from wmr_controller.reference.sampled import SampledTrajectory
from wmr_controller.runtime.controller import (
    NS,
    Reference,
    TrackingController,
    TrackingMetrics,
    odometry_from_body_twist,
)
from wmr_controller.sim.metrics import tracking_metrics

MODEL = DiffDriveModel(robot_from_parameter_file())


def window(start_s=0.0, n=200, spacing=0.02):
    traj = StraightLine(speed=0.5, cg_offset=MODEL.d)
    times = np.arange(n) * spacing
    q, dq, d2q = traj.evaluate(start_s + times)
    return Reference(int(round(start_s * NS)), SampledTrajectory(times, q, dq, d2q))


def controller(timeout=0.1):
    law = PidComputedTorque(MODEL, Gains.create(kp=4.0, kv=4.0, ki=1.0), sample_period=0.02)
    return TrackingController(law, timeout)


def odom(t_s, x=0.0):
    return odometry_from_body_twist(int(round(t_s * NS)), x, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_no_input_gives_zero_torque_with_a_reason():
    c = controller()
    r = c.sample(0, 0.02)
    assert r.tau_wheels == (0.0, 0.0) and "no odometry" in r.fault
    c.odometry = odom(0.0)
    r = c.sample(0, 0.02)
    assert r.tau_wheels == (0.0, 0.0) and "no reference" in r.fault


def test_stale_odometry_zeroes_torque_and_control_resumes_with_reset_integrator():
    c = controller(timeout=0.1)
    c.accept_reference(window())
    c.accept_reference(window())
    for k in range(5):
        c.odometry = odom(0.02 * k, x=-0.2)
        r = c.sample(int(0.02 * k * NS), 0.02)
        assert r.fault is None and r.tau_wheels != (0.0, 0.0)
    assert c.law.integral[0] != 0.0
    # odometry stops at t = 0.08; at 0.18 it is just at the timeout, past it at 0.2
    c.accept_reference(window(start_s=0.16))  # the path publisher keeps the reference fresh
    assert c.sample(int(0.18 * NS), 0.02).fault is None
    r = c.sample(int(0.2 * NS), 0.02)
    assert r.tau_wheels == (0.0, 0.0) and "old" in r.fault
    c.accept_reference(window(start_s=0.2))  # the path publisher republishes its window
    c.odometry = odom(0.22, x=-0.2)
    r = c.sample(int(0.22 * NS), 0.02)
    assert r.fault is None
    assert c.law.integral[0] == pytest.approx(r.output.error[0] * 0.02)  # restarted from 0


def test_future_odometry_and_exhausted_window_are_faults():
    c = controller(timeout=0.5)
    c.accept_reference(window(n=10))  # covers [0, 0.18]
    c.odometry = odom(1.0)
    assert "future" in c.sample(int(0.4 * NS), 0.02).fault
    c.odometry = odom(0.19)
    assert "ends before" in c.sample(int(0.19 * NS), 0.02).fault


def test_reference_is_evaluated_at_the_sample_instant_exactly():
    c = controller()
    ref = window(start_s=1.0)
    c.accept_reference(ref)
    c.odometry = odom(1.1)
    r = c.sample(int(1.1 * NS), 0.02)
    q_d = StraightLine(speed=0.5, cg_offset=MODEL.d).evaluate(1.1)[0]
    assert r.output.error[0] == pytest.approx(q_d[0] - 0.0, abs=1e-12)


def test_non_finite_odometry_is_refused():
    assert odometry_from_body_twist(0, math.nan, 0, 0, 0, 0, 0) is None
    assert odometry_from_body_twist(0, 0, 0, 0, math.inf, 0, 0) is None


def test_body_twist_to_cg_velocity():
    o = odometry_from_body_twist(0, 0, 0, math.pi / 2, 1.0, 0.1, 0.5)
    np.testing.assert_allclose(o.dq, (-0.1, 1.0, 0.5), atol=1e-12)


def test_online_metrics_equal_batch_metrics():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.01, 0.03, 300))
    e = rng.normal(size=(300, 3))
    m = TrackingMetrics()
    for ti, ei in zip(t, e, strict=True):
        m.add(ti, ei)
    online, batch = m.as_dict(), tracking_metrics(t, e)
    for axis in batch:
        for key in batch[axis]:
            assert online[axis][key] == pytest.approx(batch[axis][key], rel=1e-12)


def test_scalar_reference_sampling_equals_vectorized_evaluation():
    ref = window(start_s=0.3, n=50).trajectory
    rng = np.random.default_rng(7)
    for t in [*rng.uniform(0.0, 1.2, 200), 0.0, 0.98, 5.0, -1e-12]:
        fast = ref.sample(float(t))
        slow = ref.evaluate(float(t))
        for a, b in zip(fast, slow, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13)
    with pytest.raises(ValueError, match="before the first point"):
        ref.sample(-0.5)


def test_an_instant_is_sampled_once():
    """A timer on /clock may fire twice on one reading: that instant is sampled already (a
    second sample would integrate the PID's error twice for one period); an earlier instant
    is a clock reset, sampled."""
    c = controller()
    assert not c.sampled_already(0)
    c.odometry, c.reference = odom(1.0), window()
    assert c.sample(int(1.0 * NS), 0.02).fault is None
    assert c.sampled_already(int(1.0 * NS))
    assert not c.sampled_already(int(1.02 * NS)) and not c.sampled_already(0)
