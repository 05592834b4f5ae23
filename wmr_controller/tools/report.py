"""Metrics tables and JSON shared by ``experiment`` and ``bag_report``."""

from __future__ import annotations

import json
from pathlib import Path

from wmr_controller.common.constants import AXES

UNITS = {"x": "m", "y": "m", "theta": "rad"}


def metrics_table(metrics: dict, title: str = "") -> str:
    """Per axis of e = q_d - q: max |e|, RMS, ISE and the min..max range (the paper's 'range
    of errors'), each with its unit; ``title`` (what the numbers are of) heads the table."""
    lines = [title] if title else []
    lines.append(
        f"{'axis':<6} {'max|e|':>10} {'rms':>10} {'min':>10} {'max':>10} {'unit':<5}"
        f" {'ise':>10} unit"
    )
    for axis in AXES:
        m, unit = metrics[axis], UNITS[axis]
        lines.append(
            f"{axis:<6} {m['max_abs']:>10.4g} {m['rms']:>10.4g} {m['min']:>10.4g} "
            f"{m['max']:>10.4g} {unit:<5} {m['ise']:>10.4g} {unit + '^2 s'}"
        )
    return "\n".join(lines)


def write_metrics_json(path: Path, payload: dict) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2, sort_keys=True) + "\n")
    return path
