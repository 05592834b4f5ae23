"""``experiment``: run a scenario offline, print the metrics table, write JSON and plots.

experiment pd_digital_case1                  # config/paper/pd_digital_case1.yaml
ros2 run wmr_controller experiment paper/pd_digital_case1.yaml --output runs/case1
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from wmr_controller.common.errors import ConfigError
from wmr_controller.sim.closed_loop import check_size, run_scenario
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.sim.scenario_spec import DURATION
from wmr_controller.tools.cli import (
    SCENARIO_HELP,
    Parser,
    check_writable_folder,
    flag_of,
    guarded,
    option,
    warner,
)
from wmr_controller.tools.plots import write_plots
from wmr_controller.tools.report import metrics_table, write_metrics_json

DURATION_OPTION = DURATION.unset("the scenario's duration").named("--duration")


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
           help="folder for metrics.json and the PNG plots: new or empty, or with --force "
           "replaced")  # fmt: skip
    option(parser, "--duration", type=float, metavar="S", unit="s",
           range=DURATION_OPTION.range_text() + ", whole sample periods",
           default_text=DURATION_OPTION.default_text,
           help="robot time to simulate")  # fmt: skip
    option(parser, "--no-plots", action="store_true", help="write no PNG plots")
    option(parser, "--force", action="store_true",
           help="replace what an earlier run wrote in --output")  # fmt: skip
    option(parser, "--strict", action="store_true",
           help="an unknown key of the scenario is an error, not a warning")  # fmt: skip
    return parser


def check_output(folder: Path, force: bool) -> None:
    """A folder that is new or empty, or replaced with --force; writable (before the run)."""
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"--output: {folder} exists and is not a folder")
    if folder.is_dir() and any(folder.iterdir()) and not force:
        raise ConfigError(f"--output: {folder} is not empty (--force replaces what a run wrote)")
    check_writable_folder(folder)


def law_period_text(scenario, result) -> str:
    """How the law ran: sampled every T (its own period), or continuous at every step."""
    period = scenario.law().sample_period
    if period is None:
        return "continuous law (evaluated at every integration step)"
    return f"control period {period * 1e3:g} ms"


@guarded("experiment", "nothing written")
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    scenario = load_scenario(args.scenario, warner("experiment"), args.strict)
    scenario = scenario.with_duration(args.duration, flag_of("duration"))
    check_size(scenario.duration, scenario.integration_step)
    output = args.output or Path("runs") / scenario.name
    check_output(output, args.force)
    start = time.perf_counter()
    result = run_scenario(scenario)
    elapsed = time.perf_counter() - start
    sample_period = scenario.sample_period
    metrics = result.sample_metrics(sample_period, scenario.metrics_from)
    payload = {
        "scenario": scenario.name,
        "controller": scenario.raw.get("controller"),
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
    print(
        f"scenario {scenario.name}: {scenario.controller.get('type')}, "
        f"{result.t[-1]:.2f} s, {law_period_text(scenario, result)}, integration step "
        f"{result.integration_step * 1e3:g} ms, saturated "
        f"{100 * payload['saturated_fraction']:.1f} % of the time"
    )
    window = f"t = k {sample_period:g} s, from {scenario.metrics_from:g} s"
    print(f"tracking error at the samples {window}:")
    print(metrics_table(metrics))
    print(f"wrote {output / 'metrics.json'}" + "".join(f"\nwrote {p}" for p in plots))
    return 0


if __name__ == "__main__":
    sys.exit(main())
