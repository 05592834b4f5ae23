"""Metrics tables and JSON shared by ``experiment`` and ``bag_report``."""

from __future__ import annotations

import json
from pathlib import Path

from wmr_controller.common.constants import AXES


def metrics_table(metrics: dict) -> str:
    """Per axis: max |e|, RMS, ISE and the min..max range (the paper's 'range of errors')."""
    lines = [f"{'axis':<6} {'max|e|':>10} {'rms':>10} {'ise':>10} {'min':>10} {'max':>10}"]
    for axis in AXES:
        m = metrics[axis]
        lines.append(
            f"{axis:<6} {m['max_abs']:>10.4g} {m['rms']:>10.4g} {m['ise']:>10.4g} "
            f"{m['min']:>10.4g} {m['max']:>10.4g}"
        )
    return "\n".join(lines)


def write_metrics_json(path: Path, payload: dict) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2, sort_keys=True) + "\n")
    return path
