"""Reproduce every experiment of the paper's Sec. 3 offline: docs/reproduction.md + figures.

    python -m wmr_controller.study.reproduction               # the document and the PNGs
    python -m wmr_controller.study.reproduction --no-figures  # the document only (the test's)
    python -m wmr_controller.study.reproduction --check       # exit 1 if the document is stale

Every experiment is a scenario file of config/paper/ run by ``sim.closed_loop.run_scenario``; the
explanations (``reproduction_explain``) are measured with further runs, never asserted. The
output is deterministic: no timestamps, numbers to 3 significant digits.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from wmr_controller.common.paths import SOURCE_ROOT
from wmr_controller.study import reproduction_explain as explain
from wmr_controller.study.reproduction_figures import Figures, c_sweep_figure, experiment_figure
from wmr_controller.study.reproduction_format import g3, max_abs, span, table
from wmr_controller.study.reproduction_runs import GROUPS, Runs

ROOT = SOURCE_ROOT
DOC = ROOT / "docs" / "reproduction.md"
FIGURES = ROOT / "docs" / "figures" / "reproduction"
SWEEP_C = (0.01, 0.1, 1.0)
RUN_LENGTHS = (2.5, 5.0, 10.0)
GROWING = (
    "pd_ct_same_kp0_kv0",
    "pid_ct_case2_quadratic",
    "pid_ct_case3_linear",
    "pd_digital_case4",
)


def gains_text(controller: dict) -> str:
    def num(v):  # one number when every axis has it
        if isinstance(v, list) and len(set(v)) > 1:
            return f"({', '.join(g3(x) for x in v)})"
        return g3(v[0] if isinstance(v, list) else v)

    parts = [f"{k} = {num(controller[k])}" for k in ("kp", "kv", "ki") if k in controller]
    if controller.get("type") == "pd_digital":
        parts.append(f"T = {g3(controller.get('sample_period', 0.02) * 1e3)} ms")
    return ", ".join(parts)


def experiments_section(runs: Runs, figures: Figures) -> str:
    out = [
        "## The experiments",
        "",
        "Our columns: min..max of e = q_d - q over the whole run, then max |e| per axis; "
        "`sat.` is the share of the time a wheel torque was at its 60 N m limit. The "
        "paper's ranges are read off its text (its figures are not in the source).",
        "",
    ]
    for title, stems in GROUPS:
        rows = []
        for stem in stems:
            s, r = runs.scenario(stem), runs.run(stem)
            link = figures.add(stem, experiment_figure, r, f"{stem}: {s.description}")
            e = r.error
            rows.append(
                [
                    f"`{stem}`",
                    gains_text(s.controller),
                    s.raw.get("notes", ""),
                    *(span(e[:, i]) for i in range(3)),
                    " / ".join(g3(max_abs(e[:, i])) for i in range(3)),
                    f"{100 * r.saturated.mean():.0f} %",
                    f"[plot]({link})",
                ]
            )
        header = [
            "scenario",
            "gains",
            "paper reports",
            "e_x",
            "e_y",
            "e_theta",
            "max abs e (x / y / theta)",
            "sat.",
            "plot",
        ]
        out += [f"### {title}", "", table(header, rows), ""]
    return "\n".join(out)


def constants_section(runs: Runs) -> str:
    rows = []
    for _, stems in GROUPS:
        for stem in stems:
            s = runs.scenario(stem)
            spec = {k: v for k, v in s.trajectory_spec.items() if k != "type"}
            state = s.initial_state
            rows.append(
                [
                    f"`{stem}`",
                    s.trajectory_spec["type"],
                    ", ".join(f"{k} = {g3(v)}" for k, v in spec.items()),
                    f"{g3(s.duration)} s",
                    f"rest at ({g3(state.x)}, {g3(state.y)}, {g3(state.theta)})",
                ]
            )
    plant = runs.scenario(GROUPS[0][1][0]).plant
    return "\n".join(
        [
            "## Constants the paper leaves open",
            "",
            "The Bearcat III parameters are the project's estimates (`config/bearcat_iii.yaml`: "
            f"m = {g3(plant.mass)} kg, I_z = {g3(plant.inertia_z)} kg m^2, r = "
            f"{g3(plant.wheel_radius)} m, 2b = {g3(plant.wheel_separation)} m, CG "
            f"{g3(plant.cg_offset)} m ahead of the axle, wheel torque limit "
            f"{g3(plant.max_wheel_torque)} N m); the controller uses the same model (no mismatch). "
            "Chosen here, stated in each scenario file: every run is 10 s from rest on q_d(0), "
            "integration step 1 ms (the CT laws are evaluated at every step). The amplitude c is "
            "chosen from the size of the reported errors: in the linear regime max |e_y| is "
            "about 2c whatever the gains (next section), so the metre-sized errors of the "
            "same-gain PD and PID sets need c ~ 1 and the 0.04 of the per-axis set c ~ 0.01 (the "
            "value Sec. 3.3 states). Errors of 6.2 or 17 m in a 10 s run cannot come from a "
            "lateral error of about 2c with small c: they need c of order 1, or a drift (zero "
            "gains), or a loss of stability.",
            "",
            table(["scenario", "trajectory", "constants", "run", "initial state"], rows),
            "",
        ]
    )


def sensitivity_section(runs: Runs, figures: Figures) -> str:
    sinusoids = [stem for _, stems in GROUPS[:3] for stem in stems]
    rows, ratios = [], {}
    for stem in sinusoids:
        cells, ratio = [], []
        for c in SWEEP_C:
            e = runs.run(stem, c=c).error
            cells.append(" / ".join(g3(max_abs(e[:, i])) for i in range(3)))
            ratio.append(max_abs(e[:, 1]) / c)
        ratios[stem] = ratio
        rows.append([f"`{stem}`", *cells, " / ".join(g3(v) for v in ratio)])
    link = figures.add("sweep_c", c_sweep_figure, list(SWEEP_C), ratios)
    head = [
        "scenario",
        *(f"c = {g3(c)}: max abs e x / y / theta" for c in SWEEP_C),
        "max abs e_y / c",
    ]
    start_rows = []
    for stem in GROUPS[0][1]:
        rest, moving = runs.run(stem).error, runs.run(stem, start="reference").error
        start_rows.append(
            [
                f"`{stem}`",
                *(" / ".join(g3(max_abs(e[:, i])) for i in range(3)) for e in (rest, moving)),
            ]
        )
    length_rows = []
    for stem in GROWING:
        r = runs.run(stem)
        length_rows.append(
            [
                f"`{stem}`",
                *(
                    " / ".join(g3(max_abs(r.error[r.t <= t + 1e-9, i])) for i in range(3))
                    for t in RUN_LENGTHS
                ),
            ]
        )
    return "\n".join(
        [
            "## How the results depend on the unstated constants",
            "",
            "**Amplitude c** (the sinusoid cases, each at three amplitudes, started at rest on "
            f"q_d(0); [plot]({link})). For c <= 0.1 the lateral error is proportional to c and "
            "nearly the same for every gain set: it is set by the reference, not by the "
            "controller (next section). At c = 1 the heading swings by +-1 rad, the wheel torques "
            "saturate and the gains matter.",
            "",
            table(head, rows),
            "",
            "**Initial state** (c = 1): at rest on q_d(0) against on q_d(0) with the reference's "
            "velocity. Pure feed-forward (kp = kv = 0) keeps any initial velocity error "
            "forever, so its errors grow with the run and depend on the start; with feedback "
            "the start matters little.",
            "",
            table(
                ["scenario", "at rest: max abs e x / y / theta", "with the reference velocity"],
                start_rows,
            ),
            "",
            "**Run length** for the cases whose error keeps growing (max abs e over [0, t], same "
            "runs):",
            "",
            table(["scenario", *(f"t = {g3(t)} s" for t in RUN_LENGTHS)], length_rows),
            "",
        ]
    )


def summary_section(runs: Runs) -> str:
    case1, small = runs.run("pd_digital_case1"), runs.run("pd_digital_case1_c0001")
    case4 = runs.run("pd_digital_case4")
    at5 = max_abs(case4.error[case4.t <= 5.0 + 1e-9, 1])
    return "\n".join(
        [
            "## Summary",
            "",
            "* **Reproduced: y is the axis that does not follow.** At small amplitude its "
            "error is fixed by the reference and no gain set removes it, and the digital runs "
            "have the paper's sizes. Case I gives e_y "
            f"{span(case1.error[:, 1])} (paper 0.000 to -0.025); c = 0.001 gives e_y "
            f"{span(small.error[:, 1])}, ten times smaller, the actual y staying put; Case IV's "
            f"e_y grows to {g3(at5)} at 5 s and {g3(max_abs(case4.error[:, 1]))} at 10 s "
            "(paper: to 0.13). Tested cause: the references demand a sideways motion that the "
            "nonholonomic robot cannot make. With the CG on the axle, e_y is exactly the "
            "integral of that demand, whatever the gains.",
            "* **Explained: the digital stability limit.** kp = 100 (kv = 1) and kv = 100 "
            "(kp = 2) at T = 20 ms lie exactly on the boundary kp T / 2 < kv < 2 / T of the "
            "sampled loop without delay, and kp = 50 lies inside. That matches the paper's "
            "report; a one-sample delay (kp < 33) does not.",
            "* **Not reproduced:** the metre-sized numbers of the c ~ 1 runs (our wheels "
            "saturate; the paper's parameters and c are unknown), and kp = 100 blowing up (ours "
            'is neutral). The per-axis gains being "best" is an amplitude effect: at equal c '
            "they are no better.",
            "",
        ]
    )


ROS_SECTION = """## The digital cases through the ROS nodes

The PD digital experiments also run through the three nodes in lockstep (`plant_sim` publishes
/clock and /odom at t_k, `ct_controller` answers, the command is held over [t_k, t_k + T)),
recorded to an MCAP bag by `recorder`: for example
`scripts/run_closed_loop.sh --scenario config/paper/pd_digital_case4.yaml`. The bag report's
numbers equal the offline simulator's at the sample instants to 1e-9
(`test/system/test_run_closed_loop.py` checks Cases I and IV through three processes and the bag;
`test/nodes/test_nodes_lockstep.py` checks the trajectory sample for sample to 1e-9 m).
"""


def build_document(figures_dir: Path | None = None) -> tuple[str, list[Path]]:
    """The Markdown text and the PNGs written (none without ``figures_dir``)."""
    figures = Figures(figures_dir)
    runs = Runs()
    parts = [
        "# Reproducing the paper's simulations (Sec. 3)",
        "",
        "Generated by `python -m wmr_controller.study.reproduction` (do not edit by hand; "
        "`test/study/test_reproduction.py` fails when this file is stale). The paper is Alhaj Ali "
        "and Hall, *Designing and simulation a motion controller for a wheeled mobile robot "
        "autonomous navigation*; its Sec. 3 runs PD and PID computed torque (eqs. 5, 6) and the "
        "sampled PD (eq. 7) on the Bearcat III. Each experiment below is a scenario of "
        "`config/paper/`, runnable alone with `experiment paper/<name>.yaml`.",
        "",
        summary_section(runs),
        experiments_section(runs, figures),
        constants_section(runs),
        sensitivity_section(runs, figures),
        explain.lateral_section(runs, figures),
        explain.stability_section(runs, figures),
        explain.differences_section(runs),
        ROS_SECTION,
    ]
    return "\n".join(parts).rstrip() + "\n", figures.written


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="reproduction", description=__doc__.splitlines()[0])
    parser.add_argument("--doc", type=Path, default=DOC, help=f"output (default {DOC})")
    parser.add_argument("--figures", type=Path, default=FIGURES, help="PNG folder")
    parser.add_argument("--no-figures", action="store_true", help="write the document only")
    parser.add_argument(
        "--check",
        action="store_true",
        help="write nothing; exit 1 if --doc differs from what the code makes",
    )
    args = parser.parse_args(argv)
    figures_dir = None if (args.no_figures or args.check) else args.figures
    text, written = build_document(figures_dir)
    if args.check:
        same = args.doc.is_file() and args.doc.read_text() == text
        print(f"{args.doc}: {'up to date' if same else 'STALE'}")
        return 0 if same else 1
    args.doc.parent.mkdir(parents=True, exist_ok=True)
    args.doc.write_text(text)
    print(f"wrote {args.doc}" + "".join(f"\nwrote {p}" for p in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
