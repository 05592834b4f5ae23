"""Declarative parameter specs: one per node, from which everything about a parameter follows.

A ``ParamSpec`` is written in generate_parameter_library's vocabulary (``type``,
``default_value``, ``description``, ``read_only``, ``validation`` with ``gt<>``, ``gt_eq<>``,
``lt<>``, ``lt_eq<>``, ``bounds<>``, ``one_of<>``, ``fixed_size<>``, ``size_gt<>``), plus a
unit. A ``NodeSpec`` lists a node's parameters and the rules between them. From it come:

- the ROS declarations and set-time checks (``wmr_controller.nodes.ros_params``),
- the offline validation (``NodeSpec.validate``, the same checks on plain values),
- the tables of docs/nodes.md and docs/recording.md and each executable's ``--help``,
- ``to_gpl_yaml()``: the same spec as a generate_parameter_library YAML file.

Values: a ``double`` takes an int or a float (``-p rate:=5`` is 5.0) but never a bool; an
``int`` takes an int only; arrays take lists. Every check names the parameter.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import yaml

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import check_range, integer, is_sequence, number, range_text

TYPES = ("double", "int", "bool", "string", "double_array", "int_array", "string_array")
VALIDATORS = ("gt<>", "gt_eq<>", "lt<>", "lt_eq<>", "bounds<>", "one_of<>", "fixed_size<>")
VALIDATORS += ("size_gt<>",)


@dataclass(frozen=True)
class ParamSpec:
    """One parameter. ``validation`` maps a validator name to its argument list, as in
    generate_parameter_library: ``{"gt<>": [0.0]}``, ``{"bounds<>": [0.0, 1.0]}``,
    ``{"one_of<>": [["a", "b"]]}``."""

    name: str
    type: str
    default_value: object
    description: str
    unit: str = ""
    read_only: bool = False
    validation: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: unknown parameter type {self.type!r}")
        unknown = set(self.validation) - set(VALIDATORS)
        if unknown:
            raise ValueError(f"{self.name}: unknown validator {sorted(unknown)[0]}")

    # ---- the range, for checks and text ---------------------------------------------------
    def limits(self) -> dict:
        """minimum/maximum/exclusive_* of the numeric validators."""
        v = self.validation
        out = {}
        if "bounds<>" in v:
            out["minimum"], out["maximum"] = v["bounds<>"]
        if "gt<>" in v:
            out["minimum"], out["exclusive_minimum"] = v["gt<>"][0], True
        if "gt_eq<>" in v:
            out["minimum"] = v["gt_eq<>"][0]
        if "lt<>" in v:
            out["maximum"], out["exclusive_maximum"] = v["lt<>"][0], True
        if "lt_eq<>" in v:
            out["maximum"] = v["lt_eq<>"][0]
        return out

    @property
    def choices(self) -> tuple[str, ...]:
        return tuple(self.validation.get("one_of<>", [()])[0])

    def range_text(self) -> str:
        if self.choices:
            return ", ".join(self.choices)
        text = range_text(**self.limits())
        if "fixed_size<>" in self.validation:
            text = (text + " " if text else "") + f"{self.validation['fixed_size<>'][0]} values"
        return text

    # ---- checks ------------------------------------------------------------------------------
    def check(self, value):
        """The value as the node uses it (a double as float), or ConfigError naming it."""
        name, kind = self.name, self.type
        if kind == "double":
            value = number(value, name, **self.limits())
        elif kind == "int":
            limits = self.limits()
            value = integer(value, name, limits.get("minimum"), limits.get("maximum"))
        elif kind == "bool":
            if not isinstance(value, bool):
                raise ConfigError(f"{name}: expected true or false, got {value!r}")
        elif kind == "string":
            if not isinstance(value, str):
                raise ConfigError(f"{name}: expected a string, got {value!r}")
        elif kind == "double_array":
            if not is_sequence(value):
                raise ConfigError(f"{name}: expected a list of numbers, got {value!r}")
            value = [number(v, f"{name}[{i}]") for i, v in enumerate(value)]
            for i, v in enumerate(value):
                check_range(v, f"{name}[{i}]", **self.limits())
        elif kind == "int_array":
            if not is_sequence(value):
                raise ConfigError(f"{name}: expected a list of integers, got {value!r}")
            limits = self.limits()
            low, high = limits.get("minimum"), limits.get("maximum")
            value = [integer(v, f"{name}[{i}]", low, high) for i, v in enumerate(value)]
        elif kind == "string_array":
            if not is_sequence(value) or not all(isinstance(v, str) for v in value):
                raise ConfigError(f"{name}: expected a list of strings, got {value!r}")
            value = list(value)
        if self.choices and value not in self.choices:
            raise ConfigError(
                f"{name}: unknown {value!r} (expected one of: {', '.join(self.choices)})"
            )
        if "fixed_size<>" in self.validation and len(value) != self.validation["fixed_size<>"][0]:
            size = self.validation["fixed_size<>"][0]
            raise ConfigError(f"{name}: expected {size} values, got {len(value)}")
        if "size_gt<>" in self.validation and not len(value) > self.validation["size_gt<>"][0]:
            raise ConfigError(
                f"{name}: expected more than {self.validation['size_gt<>'][0]} values"
            )
        return value

    # ---- documentation -----------------------------------------------------------------------
    def description_text(self) -> str:
        return f"{self.description} [{self.unit}]" if self.unit else self.description

    def to_gpl(self) -> dict:
        node = {"type": self.type, "default_value": self.default_value}
        node["description"] = self.description_text()
        if self.read_only:
            node["read_only"] = True
        if self.validation:
            node["validation"] = {k: list(v) for k, v in self.validation.items()}
        return node


Rule = Callable[[dict], "str | None"]  # whole set of values -> why it is refused, or None


@dataclass(frozen=True)
class NodeSpec:
    """A node's parameters, the rules that relate several of them, and what it does."""

    node: str
    summary: str
    params: tuple[ParamSpec, ...]
    rules: tuple[Rule, ...] = ()
    example: str = ""

    def __post_init__(self):
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.node}: a parameter is declared twice")
        for p in self.params:  # the defaults must pass their own checks
            p.check(p.default_value)

    def __getitem__(self, name: str) -> ParamSpec:
        return self.by_name[name]

    @property
    def by_name(self) -> dict[str, ParamSpec]:
        return {p.name: p for p in self.params}

    def defaults(self) -> dict:
        return {p.name: p.default_value for p in self.params}

    def check_rules(self, values: dict) -> None:
        for rule in self.rules:
            reason = rule(values)
            if reason:
                raise ConfigError(reason)

    def validate(self, values: dict | None = None) -> dict:
        """The defaults updated with ``values``, each checked (and a double made a float),
        then the rules; ConfigError naming the first bad parameter. Unknown names are refused."""
        values = dict(values or {})
        unknown = sorted(set(values) - set(self.by_name))
        if unknown:
            raise ConfigError(f"{unknown[0]}: not a parameter of {self.node}")
        merged = {p.name: p.check(values.get(p.name, p.default_value)) for p in self.params}
        self.check_rules(merged)
        return merged

    # ---- documentation -----------------------------------------------------------------------
    def table(self) -> str:
        lines = [
            "| parameter | type | default | range | description |",
            "|---|---|---|---|---|",
        ]
        for p in self.params:
            text = p.description_text().replace("|", "\\|")
            ro = " (read only)" if p.read_only else ""
            rng = p.range_text().replace("|", "\\|")
            lines.append(f"| `{p.name}` | {p.type} | `{p.default_value!r}` | {rng} | {text}{ro} |")
        return "\n".join(lines)

    def help_text(self, executable: str) -> str:
        """What ``<executable> --help`` prints."""
        width = max(len(p.name) for p in self.params)
        lines = [
            f"usage: {executable} [--ros-args -p NAME:=VALUE ... --params-file FILE]",
            "",
            self.summary,
            "",
            "parameters (name, type, default, range, description [unit]):",
        ]
        for p in self.params:
            rng = f" {p.range_text()}" if p.range_text() else ""
            ro = " (read only)" if p.read_only else ""
            lines.append(f"  {p.name:<{width}}  {p.type} = {p.default_value!r}{rng}{ro}")
            lines.append(f"  {'':<{width}}    {p.description_text()}")
        if self.example:
            lines += ["", "example:", f"  {self.example}"]
        return "\n".join(lines)

    def to_gpl_yaml(self) -> str:
        """The spec as a generate_parameter_library parameter file (nested by name)."""
        tree: dict = {}
        for p in self.params:
            node = tree
            *parents, leaf = p.name.split(".")
            for part in parents:
                node = node.setdefault(part, {})
            node[leaf] = p.to_gpl()
        return yaml.safe_dump({self.node: tree}, sort_keys=False, default_flow_style=False)


# ---- building specs --------------------------------------------------------------------------
def double(
    name,
    default,
    description,
    unit="",
    minimum=None,
    maximum=None,
    *,
    gt=None,
    lt=None,
    read_only=False,
) -> ParamSpec:
    """A ``double`` ParamSpec: ``minimum``/``maximum`` inclusive, ``gt``/``lt`` exclusive."""
    return ParamSpec(
        name,
        "double",
        float(default),
        description,
        unit,
        read_only,
        _numeric_validation(minimum, maximum, gt, lt),
    )


def integer_param(
    name, default, description, unit="", minimum=None, maximum=None, read_only=False
) -> ParamSpec:
    return ParamSpec(
        name,
        "int",
        int(default),
        description,
        unit,
        read_only,
        _numeric_validation(minimum, maximum, None, None),
    )


def choice(name, default, choices, description, read_only=False) -> ParamSpec:
    return ParamSpec(
        name, "string", default, description, "", read_only, {"one_of<>": [list(choices)]}
    )


def string(name, default, description, read_only=False) -> ParamSpec:
    return ParamSpec(name, "string", default, description, "", read_only)


def boolean(name, default, description, read_only=False) -> ParamSpec:
    return ParamSpec(name, "bool", bool(default), description, "", read_only)


def _numeric_validation(minimum, maximum, gt, lt) -> dict:
    v = {}
    if minimum is not None and maximum is not None:
        v["bounds<>"] = [minimum, maximum]
    elif minimum is not None:
        v["gt_eq<>"] = [minimum]
    elif maximum is not None:
        v["lt_eq<>"] = [maximum]
    if gt is not None:
        v["gt<>"] = [gt]
    if lt is not None:
        v["lt<>"] = [lt]
    for values in v.values():
        if not all(math.isfinite(x) for x in values):
            raise ValueError(f"non-finite bound in {v}")
    return v
