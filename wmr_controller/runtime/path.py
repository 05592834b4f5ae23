"""What ``path_publisher`` does, without ROS: the reference being published and its windows.

The reference is a Trajectory with a time origin (robot time, ns). A window holds the
reference on a fixed grid (``spacing`` apart, counted from the origin) from the last grid
instant at or before now to ``horizon`` ahead, so every window is a sample of the same
trajectory on the same grid: a controller sampling on the grid gets the knots, bit for bit,
whichever window it holds. A planner's path (/plan) replaces the reference from the grid
instant at or before its arrival (runtime/path_plans.py).
"""

from __future__ import annotations

import numpy as np

from wmr_controller.common.constants import NS


def window_grid_ns(origin_ns: int, now_ns: int, spacing_ns: int, horizon_ns: int) -> np.ndarray:
    """Grid instants from the last one at or before now_ns to now_ns + horizon_ns."""
    k0 = max(0, (now_ns - origin_ns) // spacing_ns)
    count = horizon_ns // spacing_ns + 2
    return origin_ns + (k0 + np.arange(count, dtype=np.int64)) * spacing_ns


class ReferencePublisher:
    """The current reference and its time origin; windows of it on the grid."""

    def __init__(self, trajectory, origin_ns: int, spacing_ns: int, horizon_ns: int):
        self.trajectory, self.origin_ns = trajectory, int(origin_ns)
        self.spacing_ns, self.horizon_ns = int(spacing_ns), int(horizon_ns)

    def restart(self, origin_ns: int) -> None:
        """The same reference from ``origin_ns`` (the grid moves with it)."""
        self.origin_ns = int(origin_ns)

    def replace(self, trajectory, now_ns: int) -> None:
        """A new reference from the grid instant at or before now_ns."""
        self.trajectory = trajectory
        self.origin_ns = now_ns - now_ns % self.spacing_ns  # the grid stays on the spacing

    def window(self, now_ns: int):
        """(grid instants ns, q, dq, d2q) of the window around now_ns."""
        now_ns = max(now_ns, self.origin_ns)
        grid = window_grid_ns(self.origin_ns, now_ns, self.spacing_ns, self.horizon_ns)
        q, dq, d2q = self.trajectory.evaluate((grid - self.origin_ns) / NS)
        return grid, q, dq, d2q
