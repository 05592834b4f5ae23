"""``sweep``: Monte Carlo robustness report of one law and gain set over declared variations.

    sweep --distribution sweeps/bearcat_robustness.yaml --output runs/sweep
    sweep paper/pd_digital_case1.yaml --params config/tuned/pd_digital_case1.yaml \
          --distribution sweeps/bearcat_robustness.yaml --output runs/tuned --count 100000
    sweep ... --scheduler tcp://head:8786          # on a running Dask cluster

Writes DIR/report.json (failure rate, error quantiles, worst cases), DIR/worst/*.yaml (each
worst case as a scenario: ``experiment`` on it reproduces it), DIR/hist_<scenario>.png and
DIR/worst_<scenario>.png. Every argument and file is checked before any work, and a previous
result in DIR is replaced only with --force (docs/tuning.md).
"""

from __future__ import annotations

import json
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import NodeSpec, boolean, flatten
from wmr_controller.common.paths import find_file
from wmr_controller.common.yaml_io import load_yaml
from wmr_controller.laws.parameters import law_mapping
from wmr_controller.laws.registry import make_law
from wmr_controller.model.dynamics import DiffDriveModel, RobotParameters
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.runtime.controller_params import controller_spec
from wmr_controller.sim.batch import compiled_law
from wmr_controller.sim.scenario import load_scenario, parse_scenario
from wmr_controller.tools.cli import (
    SCENARIO_HELP,
    Parser,
    check_writable_folder,
    checked_options,
    guarded,
    option,
    spec_options,
    warner,
)
from wmr_controller.tuning import sweep_report, sweep_run
from wmr_controller.tuning.engine import (
    KERNEL_PRELOAD,
    ProgressBar,
    add_engine_options,
    engine_from_args,
)
from wmr_controller.tuning.sweep_file import SWEEP_KEYS, load_spec, with_overrides

REPORT = "report.json"
FROM_FILE = "the distribution file's"
OVERRIDES = ("count", "seed", "chunk_size", "worst_cases", "integration_step")


def options_spec() -> NodeSpec:
    """sweep's options: overrides of the distribution file's keys (the same ParamSpecs), and
    its own switches."""
    file_keys = [SWEEP_KEYS[n].unset(FROM_FILE) for n in OVERRIDES]
    file_keys[-1] = file_keys[-1].unset(f"{FROM_FILE}, else each scenario's own integration_step")
    own = (
        boolean("no_plots", False, "Write no PNG files"),
        boolean("quiet", False, "No progress bar"),
        boolean("force", False, "Replace a previous sweep result in --output"),
    )
    return NodeSpec("sweep", "sweep's options", (*file_keys, *own), what="option of sweep")


def build_parser() -> Parser:
    p = Parser(
        "sweep",
        "Monte Carlo robustness report of one law and gain set (each scenario's own, or a "
        "tune output with --params) over a declared distribution of variations, in chunks "
        "on a Dask engine. Writes DIR/report.json (failure rate, error quantiles, worst "
        "cases), DIR/worst/*.yaml (each worst case as a scenario: experiment on it "
        "reproduces it), DIR/hist_<scenario>.png and DIR/worst_<scenario>.png. Every "
        "argument and file is checked before any work; a previous result in DIR is replaced "
        "only with --force. The plant is integrated at each scenario's own integration_step "
        "unless the distribution or --integration-step says otherwise; the step used is "
        "printed (docs/tuning.md).",
        examples=(
            "sweep --distribution sweeps/bearcat_robustness.yaml --output runs/sweep",
            "sweep paper/pd_digital_case1.yaml --params config/tuned/pd_digital_case1.yaml "
            "--distribution bearcat_robustness --output runs/tuned --count 1000 --in-process",
            "sweep ... --scheduler tcp://head:8786       # on a running Dask cluster",
        ),
    )
    p.add_argument(
        "scenarios", nargs="*",
        help=SCENARIO_HELP + " (default: the distribution's scenarios:)",
    )  # fmt: skip
    option(p, "--distribution", required=True, metavar="FILE",
           help="the variations (YAML): a path, or a name in config/ or config/sweeps/ "
           "(required)")  # fmt: skip
    option(p, "--output", required=True, metavar="DIR",
           help="result folder: new, empty, or a previous sweep result (replaced with "
           "--force) (required)")  # fmt: skip
    option(p, "--params", metavar="FILE", default_text="each scenario's own law and gains",
           help="ct_controller parameter file (tune's output; a name in config/tuned/ too): "
           "its law and gains")  # fmt: skip
    spec_options(p, options_spec(), {"integration_step": "S"})
    add_engine_options(p)
    return p


def resolve_file(name: str, what: str, folder: str) -> Path:
    """A path, a name under config/, or a bare name in config/<folder> (``.yaml`` optional)."""
    return find_file(name, what, (folder,))


def check_output(path: Path, force: bool) -> None:
    """Refuse a folder that exists and is not empty, unless it holds a previous sweep result
    and ``force`` is set; refuse one that cannot be written (before any work)."""
    if path.exists() and not path.is_dir():
        raise ConfigError(f"--output: {path} exists and is not a folder")
    if path.is_dir() and any(path.iterdir()):
        try:
            previous = json.loads((path / REPORT).read_text())
            ok = isinstance(previous, dict) and previous.get("tool") == "sweep"
        except (OSError, ValueError):
            ok = False
        if not ok:
            raise ConfigError(f"--output: {path} is not empty and holds no sweep {REPORT}")
        if not force:
            raise ConfigError(f"--output: {path} holds a previous sweep result (--force "
                              "replaces it)")  # fmt: skip
    check_writable_folder(path.parent)  # the result is written beside it, then moved in


def controller_from_params(path, warn=None) -> tuple[dict, RobotParameters]:
    """(make_law spec, controller model) from a ct_controller parameter file (tune's output),
    every name and value checked as ct_controller checks them (an unknown one: a warning)."""
    data = load_yaml(path, "--params")
    try:
        p = data["ct_controller"]["ros__parameters"]
    except (KeyError, TypeError):
        raise ConfigError(f"--params: {path} has no 'ct_controller: ros__parameters:'") from None
    if not isinstance(p, dict):
        raise ConfigError(f"--params: {path}: ros__parameters is not a mapping")
    try:
        values = controller_spec().validate(flatten(p), warn)
        spec = law_mapping(values)
        make_law(spec, DiffDriveModel(robot_from_parameter_file()))
    except ConfigError as exc:
        raise ConfigError(f"--params: {exc}") from None
    robot = p.get("robot")
    model = (
        RobotParameters.from_mapping(robot, "--params: robot") if robot is not None
        else robot_from_parameter_file()
    )  # fmt: skip
    return spec, model


def prepare(args, warn=None):
    """Everything checked, nothing written: (spec, cases)."""
    path = resolve_file(args.distribution, "--distribution", "sweeps")
    spec = load_spec(path, warn, args.strict)
    spec = with_overrides(spec, **{n: getattr(args, n) for n in OVERRIDES})
    names = args.scenarios or list(spec.scenarios)
    if not names:
        raise ConfigError("scenarios: none given (on the command line or in the distribution)")
    params = None
    if args.params:
        params = controller_from_params(resolve_file(args.params, "--params", "tuned"), warn)
    cases = []
    for name in names:
        scenario = load_scenario(name, warn, args.strict)
        cases.append(sweep_run.prepare_case(scenario, spec, name, params))
    check_output(Path(args.output), args.force)
    return spec, cases


# ---- plots and the check of the worst cases through experiment's loop -----------------------
def rerun(data: dict):
    """The scalar closed loop (experiment's run_scenario) of a written scenario mapping."""
    from wmr_controller.sim.closed_loop import run_scenario  # noqa: PLC0415

    scenario = parse_scenario(yaml.safe_load(yaml.safe_dump(data, sort_keys=False)), strict=True)
    return scenario, run_scenario(scenario)


def reproduction(case, worst: dict, scenario, result) -> dict:
    """How the scalar rerun compares with the sweep's numbers for this worst case."""
    if worst["failed_at"] is not None:  # the error first leaves the bound at that sample
        ratio = round(case.period / case.step)
        e = result.error[::ratio]
        out = (np.hypot(e[:, 0], e[:, 1]) > case.error_bound) | (np.abs(e[:, 2]) > case.error_bound)
        k = int(np.argmax(out)) if out.any() else None
        return {"failed_at": None if k is None else float(result.t[::ratio][k])}
    metrics = result.sample_metrics(case.period, scenario.metrics_from)  # as experiment does
    diff = 0.0
    for axis, values in worst["metrics"].items():
        for key, value in values.items():
            ref = metrics[axis][key]
            diff = max(diff, abs(ref - value) / max(abs(ref), 1e-300))
    return {"max_rel_diff": diff}


def write_plots(out: Path, case, m: dict, report: dict, reruns: list) -> list:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    ok = ~np.isfinite(m["failed_at"])
    files = []
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, key, label in (
        (axes[0], "max_position", "max |(e_x, e_y)| [m]"),
        (axes[1], "max_abs_theta", "max |e_theta| [rad]"),
    ):
        values = m[key][ok]
        if len(values):
            ax.hist(values, bins=min(60, max(10, len(values) // 20)), color="tab:blue")
            stats = report["stats"][key]
            for q, style in (("q0.5", "--"), ("q0.99", ":")):
                ax.axvline(stats[q], color="k", ls=style, label=f"{q} = {stats[q]:.3g}")
            ax.axvline(report["nominal"]["metrics"]["theta"]["max_abs"] if key != "max_position"
                       else report["nominal"]["max_position"], color="tab:green",
                       label="nominal")  # fmt: skip
            ax.legend(fontsize=8)
        ax.set_xlabel(label)
        ax.set_ylabel("variations")
    fig.suptitle(
        f"{case.name}: {report['variations']} variations, {report['failures']} failed "
        f"(rate <= {report['failure_rate_upper_95']:.2g} at 95 %)"
    )
    fig.tight_layout()
    files.append(out / f"hist_{case.name}.png")
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)
    if reruns:
        fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
        for label, result in reruns:
            e = result.error
            axes[0].plot(result.t, np.hypot(e[:, 0], e[:, 1]), label=label, lw=1)
            axes[1].plot(result.t, e[:, 2], label=label, lw=1)
        if case.scenario.metrics_from > 0:
            for ax in axes:
                ax.axvline(case.scenario.metrics_from, color="0.5", ls="--", lw=0.8)
            axes[0].annotate("metrics from", (case.scenario.metrics_from, 0), fontsize=8)
        axes[0].set_ylabel("|(e_x, e_y)| [m]")
        axes[1].set_ylabel("e_theta [rad]")
        axes[1].set_xlabel("t [s]")
        axes[0].legend(fontsize=8)
        axes[0].set_title(f"{case.name}: worst cases (rerun from worst/*.yaml) and nominal")
        fig.tight_layout()
        files.append(out / f"worst_{case.name}.png")
        fig.savefig(files[-1], dpi=100)
        plt.close(fig)
    return files


def write_result(out: Path, spec, cases, per_case, reports, run_info, plots: bool,
                 say=lambda text: None) -> None:  # fmt: skip
    """Write into a fresh folder beside ``out``, then put it in place of ``out``."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        (tmp / "worst").mkdir()
        for case, m, report in zip(cases, per_case, reports, strict=True):
            say(f"{case.name}: {len(report['worst'])} worst cases rerun through experiment's "
                f"loop{' and plotted' if plots else ''}")  # fmt: skip
            reruns = []
            if plots:
                nominal = sweep_report.worst_case_scenario(case, spec, None, 0)
                reruns.append(("nominal", rerun(nominal)[1]))
            for w in report["worst"]:
                data = sweep_report.worst_case_scenario(case, spec, w["variation"], w["rank"])
                name = f"{data['name']}.yaml"
                header = (
                    f"# {data['description']} (sweep, docs/tuning.md).\n"
                    f"# Reproduce: experiment {name}\n"
                )
                (tmp / "worst" / name).write_text(header + yaml.safe_dump(data, sort_keys=False))
                w["file"] = f"worst/{name}"
                scenario, result = rerun(data)
                w["experiment_check"] = reproduction(case, w, scenario, result)
                reruns.append((f"worst {w['rank']} (v{w['variation']})", result))
            if plots:
                write_plots(tmp, case, m, report, reruns)
        doc = {
            "tool": "sweep",
            "format": 1,
            "distribution": spec.as_dict(),
            "scenarios": reports,
            "suite": sweep_report.suite_summary(reports),
            "run": run_info,
        }
        (tmp / REPORT).write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
        old = None
        if out.exists():
            old = out.with_name(f".{out.name}.old")
            if old.exists():
                shutil.rmtree(old)
            out.rename(old)
        tmp.rename(out)
        if old is not None:
            shutil.rmtree(old)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def say(args, text: str) -> None:
    if not args.quiet:
        print(f"sweep: {text}", file=sys.stderr)


def run(args) -> dict:
    spec, cases = prepare(args, warner("sweep"))
    for case in cases:  # the integration step used, said before the work
        origin = "the distribution's" if spec.integration_step else "the scenario's"
        print(f"sweep: {case.name}: {case.controller['type']} at T = {case.period:g} s, "
              f"integration step {case.step:g} s ({origin})", file=sys.stderr)  # fmt: skip
    tasks = sweep_run.chunk_tasks(cases, spec)
    start = time.perf_counter()
    compiled = any(compiled_law(case.controller["type"]) for case in cases)
    with engine_from_args(args, KERNEL_PRELOAD if compiled else None) as engine:
        info = engine.describe()
        bar = None if args.quiet else ProgressBar("sweep")
        results = engine.map(sweep_run.evaluate_chunk, tasks, bar)
    wall = time.perf_counter() - start
    per_case, reports, i = [], [], 0
    for case in cases:
        say(args, f"{case.name}: statistics of {spec.count} variations, the nominal run")
        n_chunks = math.ceil(spec.count / spec.chunk_size)
        m = sweep_report.concat(results[i : i + n_chunks])
        i += n_chunks
        per_case.append(m)
        nominal = sweep_run.evaluate_nominal(case, spec)
        reports.append(sweep_report.summarize(case, spec, m, nominal))
    steps = sum(round(c.scenario.duration / c.step) for c in cases) * spec.count
    info.update(chunks=len(tasks), wall_s=round(wall, 3), robot_steps=steps,
                robot_steps_per_s=round(steps / wall))  # fmt: skip
    write_result(Path(args.output), spec, cases, per_case, reports, info, not args.no_plots,
                 lambda text: say(args, text))  # fmt: skip
    return {"scenarios": reports, "suite": sweep_report.suite_summary(reports), "run": info}


@guarded("sweep", "the previous result in --output, if any, is left as it was")
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    for name, value in checked_options(args, options_spec()).items():
        setattr(args, name, value)
    result = run(args)
    for r in result["scenarios"]:
        s = r["stats"]["max_position"]
        q = "n/a" if s is None else f"{s['q0.99']:.4g} m (max {s['max']:.4g} m)"
        print(
            f"sweep: {r['name']} ({r['law']}): {r['failures']}/{r['variations']} failed "
            f"(<= {r['failure_rate_upper_95']:.3g} at 95 %), max position error q0.99 {q}, "
            f"integration step {r['integration_step']:g} s"
        )
    info = result["run"]
    print(
        f"sweep: {info['chunks']} chunks on {info['workers']} worker(s) ({info['mode']}) in "
        f"{info['wall_s']:.1f} s ({info['robot_steps_per_s']:.3g} robot-steps/s); "
        f"wrote {Path(args.output) / REPORT}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
