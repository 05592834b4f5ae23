"""The paper's test trajectories: q_d given directly in time (theta a plain function of t)."""

from __future__ import annotations

import numpy as np

from wmr_controller.common.numbers import number, vector
from wmr_controller.reference.base import Trajectory


# ---- the paper's trajectories (theta a plain function of time) ------------------------------
class Sinusoid(Trajectory):
    """q = [c sin t, c cos t, c sin t]."""

    def __init__(self, c):
        self.c = number(c, "trajectory.c")

    def _evaluate(self, t):
        s, co = self.c * np.sin(t), self.c * np.cos(t)
        return np.stack([s, co, s], 1), np.stack([co, -s, co], 1), np.stack([-s, -co, -s], 1)


class Quadratic(Trajectory):
    """q = [c1 t^2, c1 t^2 + c2 t, c3 sin t]."""

    def __init__(self, c1, c2, c3):
        self.c1, self.c2, self.c3 = (
            number(c, f"trajectory.c{i}") for i, c in enumerate((c1, c2, c3), 1)
        )

    def _evaluate(self, t):
        c1, c2, c3 = self.c1, self.c2, self.c3
        q = np.stack([c1 * t * t, c1 * t * t + c2 * t, c3 * np.sin(t)], 1)
        dq = np.stack([2 * c1 * t, 2 * c1 * t + c2, c3 * np.cos(t)], 1)
        d2q = np.stack([np.full_like(t, 2 * c1), np.full_like(t, 2 * c1), -c3 * np.sin(t)], 1)
        return q, dq, d2q


class Linear(Trajectory):
    """q = [c1 t, c2 t, c3 sin t]."""

    def __init__(self, c1, c2, c3):
        self.c1, self.c2, self.c3 = (
            number(c, f"trajectory.c{i}") for i, c in enumerate((c1, c2, c3), 1)
        )

    def _evaluate(self, t):
        c1, c2, c3 = self.c1, self.c2, self.c3
        zero = np.zeros_like(t)
        q = np.stack([c1 * t, c2 * t, c3 * np.sin(t)], 1)
        dq = np.stack([np.full_like(t, c1), np.full_like(t, c2), c3 * np.cos(t)], 1)
        return q, dq, np.stack([zero, zero, -c3 * np.sin(t)], 1)


class Hold(Trajectory):
    """Rest at pose = [x_c, y_c, theta] (feasible for every d)."""

    def __init__(self, pose):
        self.pose = vector(pose, "trajectory.pose", 3)

    def _evaluate(self, t):
        zero = np.zeros((len(t), 3))
        return zero + self.pose, zero, zero.copy()
