"""The batched laws and closed loop, a second formulation of laws.py + simulation.simulate.

Each batch robot must reproduce the scalar loop run with the same law, plant, disturbance and
measurements, to rounding; the metrics must be tracking_metrics on the sample grid.
"""

import dataclasses
import math

import numpy as np
import pytest

from wmr_controller.common.angles import wrap_angle as scalar_wrap_angle
from wmr_controller.common.angles import wrap_angles as wrap_angle
from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError
from wmr_controller.laws.base import Gains
from wmr_controller.laws.paper import PdComputedTorque, PdDigitalComputedTorque, PidComputedTorque
from wmr_controller.laws.paper_batch import batch_from_laws, gain_columns, make_batch_law
from wmr_controller.model.dynamics import DiffDriveModel, batch_model
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.flat import FigureEight
from wmr_controller.reference.paper import Sinusoid
from wmr_controller.sim.batch import simulate_batch
from wmr_controller.sim.closed_loop import simulate
from wmr_controller.sim.metrics import tracking_metrics

BEARCAT = robot_from_parameter_file()
PERIOD, STEP = 0.02, 0.005  # 4 RK4 steps per sample
GAINS = [  # (kp, kv, ki): gentle, brisk and saturating (kp 400 on x with a 0.3 m offset)
    ((2.0, 2.0, 2.0), (1.0, 1.0, 1.0), (0.5, 0.5, 0.5)),
    ((20.0, 5.0, 30.0), (8.0, 3.0, 10.0), (1.0, 2.0, 3.0)),
    ((400.0, 60.0, 90.0), (40.0, 15.0, 20.0), (20.0, 5.0, 10.0)),
]
PLANTS = [  # per-robot plants: the variations tune draws are of this kind
    BEARCAT,
    dataclasses.replace(BEARCAT, mass=170.0, cg_offset=0.13),
    dataclasses.replace(BEARCAT, inertia_z=19.0, wheel_viscous_friction=0.8),
]
DISTURBANCES = [(0.0, 0.0, 0.0), (1.5, -2.0, 0.3), (-1.0, 0.5, -0.4)]


def make_laws(kind):
    """One scalar law per candidate, each with its own controller model."""
    out = []
    for i, (kp, kv, ki) in enumerate(GAINS):
        model = DiffDriveModel(BEARCAT.scaled(mass=1.0 + 0.1 * i, inertia_z=1.0 - 0.05 * i))
        gains = Gains.create(kp, kv, ki)
        if kind == "pid_ct":
            out.append(PidComputedTorque(model, gains, PERIOD, integral_limit=0.02))
        elif kind == "pd_ct":
            out.append(PdComputedTorque(model, gains, PERIOD))
        else:
            out.append(PdDigitalComputedTorque(model, gains, PERIOD))
    return out


class NoisyMeasurement:
    """A scalar law fed q + noise[k], dq + noise[k] at its k-th evaluation."""

    def __init__(self, law, noise):
        self.law, self.noise, self.k = law, noise, 0
        self.sample_period = law.sample_period

    def reset(self):
        self.law.reset()
        self.k = 0

    def compute(self, q, dq, q_d, dq_d, d2q_d, dt):
        n = self.noise[self.k]
        self.k += 1
        q = tuple(a + b for a, b in zip(q, n[:3], strict=True))
        dq = tuple(a + b for a, b in zip(dq, n[3:], strict=True))
        return self.law.compute(q, dq, q_d, dq_d, d2q_d, dt)


def start_state():
    return RobotState(0.3, 0.05, 0.1, 0.0, 0.0)  # off the figure-eight's start


@pytest.mark.parametrize("kind", ["pd_digital", "pd_ct", "pid_ct"])
def test_batch_reproduces_scalar_simulate(kind):
    duration = 4.0
    traj = FigureEight(size=2.0, peak_speed=0.5, cg_offset=BEARCAT.cg_offset)
    scalar_laws = make_laws(kind)
    rng = np.random.default_rng(3)
    noise = rng.normal(0.0, 1e-3, (round(duration / PERIOD), len(GAINS), 6))
    run = simulate_batch(
        batch_model(PLANTS),
        batch_from_laws(scalar_laws),
        traj,
        duration,
        STEP,
        np.array(start_state().as_tuple()[:5]),
        disturbance=DISTURBANCES,
        measurement_noise=noise,
        record=True,
    )
    ratio = round(PERIOD / STEP)
    saturated_somewhere = False
    for i, law in enumerate(scalar_laws):
        res = simulate(
            DiffDriveModel(PLANTS[i]),
            NoisyMeasurement(law, noise[:, i]),
            traj,
            duration,
            STEP,
            start_state(),
            disturbance=DISTURBANCES[i],
        )
        rec = run.record
        np.testing.assert_allclose(rec["q"][:, i], res.q[::ratio], rtol=0, atol=1e-9)
        np.testing.assert_allclose(rec["dq"][:, i], res.dq[::ratio], rtol=0, atol=1e-9)
        np.testing.assert_allclose(rec["error"][:, i], res.error[::ratio], rtol=0, atol=1e-9)
        np.testing.assert_allclose(rec["tau"][:, i], res.tau_wheels[:-1:ratio], atol=1e-9)
        np.testing.assert_array_equal(rec["saturated"][:, i], res.saturated[:-1:ratio])
        saturated_somewhere |= bool(res.saturated.any())
        # the metrics are tracking_metrics on the sample grid, effort the held torque^2
        expected = tracking_metrics(res.t[::ratio], res.error[::ratio])
        for j, axis in enumerate(AXES):
            assert run.ise[i, j] == pytest.approx(expected[axis]["ise"], rel=1e-9, abs=1e-15)
            assert run.max_abs[i, j] == pytest.approx(expected[axis]["max_abs"], rel=1e-9)
            assert run.rms[i, j] == pytest.approx(expected[axis]["rms"], rel=1e-9)
        tau = res.tau_wheels[:-1:ratio]
        assert run.effort[i] == pytest.approx(np.sum(tau**2) * PERIOD, rel=1e-9)
        assert run.saturated_fraction[i] == pytest.approx(res.saturated[:-1:ratio].mean())
    assert saturated_somewhere  # the anti-windup and clipping paths were exercised
    assert not np.isfinite(run.failed_at).any()


def test_noise_groups_repeat_over_candidates():
    """Robot i reads noise group i % G: candidates on the same group see the same noise."""
    traj = Sinusoid(0.01)
    n = 4
    noise = np.random.default_rng(0).normal(0.0, 1e-3, (50, 2, 6))
    law = make_batch_law(
        "pd_digital", DiffDriveModel(BEARCAT), [[5.0, 5.0, 5.0]] * n, [[3.0] * 3] * n
    )
    run = simulate_batch(
        DiffDriveModel(BEARCAT), law, traj, 1.0, 0.01, np.zeros(5), measurement_noise=noise
    )
    np.testing.assert_array_equal(run.final_state[0], run.final_state[2])
    np.testing.assert_array_equal(run.final_state[1], run.final_state[3])
    assert np.abs(run.final_state[0] - run.final_state[1]).max() > 1e-6


def test_wrap_angle_matches_scalar():
    angles = np.concatenate([np.linspace(-10, 10, 401), [math.pi, -math.pi, 3 * math.pi, 0.0]])
    expected = [scalar_wrap_angle(float(a)) for a in angles]
    np.testing.assert_array_equal(wrap_angle(angles), expected)


def test_gain_columns_name_the_bad_entry():
    with pytest.raises(ConfigError, match=r"^gains\.kp\.y: must be >= 0.0"):
        gain_columns([[1.0, -1.0, 1.0]], "gains.kp")
    with pytest.raises(ConfigError, match=r"^gains\.kv: expected shape"):
        gain_columns([[1.0, 1.0]], "gains.kv")


def test_sampled_pd_outside_its_stability_region_fails_inside_does_not():
    """Per axis the sampled PD on a double integrator (ZOH, period T) has the characteristic
    polynomial z^2 - (2 - kv T - kp T^2/2) z + (1 - kv T + kp T^2/2): stable iff
    kp T / 2 < kv < 2 / T. kp = 200, kv = 1 at T = 20 ms has |z| = sqrt(1.02) > 1."""
    T, kp_bad, kv_bad = 0.02, 200.0, 1.0
    poles = np.roots(
        [1.0, -(2 - kv_bad * T - kp_bad * T * T / 2), 1 - kv_bad * T + kp_bad * T * T / 2]
    )
    assert np.abs(poles).max() > 1.0
    traj = Sinusoid(0.01)
    start = np.array([0.0, 0.01, 0.0, 0.0, 0.0])
    kp = [[kp_bad] * 3, [2.0] * 3, [100.0] * 3]
    kv = [[kv_bad] * 3, [1.0] * 3, [20.0] * 3]
    law = make_batch_law("pd_digital", DiffDriveModel(BEARCAT), kp, kv, sample_period=T)
    run = simulate_batch(DiffDriveModel(BEARCAT), law, traj, 20.0, 0.01, start, error_bound=0.1)
    assert np.isfinite(run.failed_at[0]) and 0.0 < run.failed_at[0] < 20.0
    assert not np.isfinite(run.failed_at[1:]).any()
    assert np.all(np.isfinite(run.final_state))  # the failed robot was put back, not NaN


def test_coarse_integration_step_changes_metrics_little():
    """docs/tuning.md: the 10 ms step (T = 20 ms) changes RMS and max error and the effort by
    < 0.02 % versus 1 ms, with disturbance and noise, for stable gains (the held g_d makes the
    difference first order in the step)."""
    traj = FigureEight(size=2.0, peak_speed=0.5, cg_offset=BEARCAT.cg_offset)
    kp = [[2.0, 2.0, 2.0], [85.0, 2.5, 60.0], [30.0, 30.0, 30.0]]
    kv = [[1.0, 1.0, 1.0], [12.6, 0.27, 18.0], [10.0, 10.0, 10.0]]
    noise = np.random.default_rng(1).normal(0.0, 1e-3, (500, 1, 6))
    runs = {}
    for h in (0.001, 0.01):
        law = make_batch_law("pd_digital", DiffDriveModel(BEARCAT), kp, kv)
        runs[h] = simulate_batch(
            DiffDriveModel(PLANTS[1]), law, traj, 10.0, h, np.zeros(5),
            disturbance=[1.5, -1.0, 0.3], measurement_noise=noise,
        )  # fmt: skip
    fine, coarse = runs[0.001], runs[0.01]
    assert np.max(np.abs(coarse.rms / fine.rms - 1)) < 2e-4
    assert np.max(np.abs(coarse.max_abs / fine.max_abs - 1)) < 2e-4
    assert np.max(np.abs(coarse.effort / fine.effort - 1)) < 2e-4
