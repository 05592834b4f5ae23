"""``tune``: search per-axis gains for a scenario, robust over plant variations (docs/tuning.md).

    tune paper/pd_digital_case1.yaml --output config/tuned/pd_digital_case1.yaml --seed 0
    tune --report --output docs/tuning.md        # every config/paper/*.yaml: paper vs tuned

The paper ends by asking for "a good method for calculating the best values for the controller
parameters"; this is one: a cross-entropy search over log-gains, each generation evaluated in
one batched closed-loop simulation of candidates x plant variations (batch_simulation).
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
from pathlib import Path

import numpy as np
import yaml

from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.laws.paper_batch import batch_form
from wmr_controller.laws.registry import LAW_TYPES, make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.sim.closed_loop import check_size, simulate
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.tools.cli import SCENARIO_HELP, Parser, option
from wmr_controller.tuning.cost import DEFAULT_WEIGHTS, TERMS, CostSpec
from wmr_controller.tuning.engine import add_engine_options, engine_from_args
from wmr_controller.tuning.search import (  # noqa: F401 - re-exported for tests and bench
    DEFAULT_SAMPLE_PERIOD,
    GAIN_BOUNDS,
    MAX_TUNE_STEPS,
    Problem,
    SearchResult,
    VariationSpec,
    cross_entropy_search,
    draw_variations,
    tuned_parameters,
)


def progress_bar(gen, total, evaluations, best):
    done = round(20 * gen / total)
    sys.stderr.write(
        f"\rtune [{'#' * done}{'.' * (20 - done)}] generation {gen}/{total}  "
        f"evaluations {evaluations}  best cost {best:.5g} " + ("\n" if gen == total else "")
    )
    sys.stderr.flush()


# ---- the parameter file --------------------------------------------------------------------
def write_tuned(path, problem, result, source, seed, search, own_cost) -> None:
    w = problem.cost.weights
    agg = "mean" if problem.cost.quantile is None else f"{problem.cost.quantile:g} quantile"
    lines = [
        "# ct_controller gains found by `tune` (docs/tuning.md); use with --params-file.",
        f"# scenario: {problem.scenario.name} ({source}); law {problem.kind}, "
        f"T = {problem.period:g} s",
        f"# seed {seed}: {search}, {len(problem.plants)} plant variations, "
        f"integration step {problem.integration_step:g} s",
        f"# cost {result.cost:.6g} ({agg} over variations); the scenario's own gains: "
        f"{own_cost:.6g}",
        "# terms (mean over variations, x weight): "
        + ", ".join(f"{k} {result.terms[k]:.6g} (x{w[k]:g})" for k in TERMS),
    ]
    text = "\n".join(lines) + "\n"
    text += yaml.safe_dump(tuned_parameters(problem, result.gains), sort_keys=False)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


# ---- paper gains vs tuned gains (docs/tuning.md) -------------------------------------------
REPORT_BEGIN, REPORT_END = "<!-- BEGIN tune --report -->", "<!-- END tune --report -->"


def scalar_metrics(problem: Problem, gains) -> dict:
    """Per-axis metrics of the nominal scenario by the scalar ``simulate`` at the scenario's
    own integration step, the law sampled at the tuning period (as ct_controller runs it)."""
    sc = problem.scenario
    law = make_law(problem.spec(gains), problem.controller)
    res = simulate(
        DiffDriveModel(sc.plant), law, problem.trajectory, sc.duration, sc.integration_step,
        sc.start_state(problem.trajectory), disturbance=sc.disturbance,
    )  # fmt: skip
    return res.metrics(sc.metrics_from)


def report_rows(problem: Problem, tuned, own_cost, tuned_cost):
    """One summary row and three per-axis rows (Markdown)."""
    paper, name = problem.scenario_gains(), problem.scenario.name

    def text(g):
        return "; ".join(
            f"{n} " + "/".join(f"{v:.4g}" for v in g[3 * i : 3 * i + 3])
            for i, n in enumerate(problem.gain_names)
        )

    summary = (
        f"| {name} | {problem.kind} | paper: {text(paper)}<br>tuned: {text(tuned)} | "
        f"{own_cost:.4g} | {tuned_cost:.4g} |"
    )
    m_paper, m_tuned = scalar_metrics(problem, paper), scalar_metrics(problem, tuned)
    rows = []
    for axis in AXES:
        a, b = m_paper[axis], m_tuned[axis]
        ratio = [b[k] / a[k] if a[k] > 0 else math.nan for k in ("max_abs", "rms")]
        rows.append(
            f"| {name} | {axis} | {a['max_abs']:.4g} | {b['max_abs']:.4g} | {ratio[0]:.4g} | "
            f"{a['rms']:.4g} | {b['rms']:.4g} | {ratio[1]:.4g} |"
        )
    return summary, rows


def run_report(args, engine=None) -> str:
    """Tune every config/paper/*.yaml (files to config/tuned/), return the Markdown block."""
    summaries, axis_rows, skipped, searched = [], [], [], {}
    for path in sorted((CONFIG_DIR / "paper").glob("*.yaml")):
        kind = args.law or load_scenario(path).controller.get("type")
        if batch_form(kind) is None:
            skipped.append(f"{path.name} ({kind}: no batch form)")
            continue
        if not args.quiet:
            print(f"tune: {path.name}", file=sys.stderr)
        problem, result, own = tune_scenario(
            path, CONFIG_DIR / "tuned" / path.name, args, f"paper/{path.name}", searched, engine
        )
        summary, rows = report_rows(problem, result.gains, own, result.cost)
        summaries.append(summary)
        axis_rows += rows
    lines = [
        REPORT_BEGIN,
        f"Generated by `tune --report --output docs/tuning.md` (seed {args.seed}, "
        f"{args.generations} generations x {args.candidates} candidates, {args.variations} "
        "variations; the tuned files are in config/tuned/).",
        "",
        "| scenario | law | gains x/y/theta | cost, paper gains | cost, tuned |",
        "|---|---|---|---|---|",
        *summaries,
        "",
        "Nominal scenario (scalar `simulate`), error per axis; ratio = tuned / paper:",
        "",
        "| scenario | axis | max, paper | max, tuned | ratio | RMS, paper | RMS, tuned | ratio |",
        "|---|---|---|---|---|---|---|---|",
        *axis_rows,
        *[f"\nNot tuned: {s}" for s in skipped],
        REPORT_END,
    ]
    return "\n".join(lines) + "\n"


def splice_report(path: Path, block: str) -> None:
    """Replace the marked block of ``path`` (append it if unmarked; create the file)."""
    text = path.read_text() if path.is_file() else ""
    if REPORT_BEGIN in text and REPORT_END in text:
        before, rest = text.split(REPORT_BEGIN, 1)
        text = before + block + rest.split(REPORT_END, 1)[1].lstrip("\n")
    else:
        text += ("\n" if text else "") + block
    path.write_text(text)


# ---- command line --------------------------------------------------------------------------
def build_parser() -> Parser:
    p = Parser(
        "tune",
        "Search the per-axis gains of a scenario's computed-torque law (cross-entropy over "
        "log-gains), each candidate scored on the same plant variations (the first the "
        "nominal plant), and write a ct_controller parameter file (docs/tuning.md).",
        examples=(
            "tune paper/pd_digital_case1.yaml --output config/tuned/mine.yaml --seed 1",
            "tune pd_digital_case1 --output tuned.yaml --generations 5 --candidates 64 --quiet",
            "tune --report --output docs/tuning.md",
        ),
    )
    p.add_argument("scenario", nargs="?", help=SCENARIO_HELP + " (not with --report)")
    option(p, "--output", metavar="FILE",
           help="the tuned parameter file (with --report: the Markdown file, else stdout); "
           "required without --report")  # fmt: skip
    option(p, "--report", action="store_true",
           help="tune every config/paper/*.yaml into config/tuned/: paper vs tuned "
           "table")  # fmt: skip
    option(p, "--seed", type=int, default=0, range=">= 0", help="fixes the variations and search")
    option(p, "--candidates", type=int, default=512, range=">= 4", help="per generation")
    option(p, "--generations", type=int, default=20, range=">= 1", help="search generations")
    option(p, "--variations", type=int, default=8, range=">= 1",
           help="plants each candidate is scored on, the first nominal")  # fmt: skip
    option(p, "--law", choices=LAW_TYPES, metavar="LAW", range=", ".join(LAW_TYPES),
           default_text="the scenario's controller.type",
           help="law to tune (one with a batch form)")  # fmt: skip
    option(p, "--integration-step", type=float, default=0.01, metavar="S", unit="s",
           range="> 0, dividing T", help="plant RK4 step")  # fmt: skip
    option(p, "--elite-fraction", type=float, default=0.1, range="in (0, 1)",
           help="share of each generation the next one is drawn around")  # fmt: skip
    option(p, "--quantile", type=float, range="in (0, 1]", default_text="the mean",
           help="cost = this quantile over variations")  # fmt: skip
    option(p, "--error-bound", type=float, unit="m and rad", range="> 0",
           default_text="automatic",
           help="a run fails when its error leaves this bound")  # fmt: skip
    option(p, "--position-scale", type=float, default=0.01, unit="m", range="> 0",
           help="position error that scores 1")  # fmt: skip
    option(p, "--heading-scale", type=float, default=0.01, unit="rad", range="> 0",
           help="heading error that scores 1")  # fmt: skip
    for term in TERMS:
        option(p, f"--w-{term.replace('_', '-')}", type=float, default=DEFAULT_WEIGHTS[term],
               range=">= 0", help=f"weight of the cost term {term}")  # fmt: skip
    units = {"kp": "1/s^2", "kv": "1/s", "ki": "1/s^3"}
    for name, bounds in GAIN_BOUNDS.items():
        option(p, f"--{name}-range", type=float, nargs=2, default=bounds, metavar=("LO", "HI"),
               unit=units[name], range="0 < LO < HI", help=f"search bounds of {name}")  # fmt: skip
    v = VariationSpec()
    relative = "relative +- range (x (1 + u), u uniform)"
    for name, unit, what in (
        ("mass", "", relative),
        ("inertia_z", "", relative),
        ("cg_offset", "m", "+- range added (uniform)"),
        ("wheel_viscous_friction", "", relative),
    ):
        option(p, f"--{name.replace('_', '-')}-range", type=float, default=getattr(v, name),
               unit=unit, range=">= 0" if unit else "in [0, 1)",
               help=f"variations of {name}: {what}")  # fmt: skip
    option(p, "--disturbance", type=float, nargs=3, default=v.disturbance,
           metavar=("FX", "FY", "MZ"), unit="N, N, N m", range=">= 0",
           help="+- range of the constant disturbance added (uniform)")  # fmt: skip
    option(p, "--noise", type=float, nargs=4, default=v.noise,
           metavar=("POS", "HEAD", "VEL", "RATE"), unit="m, rad, m/s, rad/s", range=">= 0",
           help="standard deviations of the measurement noise")  # fmt: skip
    option(p, "--quiet", action="store_true", help="no progress bar")
    option(p, "--chunk-candidates", type=int, default=256, range=">= 0",
           help="candidates per chunk on the engine (0: one batch per generation, "
           "in this process)")  # fmt: skip
    add_engine_options(p)
    return p


def check_args(a) -> None:
    checks = [
        ("seed", a.seed >= 0, ">= 0"),
        ("chunk-candidates", a.chunk_candidates >= 0, ">= 0"),
        ("candidates", a.candidates >= 4, ">= 4"),
        ("generations", a.generations >= 1, ">= 1"),
        ("variations", a.variations >= 1, ">= 1"),
        ("elite-fraction", 0 < a.elite_fraction < 1, "in (0, 1)"),
        ("integration-step", a.integration_step > 0, "> 0"),
        ("quantile", a.quantile is None or 0 < a.quantile <= 1, "in (0, 1]"),
        ("error-bound", a.error_bound is None or a.error_bound > 0, "> 0"),
        ("position-scale", a.position_scale > 0, "> 0"),
        ("heading-scale", a.heading_scale > 0, "> 0"),
        ("cg-offset-range", 0 <= a.cg_offset_range < math.inf, ">= 0"),
        ("disturbance", all(0 <= x < math.inf for x in a.disturbance), ">= 0"),
        ("noise", all(0 <= x < math.inf for x in a.noise), ">= 0"),
    ]
    checks += [
        (f"w-{t}".replace("_", "-"), 0 <= getattr(a, f"w_{t}") < math.inf, ">= 0") for t in TERMS
    ]
    for name in ("mass", "inertia_z", "wheel_viscous_friction"):
        checks.append(
            (f"{name}-range".replace("_", "-"), 0 <= getattr(a, f"{name}_range") < 1, "in [0, 1)")
        )
    for name in GAIN_BOUNDS:
        lo, hi = getattr(a, f"{name}_range")
        checks.append((f"{name}-range", 0 < lo < hi < math.inf, "0 < LO < HI"))
    for name, ok, what in checks:
        if not ok:
            value = getattr(a, name.replace("-", "_"))
            raise ConfigError(f"--{name}: must be {what}, got {value!r}")


def search_key(scenario, kind) -> str:
    """What defines the search: the scenario without its name, notes and gains."""
    raw = {k: v for k, v in scenario.raw.items() if k not in ("name", "description", "notes")}
    raw["controller"] = {k: v for k, v in raw["controller"].items() if k not in GAIN_BOUNDS}
    return json.dumps([kind, raw], sort_keys=True, default=str)


def tune_scenario(source, output, args, label=None, searched=None, engine=None):
    """Tune one scenario file and write ``output``; (problem, result, own gains' cost).
    ``label`` names the scenario in the file's header (default: ``source`` as given);
    ``searched`` {search_key: result} reuses the search of a scenario that differs only in
    its gains (the search does not start from them); ``engine`` evaluates the generations."""
    scenario = load_scenario(source)
    variation_seed, search_seed = np.random.SeedSequence(args.seed).spawn(2)
    cost = CostSpec(
        {t: getattr(args, f"w_{t}") for t in TERMS},
        args.position_scale, args.heading_scale, args.quantile, args.error_bound,
    )  # fmt: skip
    variations = VariationSpec(
        args.variations, args.mass_range, args.inertia_z_range, args.cg_offset_range,
        args.wheel_viscous_friction_range, tuple(args.disturbance), tuple(args.noise),
    )  # fmt: skip
    kind = args.law or scenario.controller.get("type")
    rng = np.random.default_rng(variation_seed)
    problem = Problem(scenario, kind, cost, variations, rng, args.integration_step)
    problem.engine, problem.chunk_candidates = engine, args.chunk_candidates
    bounds = {k: getattr(args, f"{k}_range") for k in GAIN_BOUNDS}
    key = search_key(scenario, kind)
    result = (searched or {}).get(key) or cross_entropy_search(
        problem, bounds, args.candidates, args.generations, np.random.default_rng(search_seed),
        args.elite_fraction, None if args.quiet else progress_bar,
    )  # fmt: skip
    if searched is not None:
        searched[key] = result
    own = float(problem.evaluate(problem.scenario_gains()[None, :])[0][0])
    search = f"cross-entropy, {args.generations} generations x {args.candidates} candidates"
    write_tuned(output, problem, result, label or source, args.seed, search, own)
    return problem, result, own


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        check_args(args)
        if args.law is not None and args.law not in LAW_TYPES:
            raise ConfigError(
                f"--law: unknown {args.law!r} (expected one of: {', '.join(LAW_TYPES)})"
            )
        engine = engine_from_args(args) if args.chunk_candidates else None
        if args.report:
            if args.scenario:
                raise ConfigError("scenario: not with --report (it tunes config/paper/*.yaml)")
            with engine or contextlib.nullcontext():
                block = run_report(args, engine)
            if args.output:
                splice_report(Path(args.output), block)
            else:
                sys.stdout.write(block)
            return 0
        if not args.scenario or not args.output:
            raise ConfigError("usage: tune SCENARIO --output FILE.yaml [options] | tune --report")
        scenario = load_scenario(args.scenario)  # refuse a run too long before any work
        check_size(scenario.duration, scenario.integration_step)
        check_size(scenario.duration, args.integration_step, MAX_TUNE_STEPS)
        with engine or contextlib.nullcontext():
            problem, result, own = tune_scenario(args.scenario, args.output, args, engine=engine)
    except (ConfigError, OSError) as exc:
        print(f"tune: {exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print("tune: out of memory (fewer --candidates or --variations?)", file=sys.stderr)
        return 2
    print(
        f"tune: {problem.scenario.name}: cost {result.cost:.5g} (the scenario's gains: "
        f"{own:.5g}); wrote {args.output}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
