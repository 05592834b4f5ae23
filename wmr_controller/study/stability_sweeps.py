"""The sampled PD loop's stability limits measured on the nonlinear simulator.

The closed forms are in ``sampled_stability``; here the same limits are found by running the
real plant (``simulation.simulate``, RK4 on the reduced dynamics) under the real digital law
(``laws.PdDigitalComputedTorque``), from a small initial error about a pose held at rest:

* heading axis: CG on the axle (cg_offset = 0), where the projection decouples the heading,
  an initial heading error only;
* full robot: the Bearcat III as configured (CG ahead of the axle), errors in x and theta.

The growth rate per sample rho is identified from the run: the sampled velocity errors are
fitted with a linear recurrence of the loop's order (2, or 3 with a delay); its largest |root|
is the closed-loop matrix's spectral radius when the loop is linear. A boundary is the gain
where rho crosses 1, found by bisection.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from wmr_controller.laws.base import ControlOutput, Gains
from wmr_controller.laws.paper import PdDigitalComputedTorque
from wmr_controller.model.dynamics import DiffDriveModel, RobotParameters
from wmr_controller.model.integrator import RobotState
from wmr_controller.reference.paper import Hold
from wmr_controller.sim.closed_loop import simulate

SUBSTEPS = 5  # integration steps per sample period (the held torque makes RK4 near exact)
INITIAL_ERROR = 0.001  # m and rad


class OneSampleDelay:
    """A law whose command computed at t_k is applied only over [t_{k+1}, t_{k+2}).

    Wraps any law of ``laws``; before the first command arrives the wheels get zero torque.
    """

    def __init__(self, law):
        self.law = law
        self.sample_period = law.sample_period
        self._pending = None

    def reset(self) -> None:
        self.law.reset()
        self._pending = None

    def compute(self, q, dq, q_d, dq_d, d2q_d, dt=0.0) -> ControlOutput:
        out = self.law.compute(q, dq, q_d, dq_d, d2q_d, dt)
        idle = ControlOutput((0.0, 0.0), (0.0, 0.0, 0.0), out.error, out.error_rate, False)
        held = self._pending or idle
        self._pending = out
        return held


def growth_rate(result, order: int) -> float:
    """rho per sample: the largest |root| of the order-``order`` linear recurrence fitted by
    least squares to the sampled signed velocity-error sum, up to the first saturation.

    A linear loop's sampled outputs obey s_{k+p} = sum_i c_i s_{k+i} with the roots of
    z^p - sum_i c_i z^i its eigenvalues, so the fit recovers them from the run alone.
    inf if the torque saturates before 8 p samples (only a growing error gets there).
    """
    ratio = round(result.control_period / result.integration_step)
    saturated = np.flatnonzero(result.saturated[::ratio])
    end = saturated[0] if saturated.size else len(result.t[::ratio])
    if end < 8 * order:
        return math.inf
    s = (result.dq_d - result.dq)[::ratio][:end].sum(axis=1)
    s = s / np.max(np.abs(s))
    rows = np.stack([s[i : len(s) - order + i] for i in range(order)], axis=1)
    coeffs, *_ = np.linalg.lstsq(rows, s[order:], rcond=None)
    roots = np.roots(np.concatenate([[1.0], -coeffs[::-1]]))
    return float(np.max(np.abs(roots)))


def measured_growth(
    robot: RobotParameters,
    kp: float,
    kv: float,
    period: float,
    delay: bool = False,
    axes: str = "heading",
    samples: int = 300,
) -> float:
    """rho of the digital PD loop on the simulator (``axes`` 'heading' or 'full')."""
    if axes == "heading":
        robot = dataclasses.replace(robot, cg_offset=0.0)
        start = RobotState(theta=-INITIAL_ERROR)
    elif axes == "full":
        start = RobotState(x=-INITIAL_ERROR, theta=-INITIAL_ERROR)
    else:
        raise ValueError(f"axes: expected 'heading' or 'full', got {axes!r}")
    model = DiffDriveModel(robot)
    law = PdDigitalComputedTorque(model, Gains.create(kp=kp, kv=kv), period)
    if delay:
        law = OneSampleDelay(law)
    result = simulate(model, law, Hold((0.0, 0.0, 0.0)), samples * period, period / SUBSTEPS, start)
    return growth_rate(result, 3 if delay else 2)


def boundary(rate, low: float, high: float, tolerance: float = 1e-4) -> float:
    """The gain in (low, high) where rate(gain) crosses 1 (Brent's method), stable below.

    nan unless rate(low) < 1 < rate(high); ``tolerance`` is relative to ``high``.
    """
    from scipy.optimize import brentq  # noqa: PLC0415

    def excess(gain):
        return min(rate(gain), 10.0) - 1.0  # a run that saturates at once counts as 10

    if not (excess(low) < 0.0 < excess(high)):
        return math.nan
    return float(brentq(excess, low, high, xtol=tolerance * high))
