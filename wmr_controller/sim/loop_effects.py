"""Odometry noise and actuation delay, the two loop effects a sweep varies beyond the plant.

Both are defined by a seed, so that a variation drawn by ``sweep`` is reproduced exactly by
``experiment`` from the scenario file it writes (keys ``measurement_noise`` and
``actuation_delay``, docs/tuning.md):

* noise: white Gaussian noise added to the measured [x, y, theta, dx, dy, dtheta] that the law
  sees at each sample, std per channel; sample k uses row k of
  ``default_rng(seed).standard_normal((n_samples, 6)) * std``.
* delay: the command computed at the sample instant t_k (from the state and the reference at
  t_k) reaches the wheels ``latency + J_k`` later, J_k (sample jitter) uniform in [0, jitter];
  both are whole integration steps (rounded), and jitter must stay below the sample period
  (so commands arrive in order). Until the first command arrives the wheels get zero torque.

The schedules are shared by the batched loop (``simulate_batch(actuation_delay=...)``) and the
scalar one (``DelayedNoisyLaw`` around a law in ``simulation.simulate``); how each applies them
is its own code, which test/test_sweep.py compares.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import double, doubles, integer_param
from wmr_controller.laws.base import ControlOutput
from wmr_controller.sim.sampling import evaluation_period, steps_per_sample

NOISE_CHANNELS = ("x", "y", "theta", "dx", "dy", "dtheta")
MAX_SEED = 2**63 - 1
SEED = integer_param("seed", None, "Seed of the sequence", "", 0, MAX_SEED, required=True)
# the keys of a scenario's measurement_noise and actuation_delay sections (sim/scenario_spec.py)
NOISE_KEYS = (
    doubles(
        "std", None, "Standard deviation of the noise on x, y, theta, dx, dy, dtheta",
        "m, m, rad, m/s, m/s, rad/s", len(NOISE_CHANNELS), 0.0, required=True,
    ),
    SEED,
)  # fmt: skip
DELAY_KEYS = (
    double("latency", 0.0, "From the sample instant to the command reaching the wheels", "s", 0.0),
    double("jitter", 0.0, "Each sample's command up to this much later again (uniform)", "s", 0.0),
    SEED,
)


def noise_sequence(std, seed: int, n_samples: int) -> np.ndarray:
    """(n_samples, 6) noise on [q, dq] at the samples 0 .. n_samples - 1."""
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n_samples, len(NOISE_CHANNELS))) * np.asarray(std, dtype=float)


def delay_steps(latency, jitter, seed, n_samples, step, ratio, where="actuation_delay"):
    """(n_samples,) whole integration steps from sample k's instant to its command's arrival:
    round(latency / step) + J_k, J_k uniform in {0, ..., round(jitter / step)}."""
    lat, jit = round(latency / step), round(jitter / step)
    if jit >= ratio:
        raise ConfigError(
            f"{where}.jitter: {jitter:g} s is {jit} integration steps of {step:g} s, must be "
            f"below the sample period ({ratio} steps) so that commands arrive in order"
        )
    if jit == 0:
        return np.full(n_samples, lat, dtype=np.int64)
    return lat + np.random.default_rng(seed).integers(0, jit + 1, n_samples)


class DelayedNoisyLaw:
    """A law seen through noisy odometry and a delayed actuator, for the scalar ``simulate``.

    It is called at every integration step (``sample_period`` = the step); it runs the inner
    law every ``ratio`` steps (the inner law's sample period, or every step for a continuous
    law) on the noisy measurement, and returns, at each step, the latest command whose arrival
    step has come (zero torque before the first).
    """

    def __init__(self, law, integration_step: float, noise=None, delays=None):
        self.law = law
        self.period = evaluation_period(integration_step, law.sample_period)
        self.ratio = steps_per_sample(self.period, integration_step)
        self.sample_period = integration_step
        self.noise = None if noise is None else np.asarray(noise, dtype=float)
        self.delays = None if delays is None else np.asarray(delays, dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        self.law.reset()
        self.step = 0
        self.pending: deque = deque()
        zero = (0.0, 0.0, 0.0)
        self.current = ControlOutput((0.0, 0.0), zero, zero, zero, False)

    def compute(self, q, dq, q_d, dq_d, d2q_d, dt=0.0) -> ControlOutput:
        j = self.step
        self.step += 1
        if j % self.ratio == 0:
            k = j // self.ratio
            if self.noise is not None:
                n = self.noise[k]
                q = tuple(a + b for a, b in zip(q, n[:3], strict=True))
                dq = tuple(a + b for a, b in zip(dq, n[3:], strict=True))
            out = self.law.compute(q, dq, q_d, dq_d, d2q_d, self.period)
            arrival = j + (int(self.delays[k]) if self.delays is not None else 0)
            self.pending.append((arrival, out))
        while self.pending and self.pending[0][0] <= j:
            self.current = self.pending.popleft()[1]
        return self.current


def wrap_law(law, scenario, duration: float):
    """``law`` wrapped for the scenario's measurement_noise and actuation_delay (if any)."""
    noise_spec = getattr(scenario, "measurement_noise", None)
    delay_spec = getattr(scenario, "actuation_delay", None)
    if noise_spec is None and delay_spec is None:
        return law
    step = scenario.integration_step
    period = evaluation_period(step, law.sample_period)
    ratio = steps_per_sample(period, step)
    n_samples = round(duration / period) + 1
    noise = delays = None
    if noise_spec is not None:
        noise = noise_sequence(noise_spec["std"], noise_spec["seed"], n_samples)
    if delay_spec is not None:
        d = delay_spec
        delays = delay_steps(d["latency"], d["jitter"], d["seed"], n_samples, step, ratio)
    return DelayedNoisyLaw(law, step, noise, delays)
