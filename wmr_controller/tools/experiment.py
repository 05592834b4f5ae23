"""``experiment``: run a scenario offline, print the metrics table, write JSON and plots.

experiment pd_digital_case1                  # config/paper/pd_digital_case1.yaml
ros2 run wmr_controller experiment paper/pd_digital_case1.yaml --output runs/case1
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from wmr_controller.common.constants import DEFAULT_SAMPLE_PERIOD
from wmr_controller.common.errors import ConfigError
from wmr_controller.sim.closed_loop import check_size, run_scenario
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.tools.cli import SCENARIO_HELP, Parser, option, parse
from wmr_controller.tools.plots import write_plots
from wmr_controller.tools.report import metrics_table, write_metrics_json


def build_parser() -> Parser:
    parser = Parser(
        "experiment",
        "Run a scenario offline (the simulator of sim/closed_loop.py, no ROS): print the "
        "tracking-error table, write metrics.json and three PNG plots.",
        examples=(
            "experiment pd_digital_case1",
            "experiment paper/pd_ct_axis_best.yaml --output runs/best",
            "experiment controllers/figure_eight_backstepping_ct --duration 5 --no-plots",
        ),
    )
    parser.add_argument("scenario", help=SCENARIO_HELP)
    option(parser, "--output", type=Path, metavar="DIR", default_text="runs/<scenario name>",
           help="folder for metrics.json and the PNG plots")  # fmt: skip
    option(parser, "--duration", type=float, metavar="S", unit="s", range="> 0",
           default_text="the scenario's duration", help="robot time to simulate")  # fmt: skip
    option(parser, "--no-plots", action="store_true", help="write no PNG plots")
    return parser


def main(argv=None) -> int:
    args = parse(build_parser(), argv)
    if args is None:
        return 2
    try:
        scenario = load_scenario(args.scenario)
        if args.duration is not None and not 0 < args.duration < math.inf:
            raise ConfigError(f"--duration: must be > 0 and finite, got {args.duration}")
        check_size(args.duration or scenario.duration, scenario.integration_step)
        start = time.perf_counter()
        result = run_scenario(scenario, args.duration)
        elapsed = time.perf_counter() - start
        sample_period = scenario.controller.get("sample_period") or DEFAULT_SAMPLE_PERIOD
        metrics = result.sample_metrics(sample_period, scenario.metrics_from)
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
            "metrics_sample_period": sample_period,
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
    window = f"t = k {sample_period:g} s, from {scenario.metrics_from:g} s"
    print(f"tracking error at the samples {window}:")
    print(metrics_table(metrics))
    print(f"wrote {output / 'metrics.json'}" + "".join(f"\nwrote {p}" for p in plots))
    return 0


if __name__ == "__main__":
    sys.exit(main())
