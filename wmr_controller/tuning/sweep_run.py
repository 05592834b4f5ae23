"""A sweep's evaluation: each scenario checked and made ready (``prepare_case``), the chunks of
variations (``chunk_tasks``) and the unit of work, one batched simulation of a chunk
(``evaluate_chunk``, which the engine's workers import by this name). No I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wmr_controller.common.errors import ConfigError
from wmr_controller.laws.base import sample_period
from wmr_controller.laws.batch_forms import batch_form, batch_law, batch_law_names
from wmr_controller.laws.registry import LAW_TYPES
from wmr_controller.model.dynamics import DiffDriveModel, RobotParameters, batch_model
from wmr_controller.sim.batch import simulate_batch
from wmr_controller.sim.loop_effects import delay_steps, noise_sequence
from wmr_controller.sim.sampling import check_duration, steps_per_sample
from wmr_controller.sim.scenario import Scenario
from wmr_controller.tuning.cost import automatic_bound
from wmr_controller.tuning.sweep_file import SweepSpec, check_delays_resolved
from wmr_controller.tuning.variations import (
    DELAY,
    NOISE,
    draw,
    noise_std,
    nominal_draws,
    varied_disturbances,
    varied_plant,
    varied_starts,
)

MAX_CHUNK_BYTES = 2**30  # per chunk: its noise (48 B) and delay (8 B) per sample and variation


@dataclass
class SweepCase:
    """What a chunk needs to know of one scenario (pickled to the workers)."""

    name: str
    source: str
    scenario: Scenario
    controller: dict  # make_law spec: type, gains, sample_period (T), integral_limit, ...
    controller_robot: RobotParameters
    period: float
    step: float  # the RK4 step: the distribution's integration_step, else the scenario's
    error_bound: float
    start: np.ndarray = field(repr=False)  # (5,) x, y, theta, v, omega
    reference_cg_offset: float = 0.0

    def trajectory(self):
        """The reference of the nominal plant (the variations do not move it)."""
        return self.scenario.trajectory()


def case_step(scenario: Scenario, spec: SweepSpec) -> float:
    """The RK4 step a case is swept at: the distribution's, else the scenario's own."""
    return scenario.integration_step if spec.integration_step is None else spec.integration_step


def prepare_case(scenario: Scenario, spec: SweepSpec, source: str, params=None) -> SweepCase:
    """Check that the scenario can be swept with this spec; ConfigError naming what is wrong."""
    if params is None:
        controller, robot = dict(scenario.controller), scenario.controller_robot
    else:
        controller, robot = dict(params[0]), params[1]
    kind = controller.get("type")
    if batch_form(kind) is None:
        raise ConfigError(
            f"{source}: controller.type {kind!r} has no batch form and cannot be swept "
            f"(laws with one: {batch_law_names()})"
        )
    for key in ("measurement_noise", "actuation_delay"):
        if getattr(scenario, key) is not None:
            raise ConfigError(f"{source}: {key}: declare it in the distribution file instead")
    period = sample_period(controller)
    controller["sample_period"] = period  # sampled, as ct_controller runs every law
    step = case_step(scenario, spec)
    ratio = steps_per_sample(period, step)
    check_duration(scenario.duration, period, f"{source}: duration")  # --params' T
    check_delays_resolved(spec, step, f"{source}'s integration step is too coarse for it")
    n_samples = round(scenario.duration / period)
    n_rows = (n_samples + 1) * min(spec.chunk_size, spec.count)
    chunk_bytes = n_rows * (48 * any(k in spec.vary for k in NOISE) + 8)  # noise, delays
    if chunk_bytes > MAX_CHUNK_BYTES:
        raise ConfigError(
            f"chunk_size: {spec.chunk_size} variations of {source} hold "
            f"{chunk_bytes / 2**30:.1f} GiB of noise and delays per chunk (limit "
            f"{MAX_CHUNK_BYTES / 2**30:g} GiB): take a smaller chunk_size"
        )
    if "sample_jitter" in spec.vary:
        hi = spec.vary["sample_jitter"].support()[1]
        if round(hi / step) >= ratio:
            raise ConfigError(
                f"vary.sample_jitter: up to {hi:g} s must stay below {source}'s sample period "
                f"{period:g} s (at the integration step {step:g} s)"
            )
    LAW_TYPES[kind].from_spec(controller, DiffDriveModel(robot))  # refuse bad gains now
    trajectory = scenario.trajectory()
    start = np.array(scenario.start_state(trajectory).as_tuple()[:5])
    bound = spec.error_bound or automatic_bound(trajectory, start, scenario.duration, period)
    return SweepCase(
        scenario.name, source, scenario, controller, robot, period, step, bound, start,
        scenario.plant.cg_offset,
    )  # fmt: skip


def simulate_variations(case: SweepCase, spec: SweepSpec, u: dict, record: bool = False):
    """One batched run of the variations ``u`` (variations.draw) on the case."""
    n = len(u["mass"])
    scenario, period, h = case.scenario, case.period, case.step
    ratio = steps_per_sample(period, h)
    n_s = round(scenario.duration / period)
    plants = batch_model([varied_plant(scenario.plant, u, j) for j in range(n)])
    start = varied_starts(case.start, u)
    dist = varied_disturbances(scenario.disturbance, u)
    noise = delays = None
    if any(k in spec.vary for k in NOISE):
        noise = np.zeros((n_s + 1, n, 6))
        for j in range(n):
            std = noise_std(u, j)
            if any(std):
                noise[:, j] = noise_sequence(std, int(u["noise_seed"][j]), n_s + 1)
    if any(k in spec.vary for k in DELAY):
        delays = np.stack(
            [
                delay_steps(
                    u["latency"][j],
                    u["sample_jitter"][j],
                    int(u["delay_seed"][j]),
                    n_s + 1,
                    h,
                    ratio,
                    "vary.sample_jitter",
                )  # fmt: skip
                for j in range(n)
            ],
            axis=1,
        )
    law = batch_law(case.controller, DiffDriveModel(case.controller_robot), n)
    return simulate_batch(
        plants, law, case.trajectory(), scenario.duration, h, start, control_period=period,
        disturbance=dist, measurement_noise=noise, metrics_from=scenario.metrics_from,
        error_bound=case.error_bound, record=record, actuation_delay=delays,
    )  # fmt: skip


def run_metrics(run) -> dict:
    """Per variation: {metric: (n,)} of a BatchRun (failed_at NaN when it did not fail)."""
    out = {"max_position": run.max_position, "effort": run.effort}
    out["saturated_fraction"] = run.saturated_fraction
    out["failed_at"] = run.failed_at
    for i, a in enumerate(("x", "y", "theta")):
        out[f"max_abs_{a}"] = run.max_abs[:, i]
        out[f"rms_{a}"] = run.rms[:, i]
        out[f"ise_{a}"] = run.ise[:, i]
        out[f"min_{a}"] = run.error_min[:, i]
        out[f"max_{a}"] = run.error_max[:, i]
    return {k: np.asarray(v, dtype=float).copy() for k, v in out.items()}


def evaluate_chunk(task) -> dict:
    """The unit of work: (case, spec, i0, i1) -> per-variation metrics of i0 .. i1 - 1."""
    case, spec, i0, i1 = task
    return run_metrics(simulate_variations(case, spec, draw(spec.seed, spec.vary, i0, i1)))


def evaluate_nominal(case: SweepCase, spec: SweepSpec) -> dict:
    """The scenario as written (u = 0, exact odometry, no delay), with the sweep's T and h."""
    return run_metrics(simulate_variations(case, spec, nominal_draws(1)))


def chunk_tasks(cases, spec: SweepSpec) -> list:
    """Every (case, spec, i0, i1) of the sweep: each case's count cut into chunk_size pieces."""
    size = spec.chunk_size
    return [
        (case, spec, i0, min(i0 + size, spec.count))
        for case in cases
        for i0 in range(0, spec.count, size)
    ]
