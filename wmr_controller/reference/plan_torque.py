"""Wheel torques a planned reference demands (the model's inverse dynamics)."""

from __future__ import annotations

import numpy as np

from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.reference.plan_segments import PlannedTrajectory
from wmr_controller.reference.plan_timing import Limits


def straight_torque_bound(model: DiffDriveModel, limits: Limits) -> float:
    """Largest |wheel torque| of any motion along a line within the limits: the inverse
    dynamics with omega = alpha = 0 is linear in (v, dv), so its largest value on the box
    |v| <= max_speed, |dv| <= max_acceleration is at a corner."""
    v = np.array([1.0, 1.0, -1.0, -1.0]) * limits.max_speed
    a = np.array([1.0, -1.0, 1.0, -1.0]) * limits.max_acceleration
    tl, tr = model.inverse_reduced_dynamics(v, np.zeros(4), a, np.zeros(4))
    return float(max(np.abs(tl).max(), np.abs(tr).max()))


def wheel_torque_peak(
    trajectory: PlannedTrajectory, model: DiffDriveModel, t=None, curved_only=False
) -> float:
    """Largest |wheel torque| the reference demands (inverse dynamics, model's friction);
    curved_only: sampled only where drives curve (see straight_torque_bound). Sampled three
    times per cell of each time law (the torque is smooth within one: < 1 cm of path)."""
    t = trajectory.sample_times(curved_only, per_knot=1) if t is None else t
    m = trajectory.motion(t, positions=False)
    tl, tr = model.inverse_reduced_dynamics(m.speed, m.omega, m.dspeed, m.alpha)
    return float(max(np.abs(tl).max(), np.abs(tr).max()))
