"""Angles: wrapping, and planar orientations as unit quaternions (ROS messages carry those)."""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_angle(angle: float) -> float:
    """Angle in (-pi, pi]."""
    wrapped = angle - TWO_PI * math.floor((angle + math.pi) / TWO_PI)
    return wrapped + TWO_PI if wrapped <= -math.pi else wrapped


def wrap_angles(angle: np.ndarray) -> np.ndarray:
    """``wrap_angle`` for arrays: each angle in (-pi, pi]."""
    wrapped = angle - TWO_PI * np.floor((angle + math.pi) / TWO_PI)
    return np.where(wrapped <= -math.pi, wrapped + TWO_PI, wrapped)


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation by ``yaw`` about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def quaternion_yaw(x: float, y: float, z: float, w: float) -> float | None:
    """Yaw of a planar orientation, or None if (x, y, z, w) is not a unit quaternion."""
    norm2 = x * x + y * y + z * z + w * w
    if not math.isfinite(norm2) or abs(norm2 - 1.0) > 1e-3:
        return None
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
