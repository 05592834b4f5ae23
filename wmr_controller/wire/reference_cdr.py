"""Reference windows as CDR bytes (wire/cdr.py): what ``window_msg`` and ``sampled_from_msg``
(nodes/reference_msgs.py) do with message objects, without rclpy's conversions (some 1.5 ms a
100-point window on each side). Same wire format, same checks, same error texts."""

from __future__ import annotations

import numpy as np

from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.topics import JOINT_NAMES, MAX_INPUT_MAGNITUDE, MAX_WINDOW_POINTS
from wmr_controller.reference.sampled import SampledTrajectory
from wmr_controller.wire.cdr import CdrError, read_trajectory, trajectory_cdr

FIELDS = ("positions", "velocities", "accelerations")


def window_cdr(grid, q, dq, d2q, frame_id="odom") -> bytes:
    """The CDR of ``window_msg(grid, q, dq, d2q, frame_id)``."""
    grid = np.asarray(grid, dtype=np.int64)
    return trajectory_cdr(int(grid[0]), frame_id, JOINT_NAMES, grid - grid[0], q, dq, d2q)


def sampled_from_cdr(data: bytes) -> tuple[int, SampledTrajectory]:
    """``sampled_from_msg`` of a JointTrajectory's CDR; ConfigError as it gives."""
    try:
        msg = read_trajectory(data, MAX_WINDOW_POINTS)
    except CdrError as exc:
        raise ConfigError(f"not a trajectory_msgs/JointTrajectory: {exc}") from None
    if msg.joint_names != JOINT_NAMES:
        raise ConfigError(f"joint_names: expected {JOINT_NAMES}, got {msg.joint_names}")
    n = msg.count
    if not n:
        raise ConfigError("points: empty trajectory")
    if n > MAX_WINDOW_POINTS:
        raise ConfigError(f"points: {n} points, more than {MAX_WINDOW_POINTS}")
    values = msg.values  # (n, 3 fields, 3 axes) when every point has 3 of each
    if values is None:  # points of other shapes, or effort: read one by one
        try:
            values = np.array(msg.points, dtype=float)
        except ValueError:  # ragged
            values = None
    if (
        values is None
        or values.shape != (n, 3, 3)
        or not np.all(
            np.abs(values) <= MAX_INPUT_MAGNITUDE  # False for NaN
        )
    ):
        _raise_first_problem(msg.points)
    offsets = np.asarray(msg.offsets_ns, dtype=np.int64)
    if offsets.size and int(np.abs(offsets).max()) < 2**53:  # exact as floats: one rounding
        times = offsets / NS
    else:
        times = [int(offset) / NS for offset in msg.offsets_ns]  # as sampled_from_msg
    return msg.stamp_ns, SampledTrajectory(times, values[:, 0], values[:, 1], values[:, 2])


def _raise_first_problem(points) -> None:
    """The error sampled_from_msg gives: the first point, then field, that is wrong."""
    for i, point in enumerate(points):
        for name, values in zip(FIELDS, point, strict=True):
            if len(values) != 3:
                raise ConfigError(f"points[{i}].{name}: expected 3 values, got {len(values)}")
            if not all(abs(v) <= MAX_INPUT_MAGNITUDE for v in values):
                raise ConfigError(
                    f"points[{i}].{name}: {list(values)} not finite or above "
                    f"{MAX_INPUT_MAGNITUDE:g} in magnitude"
                )
    raise ConfigError("points: not 3 positions, velocities and accelerations each")
