"""Angles."""

from __future__ import annotations

import math


def wrap_angle(angle: float) -> float:
    """Angle in (-pi, pi]."""
    wrapped = angle - 2.0 * math.pi * math.floor((angle + math.pi) / (2.0 * math.pi))
    return wrapped + 2.0 * math.pi if wrapped <= -math.pi else wrapped
