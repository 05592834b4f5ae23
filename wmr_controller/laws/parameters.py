"""A law's mapping as ct_controller's flat parameters, and back: the one translation.

A scenario's ``controller`` mapping (``type, kp, kv, ki, sample_period, integral_limit``, the
law's own settings) and the node's flat parameters (``controller_type``, ``gains.<axis>.<p|d|i>``,
``integral_limit`` with 0 for none, ``<law>.<key>``) say the same thing; ``law_mapping`` and
``parameters_of_law`` convert one into the other, and the law's own specs check both. A
parameter file (tune's output) is read with ``law_mapping(flatten(...))``: a parameter it
leaves out takes the node's default.
"""

from __future__ import annotations

from wmr_controller.common.constants import AXES, DEFAULT_SAMPLE_PERIOD
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import per_axis
from wmr_controller.laws.base import GAIN_LIMIT, GAIN_TERMS
from wmr_controller.laws.registry import LAW_TYPES

GAIN_DEFAULTS = {"kp": 2.0, "kv": 1.0, "ki": 0.0}  # ct_controller's, per axis


def flatten(tree: dict, prefix: str = "") -> dict:
    """{"gains": {"x": {"p": 1}}} -> {"gains.x.p": 1}: a ROS parameter file's nesting."""
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def law_parameter_names() -> set[str]:
    """Parameters whose change rebuilds the law (at the next sample)."""
    names = {"controller_type", "integral_limit"}
    names |= {f"gains.{a}.{suffix}" for a in AXES for suffix, _, _ in GAIN_TERMS.values()}
    return names | {f"{kind}.{s.name}" for kind, cls in LAW_TYPES.items() for s in cls.settings}


def law_mapping(values: dict) -> dict:
    """The ``make_law`` mapping of the law the parameters select (sample_period included);
    a parameter left out takes ct_controller's default."""
    kind = values.get("controller_type")
    if kind not in LAW_TYPES:
        raise ConfigError(
            f"controller_type: unknown {kind!r} (expected one of: {', '.join(LAW_TYPES)})"
        )
    cls = LAW_TYPES[kind]
    spec = {"type": kind, "sample_period": values.get("sample_period", DEFAULT_SAMPLE_PERIOD)}
    for term in cls.gain_terms:
        suffix = GAIN_TERMS[term][0]
        spec[term] = [values.get(f"gains.{a}.{suffix}", GAIN_DEFAULTS[term]) for a in AXES]
    limit = values.get("integral_limit", 0.0)
    if cls.takes_integral_limit and limit != 0.0:
        spec["integral_limit"] = limit
    for setting in cls.settings:
        spec[setting.name] = values.get(f"{kind}.{setting.name}", setting.default_value)
    return spec


def parameters_of_law(spec: dict, where: str = "controller") -> dict:
    """The node parameters that select the law of a (scenario) mapping: its inverse. The
    mapping is checked by the law itself first, so a bad one is refused with its field."""
    kind = spec.get("type")
    if kind not in LAW_TYPES:
        raise ConfigError(
            f"{where}.type: unknown {kind!r} (expected one of: {', '.join(LAW_TYPES)})"
        )
    cls = LAW_TYPES[kind]
    args = cls.arguments(spec, where)
    out = {
        "controller_type": kind,
        "sample_period": args["sample_period"]
        or spec.get("sample_period")
        or DEFAULT_SAMPLE_PERIOD,
    }
    for term, (suffix, _, _) in GAIN_TERMS.items():
        values = per_axis(spec.get(term, 0.0), f"{where}.{term}", 0.0, GAIN_LIMIT)
        out.update({f"gains.{a}.{suffix}": v for a, v in zip(AXES, values, strict=True)})
    if cls.takes_integral_limit and args.get("integral_limit") is not None:
        out["integral_limit"] = args["integral_limit"]
    for setting in cls.settings:
        if setting.name in spec:
            out[f"{kind}.{setting.name}"] = args[setting.name]
    return out
