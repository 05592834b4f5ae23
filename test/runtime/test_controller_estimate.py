"""The controller core with adaptive_ct: its estimate is held (not reset) while the core
commands zero torque, new law parameters continue from it (unless keep_estimate is off), each
controlled sample's result carries it, and the latency prediction integrates it."""

import math
from dataclasses import replace

import numpy as np
import pytest

from wmr_controller.common.constants import NS
from wmr_controller.laws.registry import make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.identification import reduced_parameters
from wmr_controller.model.integrator import rk4_step_scalar
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.flat import Circle
from wmr_controller.reference.sampled import SampledTrajectory
from wmr_controller.runtime.controller import Reference, TrackingController
from wmr_controller.runtime.controller_params import build_predictor, controller_spec

NOMINAL = robot_from_parameter_file()
PLANT = robot_from_parameter_file("config/identification/bearcat_iii_altered.yaml")
MODEL, PLANT_MODEL = DiffDriveModel(NOMINAL), DiffDriveModel(PLANT)
ADAPTIVE = {"type": "adaptive_ct", "sample_period": 0.02}
PERIOD_NS = 20_000_000
# a circle at 0.5 m/s, the plant started on it at its speed (the nominal model tracks it badly)
CIRCLE = Circle(radius=1.5, speed=0.5, cg_offset=PLANT.cg_offset)


def reference(n=3000):
    times = np.arange(n) * 0.02
    q, dq, d2q = CIRCLE.evaluate(times)
    return Reference(0, SampledTrajectory(times, q, dq, d2q))


class Loop:
    """The core on the altered plant, sample by sample (RK4 at 1 ms, torques held)."""

    def __init__(self, settings=None, latency=None):
        self.core = TrackingController(make_law({**ADAPTIVE, **(settings or {})}, MODEL), 0.1)
        if latency is not None:
            values = controller_spec().defaults()
            values["prediction.actuation_latency"] = latency
            self.core.set_predictor(build_predictor(values))
        self.core.accept_reference(reference())
        q, dq, _ = CIRCLE.evaluate(0.0)
        v, omega = PLANT_MODEL.twist_from_velocity(q[2], dq)
        self.state = (*q, v, omega, 0.0, 0.0)
        self.t_ns = 0

    def odometry(self, t_ns=None):
        x, y, th, v, omega = self.state[:5]
        quat = (0.0, 0.0, math.sin(th / 2), math.cos(th / 2))
        stamp = self.t_ns if t_ns is None else t_ns
        body = (v, PLANT.cg_offset * omega, omega)
        assert self.core.accept_odometry(stamp, x, y, quat, *body, self.t_ns) is None

    def step(self, fresh=True, now_offset_ns=0):
        """One sample (with new odometry unless ``fresh`` is off), then the plant moves."""
        if fresh:
            self.odometry()
        result = self.core.sample(self.t_ns + now_offset_ns, 0.02)
        for _ in range(20):
            self.state = rk4_step_scalar(PLANT_MODEL, self.state, *result.tau_wheels, 0.001)
        self.t_ns += PERIOD_NS
        return result


def test_the_estimate_is_held_while_the_torque_is_zero_and_kept_after():
    loop = Loop()
    law = loop.core.law
    for _ in range(151):  # 3 s: three windows of AD4 (of 50 intervals each)
        result = loop.step()
    assert law.windows == 3 and not np.array_equal(law.theta, law.theta_0)
    assert result.estimate == tuple(law.theta)
    held, windows = law.theta.copy(), law.windows
    for _ in range(60):  # 1.2 s without odometry: stale after 0.1 s, zero torque
        result = loop.step(fresh=False)
    assert result.tau_wheels == (0.0, 0.0) and result.estimate is None
    assert loop.core.zero_samples >= 50 and loop.core.faulted
    assert np.array_equal(law.theta, held) and law.windows == windows
    # control resumes: from the estimate held (not theta_0), its first window a full window
    # after the resumption (none spans the gap, whose torques were not the law's)
    result = loop.step()
    assert result.fault is None and np.array_equal(law.theta, held)
    for _ in range(49):
        loop.step()
    assert law.windows == windows
    loop.step()
    assert law.windows == windows + 1


def test_new_parameters_continue_from_the_estimate_unless_keep_estimate_is_off():
    loop = Loop()
    for _ in range(100):
        loop.step()
    core, learnt = loop.core, loop.core.law.theta.copy()
    core.set_law(make_law({**ADAPTIVE, "k_x": 5.0}, MODEL))
    assert np.array_equal(core.law.theta, learnt) and core.law.k_x == 5.0
    core.set_law(make_law({**ADAPTIVE, "keep_estimate": False}, MODEL))  # the reset
    assert np.array_equal(core.law.theta, core.law.theta_0)
    loop.step()
    core.set_law(make_law({**ADAPTIVE, "max_factor": 1.0}, MODEL))  # kept, in its new box
    assert np.all(core.law.theta <= core.law.upper)
    core.set_law(make_law({"type": "backstepping_ct"}, MODEL))
    core.set_law(make_law(ADAPTIVE, MODEL))  # another law came between: from the model
    assert np.array_equal(core.law.theta, core.law.theta_0)
    other = DiffDriveModel(replace(NOMINAL, mass=150.0))
    core.set_law(make_law(ADAPTIVE, other))  # another robot model: its own theta_0
    assert np.array_equal(core.law.theta, reduced_parameters(other.params))


def test_the_latency_prediction_integrates_the_current_estimate():
    """The law's estimate set to the plant's theta: the state it runs on is the plant's own
    model predicted through the latency, not the nominal model's."""
    latency = 0.015
    loop = Loop(latency=latency)
    law = loop.core.law
    law.freeze = True  # hold theta_hat where it is set
    law.theta = reduced_parameters(PLANT)
    for _ in range(10):  # odometry 7 ms old at each sample
        result = loop.step(now_offset_ns=7_000_000)
    t_odom = loop.t_ns - PERIOD_NS
    acting = t_odom + 7_000_000 + int(latency * NS)
    assert result.error_ns == acting
    odom = loop.core.odometry
    q_d = loop.core.reference.trajectory.sample(acting / NS)[0]
    predictor = loop.core.predictor
    plant_q, _ = predictor.predict(t_odom, odom.q, odom.dq, acting, PLANT_MODEL)
    nominal_q, _ = predictor.predict(t_odom, odom.q, odom.dq, acting, MODEL)
    assert result.output.error[0] == pytest.approx(q_d[0] - plant_q[0], abs=1e-12)
    assert result.output.error[1] == pytest.approx(q_d[1] - plant_q[1], abs=1e-12)
    assert math.hypot(plant_q[0] - nominal_q[0], plant_q[1] - nominal_q[1]) > 1e-6
