"""The tuning cost of a batched run (docs/tuning.md)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wmr_controller.common.params import double
from wmr_controller.sim.batch import BatchRun
from wmr_controller.sim.sampling import step_times

# ---- the tuning cost of a run (docs/tuning.md) -------------------------------------------
TERMS = ("ise_position", "ise_heading", "max_error", "effort", "saturation", "failure")


DEFAULT_WEIGHTS = {
    "ise_position": 1.0,
    "ise_heading": 1.0,
    "max_error": 0.1,
    "effort": 1.0,
    "saturation": 1.0,
    "failure": 1e6,
}


# tune's --error-bound and a sweep file's error_bound: when a run fails
ERROR_BOUND = double(
    "error_bound", None, "A run fails when its error leaves this bound", "m and rad", gt=0.0,
    default_text="automatic (automatic_bound)",
)  # fmt: skip


@dataclass(frozen=True)
class CostSpec:
    weights: dict = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))
    position_scale: float = 0.01  # m: an error this size scores 1 in the error terms
    heading_scale: float = 0.01  # rad
    quantile: float | None = None  # over variations; None: the mean
    error_bound: float | None = None  # m and rad; None: automatic (tune.Problem)


def cost_terms(run: BatchRun, cost: CostSpec, max_wheel_torque: float) -> dict:
    """Per robot, the dimensionless terms of the cost; a failed robot scores only ``failure``
    = 1 + the fraction of the run left when it failed (in [1, 2])."""
    span, ps, hs = run.span, cost.position_scale, cost.heading_scale
    failed = np.isfinite(run.failed_at)
    terms = {
        "ise_position": (run.ise[:, 0] + run.ise[:, 1]) / (span * ps * ps),
        "ise_heading": run.ise[:, 2] / (span * hs * hs),
        "max_error": run.max_position / ps + run.max_abs[:, 2] / hs,
        "effort": run.effort / (2.0 * span * max_wheel_torque**2),
        "saturation": run.saturated_fraction,
    }
    terms = {k: np.where(failed, 0.0, v) for k, v in terms.items()}
    terms["failure"] = np.where(failed, 2.0 - np.nan_to_num(run.failed_at) / run.t[-1], 0.0)
    return terms


def total_cost(terms: dict, weights: dict) -> np.ndarray:
    """J = sum of weight x term."""
    return sum(weights[k] * terms[k] for k in TERMS)


def automatic_bound(trajectory, start, duration: float, period: float) -> float:
    """The failure bound when none is given (tune and sweep): max(0.1, 2 x the largest error
    of a robot that stays at its start (x, y, theta, ...)), position [m] and heading [rad]
    alike, over the run's sample instants."""
    n = round(duration / period)
    q, _, _ = trajectory.evaluate(step_times(n + 1, period))
    still = max(
        np.max(np.hypot(q[:, 0] - start[0], q[:, 1] - start[1])),
        np.max(np.abs(np.angle(np.exp(1j * (q[:, 2] - start[2]))))),
    )
    return max(0.1, 2.0 * float(still))
