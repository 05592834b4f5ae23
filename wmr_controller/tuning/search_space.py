"""What ``tune`` searches for a law: its coordinates, their bounds, and the way back to the law.

A law's search space is its gains (the paper's laws: kp, kv and for pid_ct ki, one per axis)
followed by its tunable settings (the settings whose ParamSpec has a ``search_range``:
backstepping_ct's k_x, k_y, k_theta, k_v, k_omega; adaptive_ct's too, and its adaptation
gains gamma_*, its window and initial covariance). A candidate is one row of these numbers; the
search runs over their logarithms, within bounds that default to GAIN_BOUNDS for the gains and
to each setting's own ``search_range``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import per_axis
from wmr_controller.common.params import ParamSpec
from wmr_controller.laws.base import GAIN_TERMS
from wmr_controller.laws.batch_forms import BATCH_FORMS, batch_form, batch_law_names
from wmr_controller.laws.registry import LAW_TYPES

GAIN_BOUNDS = {"kp": (0.1, 400.0), "kv": (0.1, 100.0), "ki": (0.01, 100.0)}


def tunable_settings() -> dict[str, ParamSpec]:
    """{name: spec} of every tunable setting of the laws with a batched form (one spec per
    name: adaptive_ct shares backstepping_ct's gains)."""
    out: dict[str, ParamSpec] = {}
    for kind in BATCH_FORMS:
        for spec in LAW_TYPES[kind].tunable_settings():
            if out.setdefault(spec.name, spec) != spec:
                raise ValueError(f"{spec.name}: two tunable settings of that name differ")
    return out


@dataclass(frozen=True)
class SearchSpace:
    """The coordinates of one law's candidates: 3 per gain term (x, y, theta), then one per
    tunable setting."""

    kind: str
    gain_terms: tuple[str, ...]
    settings: tuple[ParamSpec, ...]

    @classmethod
    def of(cls, kind: str) -> SearchSpace:
        if batch_form(kind) is None:
            raise ConfigError(
                f"--law: {kind!r} has no batch form and cannot be tuned (laws with one: "
                f"{batch_law_names()})"
            )
        law = LAW_TYPES[kind]
        return cls(kind, tuple(law.gain_terms), law.tunable_settings())

    @property
    def size(self) -> int:
        return 3 * len(self.gain_terms) + len(self.settings)

    @property
    def names(self) -> tuple[str, ...]:
        """The bound names of the coordinates: a gain term (3 coordinates) or a setting."""
        return (*self.gain_terms, *(s.name for s in self.settings))

    def log_bounds(self, bounds: dict) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of the log-coordinates from ``bounds`` {name: (lo, hi)}."""
        lo = [*np.repeat([bounds[k][0] for k in self.gain_terms], 3)]
        hi = [*np.repeat([bounds[k][1] for k in self.gain_terms], 3)]
        lo += [bounds[s.name][0] for s in self.settings]
        hi += [bounds[s.name][1] for s in self.settings]
        return np.log(np.array(lo, dtype=float)), np.log(np.array(hi, dtype=float))

    def per_robot(self, rows) -> dict:
        """batch_law's per-robot values of candidate rows (N, size)."""
        out = {t: rows[:, 3 * i : 3 * i + 3] for i, t in enumerate(self.gain_terms)}
        first = 3 * len(self.gain_terms)
        out.update({s.name: rows[:, first + j] for j, s in enumerate(self.settings)})
        return out

    def row(self, spec: dict) -> np.ndarray:
        """The coordinates of a ``make_law`` mapping (a gain it lacks is 0)."""
        gains = [per_axis(spec.get(t, 0.0), f"controller.{t}") for t in self.gain_terms]
        values = [float(spec.get(s.name, s.default_value)) for s in self.settings]
        return np.concatenate([*gains, values])

    def with_row(self, spec: dict, row) -> dict:
        """``spec`` with the coordinates of ``row``."""
        spec = dict(spec)
        for i, term in enumerate(self.gain_terms):
            spec[term] = [float(v) for v in row[3 * i : 3 * i + 3]]
        first = 3 * len(self.gain_terms)
        spec.update({s.name: float(row[first + j]) for j, s in enumerate(self.settings)})
        return spec

    def text(self, row) -> str:
        """'kp 2/2/2; kv 1/1/1' or 'k_x 4; k_y 49; ...' (4 significant digits)."""
        parts = [
            f"{t} " + "/".join(f"{v:.4g}" for v in row[3 * i : 3 * i + 3])
            for i, t in enumerate(self.gain_terms)
        ]
        first = 3 * len(self.gain_terms)
        parts += [f"{s.name} {row[first + j]:.4g}" for j, s in enumerate(self.settings)]
        return "; ".join(parts)

    def parameters(self, spec: dict, row) -> dict:
        """ct_controller's parameters for the law of ``spec`` with ``row``: the gains (every
        term of every axis) if the law has gains, every setting under ``<law>.``."""
        params = {}
        if self.gain_terms:
            values = np.concatenate([row[: 3 * len(self.gain_terms)],
                                     np.zeros(9 - 3 * len(self.gain_terms))])  # fmt: skip
            params["gains"] = {
                a: {GAIN_TERMS[t][0]: float(values[3 * k + i]) for k, t in enumerate(GAIN_TERMS)}
                for i, a in enumerate(AXES)
            }
        settings = LAW_TYPES[self.kind].settings
        if settings:
            full = self.with_row(spec, row)
            params[self.kind] = {s.name: _plain(full.get(s.name, s.default_value))
                                 for s in settings}  # fmt: skip
        return params


def _plain(value):
    """A setting's value as a parameter file holds it: a double as a float."""
    return value if isinstance(value, (bool, str)) else float(value)
