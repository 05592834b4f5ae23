"""Candidate evaluations per second: the batched tuning path, compiled and numpy, vs one scalar
``simulate`` per run.

    python bench/bench_tune.py [--candidates 512] [--generations 2] [--variations 8]
                               [--integration-step S] [--numpy-generations 1]
                               [--baseline-candidates 2] [--workers N] [--full]

A candidate evaluation = one gain set scored on the 20 s scenario (pd_digital_case1 run for
20 s) over all V plant variations, i.e. V closed-loop runs, at the scenario's own integration
step (1 ms) unless told. The batched path is ``tune.Problem.evaluate`` (one batched simulation of
candidates x variations per generation) in this process, with the compiled kernel (its threads:
``kernel_threads``) and with the numpy loop on the same candidates; ``--workers N`` also times it
on a local cluster of N workers (each kernel on one thread), as ``tune`` runs by default. The
baseline runs candidates through ``simulation.simulate`` with the scalar law, one run per
(candidate, variation), with the same plants, disturbances and measurement noise. The same
search (seeded, a few generations) runs on both loops: the same gains, the costs' largest
relative difference. Target: 10,000 evaluations in <= 60 s; ``--full`` times a whole default
``tune`` search (20 x 512 = 10,240 evaluations) with the compiled kernel.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import time

import numpy as np

from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.common.yaml_io import load_yaml
from wmr_controller.laws.registry import make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.sim import batch_kernel
from wmr_controller.sim.closed_loop import simulate
from wmr_controller.sim.scenario import parse_scenario
from wmr_controller.tools import tune
from wmr_controller.tuning.cost import CostSpec
from wmr_controller.tuning.engine import Engine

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


@contextlib.contextmanager
def numpy_loop():
    """simulate_batch on the numpy loop meanwhile (its documented switch)."""
    old = os.environ.get("WMR_BATCH_KERNEL")
    os.environ["WMR_BATCH_KERNEL"] = "numpy"
    try:
        yield
    finally:
        if old is None:
            del os.environ["WMR_BATCH_KERNEL"]
        else:
            os.environ["WMR_BATCH_KERNEL"] = old


def timed_evaluations(problem, gains):
    """Wall seconds of problem.evaluate over each generation's rows, and the costs."""
    start = time.perf_counter()
    costs = [problem.evaluate(g)[0] for g in gains]
    return time.perf_counter() - start, np.concatenate(costs)


def same_search(problem, generations, candidates):
    """A short seeded search on each loop: do they end at the same gains, how far apart are
    their best costs and their costs generation by generation (relative)."""
    out = {}
    for name, ctx in (("compiled", contextlib.nullcontext()), ("numpy", numpy_loop())):
        with ctx:
            rng = np.random.default_rng(5)
            out[name] = tune.cross_entropy_search(
                problem, tune.GAIN_BOUNDS, candidates, generations, rng
            )  # fmt: skip
    a, b = out["compiled"], out["numpy"]
    history = np.abs(np.array(a.history) / np.array(b.history) - 1.0)
    return {
        "generations": generations,
        "candidates": candidates,
        "same_gains": bool(np.array_equal(a.gains, b.gains)),
        "best_cost_compiled": a.cost,
        "best_cost_numpy": b.cost,
        "max_relative_cost_difference": float(max(history.max(), abs(a.cost / b.cost - 1.0))),
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--candidates", type=int, default=512, help="per batched generation")
    p.add_argument("--generations", type=int, default=2, help="batched generations timed")
    p.add_argument("--variations", type=int, default=8)
    p.add_argument("--integration-step", type=float, help="default: the scenario's own")
    p.add_argument("--numpy-generations", type=int, default=1, help="of the batched ones")
    p.add_argument("--baseline-candidates", type=int, default=2)
    p.add_argument("--workers", type=int, default=0, help="also on a local cluster of N")
    p.add_argument("--search-generations", type=int, default=3, help="the same-search check")
    p.add_argument("--search-candidates", type=int, default=64)
    p.add_argument("--full", action="store_true", help="also time a full default search")
    args = p.parse_args(argv)
    scenario = scenario_20s()
    rng = np.random.default_rng(0)
    spec = tune.VariationSpec(count=args.variations)
    h = args.integration_step or scenario.integration_step
    problem = tune.Problem(scenario, "pd_digital", CostSpec(), spec, rng, h)
    steps = round(scenario.duration / h)
    gains = [random_gains(problem, args.candidates, rng) for _ in range(args.generations)]
    out = {
        "load_average_1min_at_start": round(os.getloadavg()[0], 2),
        "scenario": f"{scenario.name} for {scenario.duration:g} s",
        "control_period_s": problem.period,
        "integration_step_s": problem.integration_step,
        "variations_per_candidate": args.variations,
        "kernel_threads": batch_kernel.threads(),
    }

    def figures(wall, n):
        rate = n / wall
        return {
            "candidate_evaluations": n,
            "wall_s": round(wall, 3),
            "candidate_evaluations_per_s": round(rate, 3),
            "robot_steps_per_s": round(rate * args.variations * steps),
            "projected_s_for_10000_evaluations": round(TARGET_EVALUATIONS / rate, 1),
        }

    problem.evaluate(gains[0][:2])  # the kernel compiled or loaded
    wall, costs = timed_evaluations(problem, gains)
    out["batched"] = figures(wall, costs.size)
    out["batched"]["robots_per_batch"] = args.candidates * args.variations
    with numpy_loop():
        wall, ref = timed_evaluations(problem, gains[: args.numpy_generations])
    out["batched_numpy"] = figures(wall, ref.size)
    out["batched_numpy"]["max_relative_cost_difference"] = float(
        np.max(np.abs(costs[: ref.size] / ref - 1.0))
    )  # fmt: skip
    out["speedup_vs_numpy"] = round(
        out["batched"]["candidate_evaluations_per_s"]
        / out["batched_numpy"]["candidate_evaluations_per_s"], 1,
    )  # fmt: skip
    if args.workers:
        engine = Engine(workers=args.workers)
        with engine:
            problem.engine, problem.chunk_candidates = engine, 1
            problem.evaluate(gains[0][: 2 * args.workers])  # every worker's kernel loaded
            problem.chunk_candidates = 256  # as tune's default
            wall, _ = timed_evaluations(problem, gains)
            problem.engine = None
        out[f"batched_local_{args.workers}_workers"] = figures(wall, costs.size)
    base = random_gains(problem, args.baseline_candidates, rng)
    start = time.perf_counter()
    scalar_evaluations(problem, base)
    out["single_run_loop"] = figures(time.perf_counter() - start, len(base))
    out["speedup_vs_single_run_loop"] = round(
        out["batched"]["candidate_evaluations_per_s"]
        / out["single_run_loop"]["candidate_evaluations_per_s"], 1,
    )  # fmt: skip
    out["same_search"] = same_search(problem, args.search_generations, args.search_candidates)
    if args.full:
        search_rng = np.random.default_rng(1)
        start = time.perf_counter()
        tune.cross_entropy_search(problem, tune.GAIN_BOUNDS, 512, 20, search_rng)
        out["full_default_search_s"] = round(time.perf_counter() - start, 1)
        out["full_default_search_evaluations"] = 512 * 20 + 1
    out["target_s_for_10000_evaluations"] = TARGET_S
    out["load_average_1min_at_end"] = round(os.getloadavg()[0], 2)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
