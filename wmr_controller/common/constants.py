"""Names and units shared by every layer."""

from __future__ import annotations

AXES = ("x", "y", "theta")
