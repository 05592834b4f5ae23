"""``experiment``: run a scenario offline, print the metrics table, write JSON and plots.

ros2 run wmr_controller experiment paper/pd_digital_case1.yaml --output runs/case1
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from wmr_controller.plots import write_plots
from wmr_controller.report import metrics_table, write_metrics_json
from wmr_controller.scenario import Scenario, load_scenario
from wmr_controller.simulation import simulate
from wmr_controller.tuning.loop_effects import wrap_law
from wmr_sim.errors import ConfigError
from wmr_sim.model import DiffDriveModel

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
    trajectory = scenario.trajectory()
    law = wrap_law(scenario.law(), scenario, duration or scenario.duration)  # noise, delay
    return simulate(
        DiffDriveModel(scenario.plant),
        law,
        trajectory,
        duration or scenario.duration,
        scenario.integration_step,
        scenario.start_state(trajectory),
        disturbance=scenario.disturbance,
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="experiment", description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="scenario YAML: a path, or a name under config/")
    parser.add_argument(
        "--output",
        type=Path,
        default=None,
        help="folder for metrics.json and the PNG plots (default runs/<name>)",
    )
    parser.add_argument("--duration", type=float, default=None, help="override, seconds")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
        if args.duration is not None and not 0 < args.duration < math.inf:
            raise ConfigError(f"--duration: must be > 0 and finite, got {args.duration}")
        check_size(args.duration or scenario.duration, scenario.integration_step)
        start = time.perf_counter()
        result = run_scenario(scenario, args.duration)
        elapsed = time.perf_counter() - start
        metrics = result.metrics(scenario.metrics_from)
        output = args.output or Path("runs") / scenario.name
        payload = {
            "scenario": scenario.name,
            "controller": scenario.controller,
            "trajectory": scenario.trajectory_spec,
            "duration": float(result.t[-1]),
            "control_period": result.control_period,
            "integration_step": result.integration_step,
            "saturated_fraction": float(result.saturated.mean()),
            "metrics_from": scenario.metrics_from,
            "metrics": metrics,
            "wall_time_s": elapsed,
        }
        write_metrics_json(output / "metrics.json", payload)
        plots = (
            []
            if args.no_plots
            else write_plots(result.t, result.q, result.q_d, result.error, output, scenario.name)
        )
    except (ConfigError, OSError) as exc:
        print(f"experiment: {exc}", file=sys.stderr)
        return 2
    print(
        f"scenario {scenario.name}: {scenario.controller.get('type')}, "
        f"{result.t[-1]:.2f} s, control period {result.control_period * 1e3:g} ms, "
        f"saturated {100 * payload['saturated_fraction']:.1f} % of the time"
    )
    print(metrics_table(metrics))
    print(f"wrote {output / 'metrics.json'}" + "".join(f"\nwrote {p}" for p in plots))
    return 0


if __name__ == "__main__":
    sys.exit(main())
