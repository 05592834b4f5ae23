"""Stable text for docs/reproduction.md: numbers to 3 significant digits, Markdown tables."""

from __future__ import annotations

import numpy as np


def g3(value: float) -> str:
    """3 significant digits, stable text: no '-0', |value| < 5e-7 as 0, no 1e+03."""
    value = float(value)
    if not np.isfinite(value):
        return "inf" if value > 0 else ("-inf" if value < 0 else "nan")
    if abs(value) < 5e-7:
        return "0"
    text = f"{value:.3g}"
    return f"{value:.0f}" if "e+" in text else text


def span(values) -> str:
    """min..max of an array."""
    return f"{g3(np.min(values))}..{g3(np.max(values))}"


def max_abs(values) -> float:
    return float(np.max(np.abs(values)))


def table(header, rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
