"""Offline closed loop: a control law, the plant, a trajectory; time series and metrics.

Continuous laws (``sample_period`` None) are evaluated at every integration step and held over
it; sampled ones (the digital PD, or any law given a ``control_period``) at t = kT only and held
in between (zero-order hold), exactly as the ROS nodes do in lockstep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmr_controller.common.errors import ConfigError
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState, rk4_step_scalar
from wmr_controller.sim.loop_effects import wrap_law
from wmr_controller.sim.metrics import tracking_metrics
from wmr_controller.sim.sampling import evaluation_period, step_times, steps_per_sample
from wmr_controller.sim.scenario import Scenario


@dataclass
class SimulationResult:
    t: np.ndarray  # (n,) s
    q: np.ndarray  # (n, 3) pose of the CG
    dq: np.ndarray  # (n, 3)
    q_d: np.ndarray  # (n, 3) reference at t
    dq_d: np.ndarray
    error: np.ndarray  # (n, 3) e = q_d - q, heading wrapped
    tau3: np.ndarray  # (n, 3) generalized force of the last evaluation (held)
    tau_wheels: np.ndarray  # (n, 2) [left, right] applied over [t, t + h)
    saturated: np.ndarray  # (n,) bool
    control_period: float
    integration_step: float
    state: np.ndarray | None = None  # (n, 7) the plant's own state: q, v, omega, wheel angles

    def metrics(self, t_from: float = 0.0) -> dict:
        """Over every logged step (the paper's continuous-time figures)."""
        return tracking_metrics(self.t, self.error, t_from)

    def sample_metrics(self, sample_period: float, t_from: float = 0.0) -> dict:
        """At the sample instants t = k T only, as ct_controller and bag_report compute them
        (T: the law's sample period; a continuous law is sampled at the node's T)."""
        stride = steps_per_sample(sample_period, self.integration_step)
        return tracking_metrics(self.t[::stride], self.error[::stride], t_from)


def simulate(
    plant_model: DiffDriveModel,
    law,
    trajectory,
    duration: float,
    integration_step: float = 0.001,
    initial_state: RobotState | None = None,
    control_period: float | None = None,
    disturbance=(0.0, 0.0, 0.0),
) -> SimulationResult:
    """Run the closed loop for ``duration`` s. ``control_period`` overrides the law's own."""
    if not (duration > 0.0 and math.isfinite(duration)):
        raise ConfigError(f"duration: must be > 0, got {duration!r}")
    if not (integration_step > 0.0 and math.isfinite(integration_step)):
        raise ConfigError(f"integration_step: must be > 0, got {integration_step!r}")
    period = evaluation_period(integration_step, law.sample_period, control_period)
    ratio = steps_per_sample(period, integration_step)
    h = period / ratio  # the plant node's Plant.advance(period) uses this very step
    n = round(duration / h)
    state = (initial_state or RobotState()).as_tuple()
    if not all(math.isfinite(v) for v in state):
        raise ConfigError("initial_state: must be finite")
    t = step_times(n + 1, h)
    ref_q, ref_dq, ref_ddq = (a.tolist() for a in trajectory.evaluate(t))
    law.reset()
    log_state = [state]
    log_tau3, log_tau, log_sat = [], [], []
    tau = (0.0, 0.0)
    tau3 = (0.0, 0.0, 0.0)
    sat = False
    disturbed = any(disturbance)
    g = (0.0, 0.0)
    step = rk4_step_scalar
    for k in range(n):
        x, y, th, v, w = state[:5]
        if k % ratio == 0:  # the law sees the state as /odom carries it
            q_meas, dq = plant_model.measured(x, y, th, v, w)
            out = law.compute(q_meas, dq, ref_q[k], ref_dq[k], ref_ddq[k], period)
            tau, tau3, sat = out.tau_wheels, out.tau3, out.saturated
            tl, tr = plant_model.saturate(*tau)  # the motor limit, as Plant.advance applies it
        if disturbed:
            g = plant_model.projected_disturbance(th, disturbance)
        state = step(plant_model, state, tl, tr, h, g)
        log_state.append(state)
        log_tau3.append(tau3)
        log_tau.append((tl, tr))
        log_sat.append(sat)
    log_tau3.append(tau3)
    log_tau.append((tl, tr))
    log_sat.append(sat)
    states = np.array(log_state)
    q = states[:, :3]
    d = plant_model.d
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    v, w = states[:, 3], states[:, 4]
    dq = np.stack([v * c - d * w * s, v * s + d * w * c, w], axis=1)
    q_d, dq_d = np.array(ref_q), np.array(ref_dq)
    error = q_d - q
    error[:, 2] = np.angle(np.exp(1j * error[:, 2]))
    return SimulationResult(
        t,
        q,
        dq,
        q_d,
        dq_d,
        error,
        np.array(log_tau3),
        np.array(log_tau),
        np.array(log_sat),
        period,
        h,
        states,
    )


# About 1 kB of log per step: 1e6 steps (1000 s at 1 ms) stay near 1 GB and a few minutes.
MAX_SIMULATION_STEPS = 1_000_000


def check_size(duration: float, integration_step: float, limit: int = MAX_SIMULATION_STEPS):
    """ConfigError when a run of ``duration`` s at ``integration_step`` s is too many steps."""
    steps = duration / integration_step
    if not steps <= limit:
        raise ConfigError(
            f"duration: {duration:g} s at integration_step {integration_step:g} s is "
            f"{steps:.3g} steps, more than {limit:g}"
        )


def run_scenario(scenario: Scenario, duration: float | None = None):
    """The scenario offline: its law (with its odometry noise and actuation delay, if any)
    on its plant, from its start state."""
    trajectory = scenario.trajectory()
    law = wrap_law(scenario.law(), scenario, duration or scenario.duration)
    return simulate(
        DiffDriveModel(scenario.plant),
        law,
        trajectory,
        duration or scenario.duration,
        scenario.integration_step,
        scenario.start_state(trajectory),
        disturbance=scenario.disturbance,
    )
