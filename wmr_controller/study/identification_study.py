"""The figures of docs/controllers.md, "Know the robot": identification accuracy against noise
and recording length, adaptive_ct's estimate converging under the excitation reference, and
adaptive_ct against backstepping_ct under each plant variation.

    python -m wmr_controller.study.identification_study --output bench/results_identification.json \
        --figures docs/figures/controllers

Offline (sim/closed_loop.py), deterministic: the recordings are the excitation scenario
(config/identification/excitation.yaml) sampled as plant_sim publishes them; the noise is
seeded Gaussian noise of a fraction of the peak speed on v and of the peak yaw rate on omega.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from wmr_controller.model import identification as ident
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.sim.closed_loop import run_scenario, simulate
from wmr_controller.sim.loop_effects import wrap_law
from wmr_controller.sim.scenario import load_scenario

EXCITATION = "config/identification/excitation.yaml"
FIGURE = "figure_eight_backstepping_ct"
NOISE = (0.0, 0.005, 0.01, 0.02)
DURATIONS = (20.0, 30.0, 45.0, 60.0)
SEEDS = range(5)
STEPS = 20  # integration steps per 20 ms sample


def recorded(result, steps: int = STEPS) -> ident.Samples:
    """What plant_sim publishes at each sample: v, omega and the effort held up to it."""
    state, tau = result.state[::steps], result.tau_wheels[::steps]
    held = np.vstack([[0.0, 0.0], tau[:-1]])
    return ident.Samples(result.t[::steps], state[:, 3], state[:, 4], held[:, 0], held[:, 1])


def identification_accuracy() -> list[dict]:
    scenario = load_scenario(EXCITATION)
    plant = scenario.plant
    truth = ident.reduced_parameters(plant)
    samples = recorded(run_scenario(scenario, max(DURATIONS)))
    rows = []
    for duration in DURATIONS:
        part = samples.part(0, int(round(duration / 0.02)) + 1)
        for noise in NOISE:
            errors, covered = [], 0
            for seed in SEEDS if noise else [0]:
                data = part
                if noise:
                    data = part.with_noise(
                        noise * np.abs(part.v).max(), noise * np.abs(part.omega).max(), seed
                    )
                fit = ident.identify(data, plant.wheel_radius, 0.5 * plant.wheel_separation)
                errors.append(np.abs(fit.theta / truth - 1.0))
                covered += int(np.all(np.abs(fit.theta - truth) <= 2.0 * fit.standard_error))
            worst = np.max(errors, axis=0)
            rows.append(
                {
                    "duration_s": duration,
                    "noise_fraction_of_peak": noise,
                    "worst_relative_error": dict(
                        zip(ident.THETA_NAMES, map(float, worst), strict=True)
                    ),
                    "fits_within_2_standard_errors": f"{covered}/{len(errors)}",
                    "condition": float(fit.condition),
                }
            )  # fmt: skip
    return rows


VARIATIONS = {
    "mass +30 %": {"mass": 1.3},
    "yaw inertia -25 %": {"inertia_z": 0.75},
    "CG offset 0.15 m": {"cg_offset": 1.5},
    "viscous friction x2": {"wheel_viscous_friction": 2.0},
    "all four (issue 34)": {
        "mass": 1.3, "inertia_z": 0.75, "cg_offset": 1.5, "wheel_viscous_friction": 2.0,
    },
}  # fmt: skip


def rms(result, start: float) -> float:
    t, e = result.t[::STEPS], result.error[::STEPS]
    keep = t >= start
    return float(np.sqrt(np.mean(e[keep, 0] ** 2 + e[keep, 1] ** 2)))


def adaptive_against_fixed(duration: float = 90.0) -> list[dict]:
    figure = load_scenario(FIGURE)
    nominal = figure.plant
    rows = []
    for name, factors in VARIATIONS.items():
        plant = nominal.scaled(**factors)
        row = {"variation": name}
        for label, kind, model in (
            ("backstepping_ct, nominal model", "backstepping_ct", nominal),
            ("backstepping_ct, the plant's file", "backstepping_ct", plant),
            ("adaptive_ct, from the nominal model", "adaptive_ct", nominal),
        ):
            controller = dict(figure.controller, type=kind)
            sc = replace(figure, plant=plant, controller_robot=model, controller=controller)
            trajectory = sc.trajectory()
            result = simulate(
                DiffDriveModel(plant), sc.law(), trajectory, duration, sc.integration_step,
                sc.start_state(trajectory),
            )  # fmt: skip
            row[label] = {
                "rms_from_20_s_m": rms(result, 20.0),
                "rms_from_60_s_m": rms(result, 60.0),
            }
        rows.append(row)
    return rows


def estimate_convergence(duration: float = 60.0) -> list[dict]:
    """adaptive_ct from the nominal model under the excitation reference: |theta_hat / theta - 1|
    of each parameter every second, noise-free and with noise of 1 % of the reference's
    peak_speed on the odometry's velocities (1 mm, 1 mrad on the pose; seed 1)."""
    base = load_scenario(EXCITATION)
    truth = ident.reduced_parameters(base.plant)
    rows = []
    for noise in (0.0, 0.01):
        scenario = replace(base, controller=dict(base.controller, type="adaptive_ct"))
        if noise:
            sv = noise * base.trajectory_spec["peak_speed"]
            std = [1e-3, 1e-3, 1e-3, sv, sv, sv]
            scenario = replace(scenario, measurement_noise={"std": std, "seed": 1})
        law, step = scenario.law(), [0]
        errors = [np.abs(law.theta / truth - 1.0)]

        def after_output(saturated, original=law.after_output, law=law, errors=errors, step=step):
            original(saturated)
            step[0] += 1
            if step[0] % 50 == 0:  # every second of 20 ms samples
                errors.append(np.abs(law.theta / truth - 1.0))

        law.after_output = after_output
        trajectory = scenario.trajectory()
        simulate(
            DiffDriveModel(scenario.plant), wrap_law(law, scenario, duration), trajectory,
            duration, scenario.integration_step, scenario.start_state(trajectory),
        )  # fmt: skip
        errors = np.array(errors)
        rows.append(
            {
                "noise_fraction_of_peak": noise,
                "t_s": [float(k) for k in range(len(errors))],
                "relative_error": {
                    n: [float(e) for e in errors[:, i]] for i, n in enumerate(ident.THETA_NAMES)
                },
            }
        )
    return rows


def write_figures(folder: Path, payload: dict) -> list[Path]:
    """adaptive_estimate.png: the estimate's relative error against time (log scale)."""
    import matplotlib  # noqa: PLC0415 - only when plotting

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    folder.mkdir(parents=True, exist_ok=True)
    rows = payload["estimate_convergence_excitation"]
    fig, axes = plt.subplots(1, len(rows), sharey=True, figsize=(9, 3.4))
    for ax, row in zip(axes, rows, strict=True):
        for name, values in row["relative_error"].items():
            ax.semilogy(row["t_s"], np.maximum(values, 1e-7), lw=1.0, label=name)
        noise = row["noise_fraction_of_peak"]
        ax.set_title(f"velocity noise {noise * 100:g} % of peak_speed", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("|theta_hat / theta - 1|")
    axes[0].legend(fontsize=7, loc="upper right")
    fig.suptitle("adaptive_ct from the nominal model, altered Bearcat III, excitation reference")
    fig.tight_layout()
    path = folder / "adaptive_estimate.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return [path]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="identification_study", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--output", type=Path, help="also write the JSON here")
    parser.add_argument("--figures", type=Path, metavar="DIR", help="write the plots here")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    payload = {
        "command": "python -m wmr_controller.study.identification_study",
        "identification": identification_accuracy(),
        "estimate_convergence_excitation": estimate_convergence(),
        "adaptive_vs_fixed_figure_eight": adaptive_against_fixed(),
    }
    payload["wall_time_s"] = time.perf_counter() - start
    text = json.dumps(payload, indent=1)
    print(text)
    if args.output:
        args.output.write_text(text + "\n")
    if args.figures:
        for path in write_figures(args.figures, payload):
            print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
