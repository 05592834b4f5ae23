"""A law in its three forms, and the one translation between them.

* ``make_law``'s mapping: ``{type, kp, kv, ki, sample_period, integral_limit, <setting>}`` with
  the paper's symbols, per axis (the Python API);
* a scenario's ``controller`` section: ``type``, ``sample_period``, ``gains.<axis>.<p|d|i>``
  (ros2_control's pid vocabulary), ``integral_limit`` (0 for none) and the law's settings by
  their key (``controller_keys`` gives its ParamSpecs);
* ct_controller's flat parameters: ``controller_type``, the same ``sample_period``, ``gains``
  and ``integral_limit``, and ``<law>.<setting>``.

The gains, their defaults and ranges are the same ParamSpecs (``gain_spec``) in the last two,
so a value one refuses the other refuses in the same words. A parameter file (tune's output) is
read with ``law_mapping(flatten(...))``: a parameter it leaves out takes the node's default.
"""

from __future__ import annotations

from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import per_axis
from wmr_controller.common.params import ParamSpec, choice, flatten, unflatten
from wmr_controller.laws.base import (
    GAIN_LIMIT,
    GAIN_TERMS,
    INTEGRAL_LIMIT,
    SAMPLE_PERIOD,
    gain_spec,
    sample_period,
)
from wmr_controller.laws.registry import LAW_TYPES


def law_class(kind, where: str = "controller.type"):
    """The law class of a type name; ConfigError naming ``where`` otherwise."""
    if not isinstance(kind, str) or kind not in LAW_TYPES:
        raise ConfigError(f"{where}: unknown {kind!r} (expected one of: {', '.join(LAW_TYPES)})")
    return LAW_TYPES[kind]


def law_parameter_names() -> set[str]:
    """Parameters whose change rebuilds the law (at the next sample)."""
    names = {"controller_type", "integral_limit"}
    names |= {f"gains.{a}.{suffix}" for a in AXES for suffix, _, _ in GAIN_TERMS.values()}
    return names | {f"{kind}.{s.name}" for kind, cls in LAW_TYPES.items() for s in cls.settings}


def controller_keys(kind: str) -> tuple[ParamSpec, ...]:
    """The keys of a scenario's ``controller`` section for a law type (without the prefix)."""
    cls = LAW_TYPES[kind]
    law_default = cls.default_sample_period
    period = SAMPLE_PERIOD.named("sample_period")
    period = ParamSpec(
        period.name, period.type, None, period.description, period.unit,
        validation=period.validation,
        default_text=f"{law_default:g}" if law_default else "none: continuous offline, "
        "the node's 0.02 on ct_controller, in tune and sweep",
    )  # fmt: skip
    keys = [choice("type", None, tuple(LAW_TYPES), "The control law", required=True), period]
    keys += [gain_spec(a, term) for term in cls.gain_terms for a in AXES]
    if cls.takes_integral_limit:
        keys.append(INTEGRAL_LIMIT)
    return (*keys, *cls.settings)


def law_mapping(values: dict) -> dict:
    """The ``make_law`` mapping of ct_controller's parameters (flat names); a parameter left out
    takes the node's default, an unset ``sample_period`` the law's own."""
    kind = values.get("controller_type")
    cls = law_class(kind, "controller_type")
    return _mapping(kind, cls, values, lambda s: f"{kind}.{s}")


def law_of_section(values: dict) -> dict:
    """The ``make_law`` mapping of a scenario's ``controller`` section (nested or flat)."""
    values = flatten(values)
    kind = values.get("type")
    cls = law_class(kind)
    return _mapping(kind, cls, values, lambda s: s)


def _mapping(kind, cls, values, setting_name) -> dict:
    spec = {"type": kind}
    if values.get("sample_period") is not None:
        spec["sample_period"] = values["sample_period"]
    for term in cls.gain_terms:
        spec[term] = [values.get(gain_spec(a, term).name, gain_spec(a, term).default_value)
                      for a in AXES]  # fmt: skip
    limit = values.get("integral_limit", INTEGRAL_LIMIT.default_value)
    if cls.takes_integral_limit and limit != 0.0:
        spec["integral_limit"] = limit
    for setting in cls.settings:
        spec[setting.name] = values.get(setting_name(setting.name), setting.default_value)
    return spec


def _gain_values(spec: dict, where: str) -> dict:
    """{gains.<axis>.<p|d|i>: value} of every term of a make_law mapping (0 if absent)."""
    out = {}
    for term in GAIN_TERMS:
        values = per_axis(spec.get(term, 0.0), f"{where}.{term}", 0.0, GAIN_LIMIT)
        out.update({gain_spec(a, term).name: v for a, v in zip(AXES, values, strict=True)})
    return out


def parameters_of_law(spec: dict, where: str = "controller") -> dict:
    """The node parameters that select the law of a ``make_law`` mapping: the inverse. The
    mapping is checked by the law itself first, so a bad one is refused with its field."""
    cls = law_class(spec.get("type"), f"{where}.type")
    args = cls.arguments(spec, where)
    out = {"controller_type": spec["type"], "sample_period": sample_period(spec)}
    out.update(_gain_values(spec, where))
    if cls.takes_integral_limit and args.get("integral_limit") is not None:
        out["integral_limit"] = args["integral_limit"]
    for setting in cls.settings:
        if setting.name in spec:
            out[f"{spec['type']}.{setting.name}"] = args[setting.name]
    return out


def axis_gains(**terms) -> dict:
    """The ``gains`` of a scenario's controller section from the paper's symbols, each a
    number for every axis or one per axis: ``axis_gains(kp=4.0, kv=[1, 2, 3])`` is
    ``{x: {p: 4.0, d: 1.0}, y: {p: 4.0, d: 2.0}, theta: {p: 4.0, d: 3.0}}``."""
    out = {a: {} for a in AXES}
    for term, value in terms.items():
        values = per_axis(value, term, 0.0, GAIN_LIMIT)
        for a, v in zip(AXES, values, strict=True):
            out[a][GAIN_TERMS[term][0]] = v
    return out


def section_of_law(spec: dict) -> dict:
    """A scenario's ``controller`` section (nested) of a ``make_law`` mapping: what a written
    scenario holds (sweep's worst cases), every gain of the law's terms given."""
    cls = law_class(spec.get("type"))
    flat = {"type": spec["type"]}
    if spec.get("sample_period") is not None:
        flat["sample_period"] = float(spec["sample_period"])
    gains = _gain_values(spec, "controller")
    flat.update({gain_spec(a, t).name: gains[gain_spec(a, t).name]
                 for t in cls.gain_terms for a in AXES})  # fmt: skip
    if cls.takes_integral_limit and spec.get("integral_limit"):
        flat["integral_limit"] = float(spec["integral_limit"])
    for setting in cls.settings:
        if setting.name in spec:
            flat[setting.name] = spec[setting.name]
    return unflatten(flat)
