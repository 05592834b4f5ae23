"""Tracking metrics: one definition for the offline runs, the controller and the bags."""

from __future__ import annotations

import numpy as np

from wmr_controller.common.constants import AXES


def tracking_metrics(t, error, t_from: float = 0.0) -> dict:
    """Per axis: max |e|, RMS, ISE (trapezoid), and the min/max range the paper reports, over
    the samples from ``t_from`` on; {} when there is none (a run that ended before)."""
    t = np.asarray(t)
    error = np.asarray(error)
    keep = t >= t_from - 1e-12
    t, error = t[keep], error[keep]
    if len(t) == 0:
        return {}
    out = {}
    for i, axis in enumerate(AXES):
        e = error[:, i]
        sq = e * e
        ise = float(np.sum(0.5 * (sq[1:] + sq[:-1]) * np.diff(t))) if len(t) > 1 else 0.0
        out[axis] = {
            "max_abs": float(np.max(np.abs(e))),
            "rms": float(np.sqrt(np.mean(sq))),
            "ise": ise,
            "min": float(np.min(e)),
            "max": float(np.max(e)),
        }
    return out
