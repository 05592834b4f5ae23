"""Names, units and defaults shared by every layer."""

from __future__ import annotations

AXES = ("x", "y", "theta")  # the paper's generalized coordinates q of the CG
NS = 1_000_000_000  # nanoseconds per second: node clocks and stamps are integer ns
DEFAULT_SAMPLE_PERIOD = 0.02  # s, the sample period T of the controller (and the paper's)
