"""``tune``: search a law's gains (the paper's laws: per axis; backstepping_ct and adaptive_ct:
their tunable settings) for a scenario, robust over plant variations (docs/tuning.md).

    tune paper/pd_digital_case1.yaml --output runs/tuned/pd_digital_case1.yaml --seed 0
    tune --report --output docs/tuning.md --force  # every config/paper/*.yaml: paper vs tuned

Its options are a NodeSpec (``options_spec``): their help and their checks come from it.

The paper ends by asking for "a good method for calculating the best values for the controller
parameters"; this is one: a cross-entropy search over log-gains, each generation evaluated in
one batched closed-loop simulation of candidates x plant variations (batch_simulation).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import (
    NodeSpec,
    ParamSpec,
    boolean,
    choice,
    double,
    doubles,
    integer_param,
)
from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.laws.base import GAIN_TERMS
from wmr_controller.laws.batch_forms import batch_form
from wmr_controller.laws.registry import LAW_TYPES, make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import INTEGRATION_STEP
from wmr_controller.sim.batch import compiled_law
from wmr_controller.sim.closed_loop import check_size, simulate
from wmr_controller.sim.loop_effects import MAX_SEED
from wmr_controller.sim.sampling import steps_per_sample
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.tools.cli import (
    SCENARIO_HELP,
    Parser,
    check_new_output,
    checked_options,
    guarded,
    option,
    spec_options,
    warner,
)
from wmr_controller.tuning.cost import DEFAULT_WEIGHTS, ERROR_BOUND, TERMS, CostSpec
from wmr_controller.tuning.engine import KERNEL_PRELOAD, add_engine_options, engine_from_args
from wmr_controller.tuning.search import (  # noqa: F401 - re-exported for tests and bench
    MAX_TUNE_STEPS,
    TUNE_NOISE,
    TUNE_VARIATIONS,
    Problem,
    SearchResult,
    VariationSpec,
    cross_entropy_search,
    draw_variations,
    tune_vary,
    tuned_parameters,
)
from wmr_controller.tuning.search_space import GAIN_BOUNDS, SearchSpace, tunable_settings
from wmr_controller.tuning.variations import QUANTITIES


def progress_bar(gen, total, evaluations, best):
    done = round(20 * gen / total)
    cost = f"best cost {best:.5g}" if gen else "first generation running"
    sys.stderr.write(
        f"\rtune [{'#' * done}{'.' * (20 - done)}] generation {gen}/{total}  "
        f"evaluations {evaluations}  {cost} " + ("\n" if gen == total else "")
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
    write_replacing(Path(path), text)


def write_replacing(path: Path, text: str) -> None:
    """``text`` into ``path`` whole or not at all: a file beside it, then renamed over it (an
    interrupted or failed write leaves ``path`` as it was and nothing beside it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as stream:
            stream.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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
    paper, name, text = problem.scenario_gains(), problem.scenario.name, problem.space.text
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
        scenario = load_scenario(path, warner("tune"), args.strict)
        kind = args.law or scenario.controller.get("type")
        if batch_form(kind) is None:
            skipped.append(f"{path.name} ({kind}: no batch form)")
            continue
        if not args.quiet:
            print(f"tune: {path.name}: {step_text(args, scenario)}", file=sys.stderr)
        problem, result, own = tune_scenario(
            scenario, f"paper/{path.name}", CONFIG_DIR / "tuned" / path.name, args, searched,
            engine,
        )  # fmt: skip
        summary, rows = report_rows(problem, result.gains, own, result.cost)
        summaries.append(summary)
        axis_rows += rows
    lines = [
        REPORT_BEGIN,
        f"Generated by `tune --report --output docs/tuning.md --force{step_option(args)}` "
        f"(seed {args.seed}, {args.generations} generations x {args.candidates} candidates, "
        f"{args.variations} variations, {step_text(args)}; the tuned files are in "
        "config/tuned/).",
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
    write_replacing(path, text)


# ---- command line --------------------------------------------------------------------------
OWN_STEP = "the scenario's integration_step"
RELATIVE = "relative +- range (x (1 + u), u uniform)"
VARIED = {  # tune's +- ranges: (quantity, unit, what, upper limit)
    "mass": ("", RELATIVE, 1.0),
    "inertia_z": ("", RELATIVE, 1.0),
    "cg_offset": ("m", "+- range added (uniform)", None),
    "wheel_viscous_friction": ("", RELATIVE, 1.0),
}


def search_bounds_names() -> tuple[str, ...]:
    """The names of tune's --NAME-range options: the gain terms, then the tunable settings."""
    return (*GAIN_BOUNDS, *tunable_settings())


def _gain_order(values: dict) -> str | None:
    for name in search_bounds_names():
        lo, hi = values[f"{name}_range"]
        if not lo < hi:
            return f"--{name.replace('_', '-')}-range: expected LO < HI, got {[lo, hi]}"
    return None


def setting_range(spec) -> ParamSpec:
    """``--<setting>-range``: the search bounds of a tunable setting, by default its spec's
    ``search_range``, inside the setting's own range (and > 0: the search is over logs)."""
    limits = spec.limits()
    laws = ", ".join(k for k, cls in LAW_TYPES.items() if spec in cls.tunable_settings())
    low = {"minimum": limits["minimum"]} if limits.get("minimum", 0.0) > 0.0 else {"gt": 0.0}
    return doubles(
        f"{spec.name}_range", spec.search_range, f"Search bounds of {spec.name} ({laws}), LO < HI",
        spec.unit, 2, maximum=limits.get("maximum"), **low,
    )  # fmt: skip


def options_spec() -> NodeSpec:
    """tune's options as ParamSpecs: their --help text, defaults and checks."""
    params = [
        integer_param("seed", 0, "Fixes the variations and the search", "", 0, MAX_SEED),
        integer_param("candidates", 512, "Candidates per generation", "", 4),
        integer_param("generations", 20, "Search generations", "", 1),
        integer_param(
            "variations", 8, "Plants each candidate is scored on, the first nominal", "", 1
        ),  # fmt: skip
        choice(
            "law",
            None,
            tuple(LAW_TYPES),
            "Law to tune (one with a batch form)",
            default_text="the scenario's controller.type",
        ),  # fmt: skip
        INTEGRATION_STEP.unset(
            OWN_STEP,
            description="RK4 step of the plant, dividing T (a coarser one is faster, docs/"
            "tuning.md)",
        ),
        double(
            "elite_fraction",
            0.1,
            "Share of each generation the next one is drawn around",
            "",
            gt=0.0,
            lt=1.0,
        ),  # fmt: skip
        double(
            "quantile",
            None,
            "Cost = this quantile over variations",
            "",
            gt=0.0,
            maximum=1.0,
            default_text="the mean",
        ),  # fmt: skip
        ERROR_BOUND,
        double("position_scale", 0.01, "Position error that scores 1", "m", gt=0.0),
        double("heading_scale", 0.01, "Heading error that scores 1", "rad", gt=0.0),
        *(
            double(f"w_{t}", DEFAULT_WEIGHTS[t], f"Weight of the cost term {t}", "", 0.0)
            for t in TERMS
        ),  # fmt: skip
        *(
            doubles(
                f"{k}_range",
                GAIN_BOUNDS[k],
                f"Search bounds of {k} (gains.<axis>.{GAIN_TERMS[k][0]}), LO < HI",
                GAIN_TERMS[k][1],
                2,
                gt=0.0,
            )
            for k in GAIN_BOUNDS
        ),  # fmt: skip
        *(setting_range(spec) for spec in tunable_settings().values()),
        *(
            double(
                f"{n}_range", TUNE_VARIATIONS[n], f"Variations of {n}: {what}", unit, 0.0, lt=limit
            )
            for n, (unit, what, limit) in VARIED.items()
        ),  # fmt: skip
        doubles(
            "disturbance",
            [TUNE_VARIATIONS[f"disturbance_{a}"] for a in ("fx", "fy", "mz")],
            "+- range of the constant disturbance added (uniform)",
            "N, N, N m",
            3,
            0.0,
        ),
        doubles(
            "noise",
            list(TUNE_NOISE.values()),
            "Standard deviations of the measurement noise",
            "m, rad, m/s, rad/s",
            4,
            0.0,
        ),  # fmt: skip
        integer_param(
            "chunk_candidates",
            256,
            "Candidates per chunk on the engine (0: one batch per generation, in this process)",
            "",
            0,
        ),  # fmt: skip
        boolean("quiet", False, "No progress bar"),
        boolean("force", False, "Replace an existing --output"),
    ]
    return NodeSpec("tune", "tune's options", tuple(params), rules=(_gain_order,),
                    what="option of tune")  # fmt: skip


METAVARS = {
    "integration_step": "S", "law": "LAW", "disturbance": ("FX", "FY", "MZ"),
    "noise": ("POS", "HEAD", "VEL", "RATE"),
    **{f"{k}_range": ("LO", "HI") for k in search_bounds_names()},
}  # fmt: skip


def build_parser() -> Parser:
    p = Parser(
        "tune",
        "Search the per-axis gains of a scenario's computed-torque law (cross-entropy over "
        "log-gains), each candidate scored on the same plant variations (the first the "
        "nominal plant), and write a ct_controller parameter file (docs/tuning.md). The plant "
        "is integrated at the scenario's own integration_step unless --integration-step says "
        "otherwise; the step used is printed.",
        examples=(
            "tune paper/pd_digital_case1.yaml --output runs/tuned/mine.yaml --seed 1",
            "tune pd_digital_case1 --output runs/tuned.yaml --generations 5 --candidates 64 "
            "--quiet",
            "tune --report --output docs/tuning.md --force",
        ),
    )
    p.add_argument("scenario", nargs="?", help=SCENARIO_HELP + " (not with --report)")
    option(p, "--output", metavar="FILE",
           help="the tuned parameter file (with --report: the Markdown file, else stdout); "
           "required without --report")  # fmt: skip
    option(p, "--report", action="store_true",
           help="tune every config/paper/*.yaml into config/tuned/ (with --force): paper vs "
           "tuned table")  # fmt: skip
    spec_options(p, options_spec(), METAVARS)
    add_engine_options(p)
    return p


def step_option(args) -> str:
    return "" if args.integration_step is None else f" --integration-step {args.integration_step:g}"


def step_text(args, scenario=None) -> str:
    """The integration step tune uses, said as such: 'plant at h = 1 ms (the scenario's)'."""
    if args.integration_step is None:
        if scenario is None:
            return "each scenario's own integration step"
        return f"integration step {scenario.integration_step:g} s (the scenario's)"
    return f"integration step {args.integration_step:g} s (--integration-step)"


def variation_spec(args) -> VariationSpec:
    """tune's variations from its options, as distributions of tuning/variations.py."""
    ranges = {n: getattr(args, f"{n}_range") for n in VARIED}
    ranges.update(zip(("disturbance_fx", "disturbance_fy", "disturbance_mz"), args.disturbance,
                      strict=True))  # fmt: skip
    noise = dict(zip(TUNE_NOISE, args.noise, strict=True))
    assert set(ranges) | set(noise) <= set(QUANTITIES)
    return VariationSpec(args.variations, tune_vary(ranges, noise))


def search_key(scenario, kind) -> str:
    """What defines the search: the scenario without its name, notes and gains."""
    raw = {k: v for k, v in scenario.raw.items() if k not in ("name", "description", "notes")}
    raw["controller"] = {k: v for k, v in raw["controller"].items() if k != "gains"}
    return json.dumps([kind, raw], sort_keys=True, default=str)


def tune_scenario(scenario, label, output, args, searched=None, engine=None):
    """Tune one (loaded) scenario and write ``output``; (problem, result, own gains' cost).
    ``label`` names the scenario in the file's header; ``searched`` {search_key: result}
    reuses the search of a scenario that differs only in its gains (the search does not start
    from them); ``engine`` evaluates the generations."""
    variation_seed, search_seed = np.random.SeedSequence(args.seed).spawn(2)
    cost = CostSpec(
        {t: getattr(args, f"w_{t}") for t in TERMS},
        args.position_scale, args.heading_scale, args.quantile, args.error_bound,
    )  # fmt: skip
    variations = variation_spec(args)
    kind = args.law or scenario.controller.get("type")
    rng = np.random.default_rng(variation_seed)
    problem = Problem(scenario, kind, cost, variations, rng, args.integration_step)
    problem.engine, problem.chunk_candidates = engine, args.chunk_candidates
    bounds = {k: getattr(args, f"{k}_range") for k in search_bounds_names()}
    key = search_key(scenario, kind)
    result = (searched or {}).get(key) or cross_entropy_search(
        problem, bounds, args.candidates, args.generations, np.random.default_rng(search_seed),
        args.elite_fraction, None if args.quiet else progress_bar,
    )  # fmt: skip
    if searched is not None:
        searched[key] = result
    own = float(problem.evaluate(problem.scenario_gains()[None, :])[0][0])
    search = f"cross-entropy, {args.generations} generations x {args.candidates} candidates"
    write_tuned(output, problem, result, label, args.seed, search, own)
    return problem, result, own


@guarded("tune", "nothing written")
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    for name, value in checked_options(args, options_spec()).items():
        setattr(args, name, value)
    engine = engine_from_args(args) if args.chunk_candidates else None
    if args.report:
        if args.scenario:
            raise ConfigError("scenario: not with --report (it tunes config/paper/*.yaml)")
        for path in [Path(args.output)] if args.output else []:
            check_new_output(path, True)  # a marked block of it is replaced, the rest kept
        if any((CONFIG_DIR / "tuned").glob("*.yaml")) and not args.force:
            raise ConfigError(f"--report: {CONFIG_DIR / 'tuned'} holds tuned files "
                              "(--force replaces them)")  # fmt: skip
        if engine is not None and compiled_law(args.law or "pd_ct"):  # the paper's laws
            engine.preload = KERNEL_PRELOAD
        with engine or contextlib.nullcontext():
            block = run_report(args, engine)
        if args.output:
            splice_report(Path(args.output), block)
        else:
            sys.stdout.write(block)
        return 0
    if not args.scenario or not args.output:
        raise ConfigError("usage: tune SCENARIO --output FILE.yaml [options] | tune --report")
    check_new_output(Path(args.output), args.force)
    scenario = load_scenario(args.scenario, warner("tune"), args.strict)  # before any work
    kind = args.law or scenario.controller["type"]
    SearchSpace.of(kind)  # a law tune can search
    if engine is not None and compiled_law(kind):  # its workers load the kernel at once
        engine.preload = KERNEL_PRELOAD
    step = scenario.integration_step if args.integration_step is None else args.integration_step
    steps_per_sample(scenario.sample_period, step)
    check_size(scenario.duration, scenario.integration_step)
    check_size(scenario.duration, step, MAX_TUNE_STEPS)
    if not args.quiet:
        print(
            f"tune: {scenario.name}: {kind} at T = "
            f"{scenario.sample_period:g} s, {step_text(args, scenario)}",
            file=sys.stderr,
        )
    with engine or contextlib.nullcontext():
        problem, result, own = tune_scenario(scenario, args.scenario, args.output, args,
                                             engine=engine)  # fmt: skip
    print(
        f"tune: {problem.scenario.name}: cost {result.cost:.5g} (the scenario's gains: "
        f"{own:.5g}) at integration step {problem.integration_step:g} s; wrote {args.output}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
