"""Robust gain search, the core of ``tune``: the candidates' batched cost over a fixed set of
plant variations (tuning/variations.py, the model ``sweep`` uses too), and a cross-entropy
search over the logarithms of a law's search space (tuning/search_space.py: the paper's gains,
the nonholonomic laws' tunable settings). No I/O; the command line is tools/tune.py."""

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from wmr_controller.common.errors import ConfigError
from wmr_controller.laws.batch_forms import batch_law
from wmr_controller.laws.registry import LAW_TYPES
from wmr_controller.model.dynamics import DiffDriveModel, batch_model
from wmr_controller.model.integrator import INTEGRATION_STEP
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.sim.batch import simulate_batch
from wmr_controller.sim.sampling import steps_per_sample
from wmr_controller.tuning.cost import CostSpec, automatic_bound, cost_terms, total_cost
from wmr_controller.tuning.search_space import SearchSpace
from wmr_controller.tuning.variations import (
    NOISE,
    Distribution,
    draw_tune,
    symmetric,
    varied_disturbances,
    varied_plant,
)

MAX_TUNE_STEPS = 100_000  # per batched run at the integration step: 100 x a paper scenario's
# tune's default variations: uniform +- ranges and constant noise std (QUANTITIES' units)
TUNE_VARIATIONS = {
    "mass": 0.2, "inertia_z": 0.2, "cg_offset": 0.03, "wheel_viscous_friction": 0.5,
    "disturbance_fx": 2.0, "disturbance_fy": 2.0, "disturbance_mz": 0.5,
}  # fmt: skip
TUNE_NOISE = {"noise_position": 5e-4, "noise_heading": 5e-4, "noise_velocity": 2e-3,
              "noise_rate": 2e-3}  # fmt: skip


def tune_vary(ranges: dict | None = None, noise: dict | None = None) -> dict:
    """{quantity: Distribution} of tune's variations: +- ``ranges``, constant ``noise``."""
    out = {k: symmetric(v) for k, v in {**TUNE_VARIATIONS, **(ranges or {})}.items()}
    out.update({k: Distribution("constant", float(v))
                for k, v in {**TUNE_NOISE, **(noise or {})}.items()})  # fmt: skip
    return out


@dataclass(frozen=True)
class VariationSpec:
    """tune's plant variations, drawn once from the seed: ``count`` (the first the scenario as
    written) and a Distribution per quantity of tuning/variations.py (``tune_vary``)."""

    count: int = 8
    vary: dict = field(default_factory=tune_vary)


def draw_variations(scenario, spec: VariationSpec, n_samples: int, rng):
    """V plants, disturbances (V, 3) and measurement noise (n_samples, V, 6) on [q, dq]."""
    u = draw_tune(spec.vary, spec.count, rng)
    plants = [scenario.plant] + [varied_plant(scenario.plant, u, j) for j in range(1, spec.count)]
    dist = varied_disturbances(scenario.disturbance, u)
    std = np.array([u[name][-1] for name in NOISE])
    noise = rng.standard_normal((n_samples, spec.count, 6)) * std
    noise[:, 0, :] = 0.0  # the nominal variation measures exactly
    return plants, dist, noise


class Problem:
    """One scenario, one law type, a fixed set of plant variations: candidate rows of the law's
    search space -> robust cost, the plant integrated at ``step`` (None: the scenario's own
    integration_step)."""

    def __init__(self, scenario, kind, cost: CostSpec, variations: VariationSpec, rng, step=None):
        self.space = SearchSpace.of(kind)
        for key in ("measurement_noise", "actuation_delay"):  # tune draws its own noise
            if getattr(scenario, key, None) is not None:
                raise ConfigError(f"{key}: not used by tune (see --noise); remove it")
        self.scenario, self.kind, self.cost = scenario, kind, cost
        self.period = scenario.sample_period
        if step is None:
            step = scenario.integration_step
        self.integration_step = INTEGRATION_STEP.named("--integration-step").check(step)
        steps_per_sample(self.period, self.integration_step)
        self.gain_names = self.space.gain_terms
        self.base_spec = self.spec_of(scenario.controller)
        self.trajectory = scenario.trajectory()
        start = scenario.start_state(self.trajectory)
        self.start = np.array(start.as_tuple()[:5])
        self.error_bound = cost.error_bound or automatic_bound(
            self.trajectory, self.start, scenario.duration, self.period
        )
        n_samples = round(scenario.duration / self.period)
        self.plants, self.disturbance, self.noise = draw_variations(
            scenario, variations, n_samples, rng
        )
        self.controller = DiffDriveModel(scenario.controller_robot)
        self.evaluations = 0
        self.engine, self.chunk_candidates = None, 0  # see evaluate

    def __getstate__(self):  # shipped to the engine's workers without the engine
        return dict(self.__dict__, engine=None)

    def evaluate(self, gains):
        """Costs (C,) of C candidates (rows of the search space: kp | kv | ki, 3 each, then the
        tunable settings) and their terms {name: (C,)}
        averaged over the variations: one batched run of C x V robots, or with an ``engine``
        and ``chunk_candidates`` > 0, one run per chunk of that many candidates on the engine
        (a candidate's numbers do not depend on its batch: the same results)."""
        gains = np.asarray(gains, dtype=float)
        if self.engine is not None and self.chunk_candidates > 0:
            size = self.chunk_candidates
            chunks = [(self, gains[i : i + size]) for i in range(0, len(gains), size)]
            parts = self.engine.map(_evaluate_rows, chunks)
            self.evaluations += len(gains)
            costs = np.concatenate([c for c, _ in parts])
            return costs, {k: np.concatenate([t[k] for _, t in parts]) for k in parts[0][1]}
        return self.evaluate_batch(gains)

    def evaluate_batch(self, gains):
        """``evaluate`` as one batched run."""
        gains = np.asarray(gains, dtype=float)
        n_c, n_v = len(gains), len(self.plants)
        g = np.repeat(gains, n_v, axis=0)  # robot i = candidate i // V on plant i % V
        law = batch_law(self.base_spec, self.controller, len(g), self.space.per_robot(g))
        run = simulate_batch(
            batch_model(self.plants * n_c), law, self.trajectory, self.scenario.duration,
            self.integration_step, self.start, disturbance=np.tile(self.disturbance, (n_c, 1)),
            measurement_noise=self.noise, metrics_from=self.scenario.metrics_from,
            error_bound=self.error_bound,
        )  # fmt: skip
        self.evaluations += n_c
        terms = cost_terms(run, self.cost, self.scenario.plant.max_wheel_torque)
        per_robot = total_cost(terms, self.cost.weights).reshape(n_c, n_v)
        q = self.cost.quantile
        costs = per_robot.mean(axis=1) if q is None else np.quantile(per_robot, q, axis=1)
        return costs, {k: v.reshape(n_c, n_v).mean(axis=1) for k, v in terms.items()}

    def scenario_gains(self) -> np.ndarray:
        """The scenario's own values as one row of the search space (its gains, ki 0 when it
        has none; its tunable settings, their defaults when it has none)."""
        return self.space.row(self.scenario.controller)

    def spec_of(self, controller: dict) -> dict:
        """A ``make_law`` spec of the law sampled at the tuning period, the keys of the
        scenario's ``controller`` that this law takes kept."""
        keys = LAW_TYPES[self.kind].spec_keys()
        spec = {k: v for k, v in controller.items() if k in keys}
        spec.update(type=self.kind, sample_period=self.period)
        return spec

    def spec(self, gains) -> dict:
        """A ``make_law`` spec of the law sampled at the tuning period with this row."""
        return self.space.with_row(self.base_spec, gains)


def _evaluate_rows(task):
    """Engine task: (problem, candidate rows) -> (costs, terms)."""
    problem, rows = task
    return problem.evaluate_batch(rows)


@dataclass
class SearchResult:
    gains: np.ndarray  # best row of the search space (kp | kv | ki | settings), 4 digits
    cost: float
    terms: dict
    history: list  # best cost after each generation


def cross_entropy_search(problem, bounds, candidates, generations, rng, elite=0.1, progress=None):
    """CEM on the logarithms of the search space, within ``bounds`` {name: (lo, hi)}:
    generation 0 log-uniform within the bounds; then Gaussian around the elite mean, mean and
    std smoothed (alpha 0.7), std floored at 2 % of the log range, samples clipped to the
    bounds; the best so far is carried into every generation."""
    lo, hi = problem.space.log_bounds(bounds)
    n_elite = max(2, round(elite * candidates))
    mean, std = 0.5 * (lo + hi), 0.5 * (hi - lo)
    best_z, best_cost, history = None, math.inf, []
    if progress:  # the first generation can take a while: say it started
        progress(0, generations, problem.evaluations, best_cost)
    for g in range(generations):
        if g == 0:
            z = rng.uniform(lo, hi, (candidates, len(lo)))
        else:
            z = np.clip(mean + std * rng.standard_normal((candidates, len(lo))), lo, hi)
            z[0] = best_z
        costs, _ = problem.evaluate(np.exp(z))
        order = np.argsort(costs, kind="stable")
        if costs[order[0]] < best_cost:
            best_cost, best_z = float(costs[order[0]]), z[order[0]].copy()
        elites = z[order[:n_elite]]
        alpha = 1.0 if g == 0 else 0.7
        mean = alpha * elites.mean(axis=0) + (1 - alpha) * mean
        std = np.maximum(alpha * elites.std(axis=0) + (1 - alpha) * std, 0.02 * (hi - lo))
        history.append(best_cost)
        if progress:
            progress(g + 1, generations, problem.evaluations, best_cost)
    gains = np.array([float(f"{v:.4g}") for v in np.exp(best_z)])
    costs, terms = problem.evaluate(gains[None, :])
    return SearchResult(gains, float(costs[0]), {k: float(v[0]) for k, v in terms.items()}, history)


def tuned_parameters(problem: Problem, gains) -> dict:
    """ct_controller's parameters (nested ROS 2 parameter file) for this row: the gains, or
    the law's settings (every one, the tuned ones with their tuned values)."""
    params = {"controller_type": problem.kind, "sample_period": problem.period}
    params.update(problem.space.parameters(problem.base_spec, gains))
    limit = problem.base_spec.get("integral_limit")
    if LAW_TYPES[problem.kind].takes_integral_limit and limit:
        params["integral_limit"] = float(limit)
    robot = problem.scenario.controller_robot
    if robot != robot_from_parameter_file():  # else ct_controller's default model is right
        params["robot"] = {f.name: float(getattr(robot, f.name)) for f in dataclasses.fields(robot)}
    return {"ct_controller": {"ros__parameters": params}}
