"""A sweep's distribution file (docs/sweeps.md, generated from SWEEP_KEYS): how many
variations, the seed, the plant variations (tuning/variations.py) and how the work is cut.

Its keys are ParamSpecs of the same vocabulary as a scenario's and the nodes' parameters:
``integration_step`` is the same spec (unset: each scenario's own step), ``vary.<quantity>.<key>``
one distribution per quantity. An unknown key is one warning naming the nearest valid one, or
an error with ``strict: true`` (or sweep's ``--strict``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError, warn_config
from wmr_controller.common.params import (
    STRICT,
    NodeSpec,
    ParamSpec,
    choice,
    flatten,
    integer_param,
    unknown_text,
)
from wmr_controller.common.yaml_io import load_yaml
from wmr_controller.model.integrator import INTEGRATION_STEP
from wmr_controller.sim.loop_effects import MAX_SEED
from wmr_controller.tuning.cost import ERROR_BOUND
from wmr_controller.tuning.variations import DISTRIBUTION_KEYS, QUANTITIES, parse_distribution

RANK_METRICS = ("max_position",) + tuple(f"{m}_{a}" for m in ("max_abs", "rms") for a in AXES)
MAX_COUNT = 100_000_000
OWN_STEP = "each scenario's own"

FILE_KEYS = (
    integer_param("count", None, "Variations per scenario", "", 1, MAX_COUNT, required=True),
    integer_param("seed", None, "Fixes every draw", "", 0, MAX_SEED, required=True),
    ParamSpec(
        "scenarios", "string_array", [], "Scenario files, when none are given on the command line"
    ),
    INTEGRATION_STEP.unset(OWN_STEP),
    integer_param("chunk_size", 1024, "Variations per batched simulation, the unit of work", "", 1),
    ERROR_BOUND,
    integer_param(
        "worst_cases", 3, "How many worst variations per scenario are written back", "", 0
    ),  # fmt: skip
    choice("rank_by", "max_position", RANK_METRICS, "The metric that orders the worst cases"),
)
SWEEP_KEYS = NodeSpec(
    "sweep file",
    "A sweep's distribution file.",
    FILE_KEYS
    + tuple(
        p.named(f"vary.{q}.{p.name}")
        for q in QUANTITIES
        for p in DISTRIBUTION_KEYS.params
        if p is not STRICT
    ),
    what="sweep key",
)


@dataclass(frozen=True)
class SweepSpec:
    count: int
    seed: int
    vary: dict  # name -> Distribution, in QUANTITIES order
    scenarios: tuple = ()
    integration_step: float | None = None  # None: each scenario's own
    chunk_size: int = 1024
    error_bound: float | None = None
    worst_cases: int = 3
    rank_by: str = "max_position"

    def as_dict(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["vary"] = {k: d.as_dict() for k, d in self.vary.items()}
        out["scenarios"] = list(self.scenarios)
        return out


def parse_spec(data, where: str = "distribution", warn=warn_config, strict=False) -> SweepSpec:
    """A SweepSpec from the mapping of a distribution file; every error names its field."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping with count, seed, vary, ...")
    vary = data.get("vary")
    if not isinstance(vary, dict) or not vary:
        raise ConfigError("vary: expected a mapping {quantity: distribution} (at least one)")
    for name, value in vary.items():  # a quantity's distribution is a mapping, never a value
        if name in QUANTITIES and not isinstance(value, dict):
            raise ConfigError(f"vary.{name}: expected a mapping like {{uniform: [lo, hi]}}")
    check_unknown_keys(data, warn, strict or data.get(STRICT.name) is True)
    top = {k: v for k, v in data.items() if k != "vary" and k in SWEEP_KEYS.by_name}
    values = SWEEP_KEYS.validate(top)
    declared = [n for n in QUANTITIES if n in vary]
    if not declared:
        raise ConfigError("vary: expected a mapping {quantity: distribution} (at least one)")
    scenarios = values["scenarios"]
    spec = SweepSpec(
        count=values["count"],
        seed=values["seed"],
        vary={n: parse_distribution(n, vary[n]) for n in declared},
        scenarios=tuple(scenarios),
        integration_step=values["integration_step"],
        chunk_size=values["chunk_size"],
        error_bound=values["error_bound"],
        worst_cases=values["worst_cases"],
        rank_by=values["rank_by"],
    )
    h = spec.integration_step
    if h is not None:
        check_delays_resolved(spec, h, "set a smaller integration_step")
    return spec


def check_unknown_keys(data: dict, warn, strict: bool) -> None:
    """One warning (or with ``strict`` one error) naming every unknown key of the file with
    its nearest valid name: an unknown quantity once, as ``vary.<name>``."""
    vary = data["vary"]
    flat = flatten({k: v for k, v in data.items() if k != "vary"})
    flat.update(flatten({f"vary.{q}": v for q, v in vary.items() if q in QUANTITIES}))
    parts = []
    unknown = SWEEP_KEYS.unknown(flat)
    if unknown:
        parts.append(unknown_text(unknown, SWEEP_KEYS.by_name, SWEEP_KEYS.what))
    quantities = [f"vary.{q}" for q in vary if q not in QUANTITIES]
    if quantities:
        parts.append(unknown_text(quantities, [f"vary.{q}" for q in QUANTITIES], "quantity"))
    if not parts:
        return
    SWEEP_KEYS.check_unknown(flat, lambda text: None, strict)  # a mapping given as a value
    text = "; ".join(parts)
    if strict or warn is None:
        raise ConfigError(text)
    warn(f"{text}: ignored ({STRICT.name}: true makes this an error)")


def check_delays_resolved(spec: SweepSpec, h: float, hint: str) -> None:
    """ConfigError when a declared latency or jitter rounds to 0 steps of ``h`` everywhere."""
    for name in ("latency", "sample_jitter"):
        if name in spec.vary and 0.0 < spec.vary[name].support()[1] < 0.5 * h:
            raise ConfigError(
                f"vary.{name}: every value rounds to 0 integration steps of {h:g} s; {hint}"
            )


def load_spec(path, warn=warn_config, strict: bool = False) -> SweepSpec:
    return parse_spec(load_yaml(path, "distribution"), warn=warn, strict=strict)


def with_overrides(spec: SweepSpec, **changes) -> SweepSpec:
    """The spec with command-line values (None: keep); re-validated."""
    data = spec.as_dict()
    data.update({k: v for k, v in changes.items() if v is not None})
    data = {k: v for k, v in data.items() if v is not None}
    return parse_spec(data, strict=True)
