"""Candidate evaluations per second: the batched tuning path vs one scalar ``simulate`` per run.

    python bench/bench_tune.py [--candidates 512] [--generations 2] [--variations 8]
                               [--integration-step 0.01] [--baseline-candidates 2] [--full]

A candidate evaluation = one gain set scored on the 20 s scenario (pd_digital_case1 run for
20 s) over all V plant variations, i.e. V closed-loop runs. The batched path is
``tune.Problem.evaluate`` (one batched simulation of candidates x variations per generation);
the baseline runs the same candidates through ``simulation.simulate`` with the scalar law, one
run per (candidate, variation), with the same plants, disturbances and measurement noise.
Target: 10,000 evaluations in <= 60 s. ``--full`` also times a whole default ``tune`` search.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.common.yaml_io import load_yaml
from wmr_controller.laws.registry import make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.sim.closed_loop import simulate
from wmr_controller.sim.scenario import parse_scenario
from wmr_controller.tools import tune
from wmr_controller.tuning.cost import CostSpec

TARGET_EVALUATIONS, TARGET_S = 10_000, 60.0


class Noisy:
    """A scalar law fed the measurement noise of one variation (as the batch path does)."""

    def __init__(self, law, noise):
        self.law, self.noise, self.k, self.sample_period = law, noise, 0, law.sample_period

    def reset(self):
        self.law.reset()
        self.k = 0

    def compute(self, q, dq, q_d, dq_d, d2q_d, dt):
        n = self.noise[self.k]
        self.k += 1
        q = [a + b for a, b in zip(q, n[:3], strict=True)]
        dq = [a + b for a, b in zip(dq, n[3:], strict=True)]
        return self.law.compute(q, dq, q_d, dq_d, d2q_d, dt)


def scenario_20s():
    path = CONFIG_DIR / "paper" / "pd_digital_case1.yaml"
    data = dict(load_yaml(path, "scenario"), duration=20.0)
    return parse_scenario(data, path.parent, path)


def random_gains(problem, n, rng):
    lo = np.log(np.repeat([tune.GAIN_BOUNDS[k][0] for k in problem.gain_names], 3))
    hi = np.log(np.repeat([tune.GAIN_BOUNDS[k][1] for k in problem.gain_names], 3))
    return np.exp(rng.uniform(lo, hi, (n, len(lo))))


def scalar_evaluations(problem, gains):
    """The single-run loop: V scalar simulations per candidate."""
    sc = problem.scenario
    start = sc.start_state(problem.trajectory)
    for row in gains:
        for v, plant in enumerate(problem.plants):
            law = Noisy(make_law(problem.spec(row), problem.controller), problem.noise[:, v])
            simulate(
                DiffDriveModel(plant), law, problem.trajectory, sc.duration,
                problem.integration_step, start, disturbance=tuple(problem.disturbance[v]),
            )  # fmt: skip


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--candidates", type=int, default=512, help="per batched generation")
    p.add_argument("--generations", type=int, default=2, help="batched generations timed")
    p.add_argument("--variations", type=int, default=8)
    p.add_argument("--integration-step", type=float, default=0.01)
    p.add_argument("--baseline-candidates", type=int, default=2)
    p.add_argument("--full", action="store_true", help="also time a full default search")
    args = p.parse_args(argv)
    scenario = scenario_20s()
    rng = np.random.default_rng(0)
    spec = tune.VariationSpec(count=args.variations)
    problem = tune.Problem(scenario, "pd_digital", CostSpec(), spec, rng, args.integration_step)
    steps = round(scenario.duration / args.integration_step)
    gains = [random_gains(problem, args.candidates, rng) for _ in range(args.generations)]
    start = time.perf_counter()
    for g in gains:
        problem.evaluate(g)
    batched_s = time.perf_counter() - start
    n_batched = args.candidates * args.generations
    base = random_gains(problem, args.baseline_candidates, rng)
    start = time.perf_counter()
    scalar_evaluations(problem, base)
    scalar_s = time.perf_counter() - start
    rate_b, rate_s = n_batched / batched_s, len(base) / scalar_s
    out = {
        "scenario": f"{scenario.name} for {scenario.duration:g} s",
        "control_period_s": problem.period,
        "integration_step_s": problem.integration_step,
        "variations_per_candidate": args.variations,
        "batched": {
            "candidate_evaluations": n_batched,
            "robots_per_batch": args.candidates * args.variations,
            "wall_s": round(batched_s, 3),
            "candidate_evaluations_per_s": round(rate_b, 2),
            "robot_steps_per_s": round(rate_b * args.variations * steps),
        },
        "single_run_loop": {
            "candidate_evaluations": len(base),
            "wall_s": round(scalar_s, 3),
            "candidate_evaluations_per_s": round(rate_s, 3),
            "robot_steps_per_s": round(rate_s * args.variations * steps),
        },
        "speedup": round(rate_b / rate_s, 1),
        "projected_s_for_10000_evaluations": {
            "batched": round(TARGET_EVALUATIONS / rate_b, 1),
            "single_run_loop": round(TARGET_EVALUATIONS / rate_s, 1),
            "target": TARGET_S,
        },
    }
    if args.full:
        search_rng = np.random.default_rng(1)
        start = time.perf_counter()
        tune.cross_entropy_search(problem, tune.GAIN_BOUNDS, 512, 20, search_rng)
        out["full_default_search_s"] = round(time.perf_counter() - start, 1)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
