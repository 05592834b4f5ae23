"""A sweep's statistics: the per-variation metrics of a scenario reduced to its report (failure
rate with its Wilson bound, quantiles, the worst cases), and each worst case written back as a
scenario mapping that ``experiment`` reproduces exactly. No I/O.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from wmr_controller.common.constants import AXES
from wmr_controller.laws.parameters import section_of_law
from wmr_controller.tuning.sweep_file import RANK_METRICS, SweepSpec
from wmr_controller.tuning.sweep_run import SweepCase
from wmr_controller.tuning.variations import (
    DISTURBANCE,
    INITIAL,
    ROBOT_FIELDS,
    draw,
    noise_std,
    nominal_draws,
    varied_plant,
)

QUANTILES = (0.5, 0.9, 0.99, 0.999)
Z_95 = 1.6448536269514722  # one-sided 95 % normal quantile


def wilson_upper(failures: int, n: int, z: float = Z_95) -> float:
    """One-sided upper confidence bound of a failure rate (Wilson score interval)."""
    p = failures / n
    centre = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return min(1.0, (centre + half) / (1 + z * z / n))


def _stats(values) -> dict | None:
    if len(values) == 0:
        return None
    qs = np.quantile(values, QUANTILES)
    out = {f"q{q:g}": float(v) for q, v in zip(QUANTILES, qs, strict=True)}
    out.update(mean=float(np.mean(values)), max=float(np.max(values)))
    return out


def concat(chunks: list) -> dict:
    return {k: np.concatenate([c[k] for c in chunks]) for k in chunks[0]}


def axis_metrics(m: dict, j: int) -> dict:
    """experiment's metrics layout {axis: {max_abs, rms, ise, min, max}} of variation j."""
    return {
        a: {k: float(m[f"{k}_{a}"][j]) for k in ("max_abs", "rms", "ise", "min", "max")}
        for a in AXES
    }


def worst_order(m: dict, rank_by: str) -> np.ndarray:
    """Variation indices, worst first: failed ones by failure time, then by ``rank_by``."""
    failed = np.isfinite(m["failed_at"])
    key = np.where(failed, -np.inf, -m[rank_by])
    when = np.where(failed, m["failed_at"], np.inf)
    return np.lexsort((np.arange(len(key)), key, when))


def drawn_values(case: SweepCase, spec: SweepSpec, i: int) -> dict:
    """The quantities of variation i, as values (not offsets): for the report."""
    u = draw(spec.seed, spec.vary, i, i + 1)
    plant = varied_plant(case.scenario.plant, u, 0)
    out = {}
    for name in spec.vary:
        if name in ROBOT_FIELDS:
            out[name] = getattr(plant, name)
        elif name in INITIAL:
            out[name] = float(case.start[INITIAL.index(name)] + u[name][0])
        elif name in DISTURBANCE:
            out[name] = float(case.scenario.disturbance[DISTURBANCE.index(name)] + u[name][0])
        else:
            out[name] = float(u[name][0])
    return out


def summarize(case: SweepCase, spec: SweepSpec, m: dict, nominal: dict) -> dict:
    """The report of one scenario from its per-variation metrics (concat of the chunks)."""
    n = len(m["failed_at"])
    failed = np.isfinite(m["failed_at"])
    k = int(failed.sum())
    ok = ~failed
    stats = {
        name: _stats(m[name][ok])
        for name in (*RANK_METRICS, "effort", "saturated_fraction")
    }  # fmt: skip
    worst = []
    for rank, j in enumerate(worst_order(m, spec.rank_by)[: spec.worst_cases], start=1):
        j = int(j)
        worst.append(
            {
                "rank": rank,
                "variation": j,
                "failed_at": None if not failed[j] else float(m["failed_at"][j]),
                spec.rank_by: float(m[spec.rank_by][j]),
                "max_position": float(m["max_position"][j]),
                "metrics": axis_metrics(m, j),
                "values": drawn_values(case, spec, j),
            }
        )
    return {
        "name": case.name,
        "source": case.source,
        "law": case.controller["type"],
        "sample_period": case.period,
        "integration_step": case.step,
        "error_bound": case.error_bound,
        "variations": n,
        "failures": k,
        "failure_rate": k / n,
        "failure_rate_upper_95": wilson_upper(k, n),
        "first_failure_at": None if not k else float(np.min(m["failed_at"][failed])),
        "nominal": {
            "failed_at": None
            if not np.isfinite(nominal["failed_at"][0])
            else float(nominal["failed_at"][0]),
            "max_position": float(nominal["max_position"][0]),
            "metrics": axis_metrics(nominal, 0),
        },
        "quantiles_over": "the variations that did not fail",
        "stats": stats,
        "worst": worst,
    }


def suite_summary(reports: list) -> dict:
    n = sum(r["variations"] for r in reports)
    k = sum(r["failures"] for r in reports)
    return {
        "scenarios": len(reports),
        "variations": n,
        "failures": k,
        "failure_rate": k / n,
        "failure_rate_upper_95": wilson_upper(k, n),
    }


# ---- worst cases as scenario files ---------------------------------------------------------
def _floats(values):
    return [float(v) for v in values]


def worst_case_scenario(case: SweepCase, spec: SweepSpec, i: int | None, rank: int) -> dict:
    """A scenario mapping that makes ``experiment`` run variation i of the case exactly
    (i None: the nominal run of the sweep, u = 0)."""
    u = nominal_draws(1) if i is None else draw(spec.seed, spec.vary, i, i + 1)
    sc = case.scenario
    plant = varied_plant(sc.plant, u, 0)
    start = case.start + np.array([u[k][0] for k in INITIAL])
    controller = section_of_law(case.controller)
    controller["robot"] = {
        k: float(v) for k, v in dataclasses.asdict(case.controller_robot).items()
    }
    what = f"worst case {rank} of {case.name}: variation {i} of seed {spec.seed}"
    data = {
        "name": f"{case.name}_nominal" if i is None else f"{case.name}_worst{rank}_v{i}",
        "description": f"sweep {f'nominal run of {case.name}' if i is None else what}",
        "robot": {k: float(v) for k, v in dataclasses.asdict(plant).items()},
        "controller": controller,
        "trajectory": sc.trajectory_spec,
        "reference_cg_offset": float(case.reference_cg_offset),
        "duration": float(sc.duration),
        "integration_step": float(case.step),
        "initial_state": dict(zip(("x", "y", "theta", "v", "omega"), _floats(start), strict=True)),
        "disturbance": _floats(
            np.asarray(sc.disturbance) + np.array([u[k][0] for k in DISTURBANCE])
        ),
        "metrics_from": float(sc.metrics_from),
    }
    std = noise_std(u, 0)
    if any(std):
        data["measurement_noise"] = {"std": std, "seed": int(u["noise_seed"][0])}
    latency, jitter = float(u["latency"][0]), float(u["sample_jitter"][0])
    if latency or jitter:
        seed = int(u["delay_seed"][0])
        data["actuation_delay"] = {"latency": latency, "jitter": jitter, "seed": seed}
    return data
