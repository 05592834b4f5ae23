"""Declarative parameter specs: one per node, from which everything about a parameter follows.

A ``ParamSpec`` is written in generate_parameter_library's vocabulary (``type``,
``default_value``, ``description``, ``read_only``, ``validation`` with ``gt<>``, ``gt_eq<>``,
``lt<>``, ``lt_eq<>``, ``bounds<>``, ``one_of<>``, ``fixed_size<>``, ``size_gt<>``), plus a
unit. A ``NodeSpec`` lists a node's parameters and the rules between them. From it come:

- the ROS declarations and set-time checks (``wmr_controller.nodes.ros_params``),
- the offline validation (``NodeSpec.validate``, the same checks on plain values),
- the tables of docs/nodes.md and docs/recording.md and each executable's ``--help``,
- ``to_gpl_yaml()``: the same spec as a generate_parameter_library YAML file.

The same vocabulary describes the files and command lines of the tools (a scenario, a sweep
file, ``tune``'s options): names are dotted keys of a nested mapping (``controller.gains.x.p``
is ``controller: {gains: {x: {p: ...}}}``; ``flatten`` and ``unflatten`` convert). A parameter
without a default is either required (``required=True``: "missing" when absent) or unset
(``None``, whose meaning ``default_text`` says: "automatic", "the scenario's").

Values: a ``double`` takes an int or a float (``-p rate:=5`` is 5.0) but never a bool; an
``int`` takes an int only; arrays take lists. Every check names the parameter.

An unknown name (a typo: ``gains.x.kp``) is one warning naming each with the nearest valid
name (``unknown_text``), or an error when the values set ``strict`` (every spec has it).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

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
    default_value: object  # None: required, or unset (see default_text)
    description: str
    unit: str = ""
    read_only: bool = False
    validation: dict = field(default_factory=dict)
    required: bool = False  # no default: a value must be given ("missing")
    default_text: str = ""  # what an unset (None) default means: "automatic", "the file's"
    search_range: tuple = ()  # (lo, hi) inside the range: where ``tune`` searches it, if it does

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: unknown parameter type {self.type!r}")
        unknown = set(self.validation) - set(VALIDATORS)
        if unknown:
            raise ValueError(f"{self.name}: unknown validator {sorted(unknown)[0]}")
        if self.required and self.default_value is not None:
            raise ValueError(f"{self.name}: a required parameter has no default")

    def named(self, name: str) -> ParamSpec:
        """The same parameter under another name (``controller.`` + name, ``--`` + name)."""
        return replace(self, name=name)

    def unset(self, default_text: str, **changes) -> ParamSpec:
        """The same parameter without a default (None): its range, and ``default_text`` for
        what leaving it out means ("the scenario's"): an override of another input's value."""
        return replace(self, default_value=None, required=False, default_text=default_text,
                       **changes)  # fmt: skip

    def default_repr(self) -> str:
        """The default as the docs and --help show it."""
        if self.required:
            return "required"
        if self.default_value is None:
            return self.default_text or "unset"
        return repr(self.default_value)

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
        """The value as the node uses it (a double as float), or ConfigError naming it. None
        is "missing" for a required parameter and stays None for an unset one."""
        name, kind = self.name, self.type
        if value is None and (self.required or self.default_value is None):
            if self.required:
                raise ConfigError(f"{name}: missing")
            return None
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
        node = {"type": self.type}
        if self.default_value is not None:  # generate_parameter_library: no default, required
            node["default_value"] = self.default_value
        node["description"] = self.description_text()
        if self.read_only:
            node["read_only"] = True
        if self.validation:
            node["validation"] = {k: list(v) for k, v in self.validation.items()}
        return node


Rule = Callable[[dict], "str | None"]  # whole set of values -> why it is refused, or None


def flatten(tree: dict, prefix: str = "") -> dict:
    """{"gains": {"x": {"p": 1}}} -> {"gains.x.p": 1}: the nesting of a ROS parameter file,
    a scenario or a sweep file as dotted names (lists and strings are values)."""
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def unflatten(flat: dict) -> dict:
    """The inverse of ``flatten``: {"gains.x.p": 1} -> {"gains": {"x": {"p": 1}}}."""
    tree: dict = {}
    for name, value in flat.items():
        node = tree
        *parents, leaf = name.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return tree


def nearest_name(name: str, names) -> str | None:
    """The valid name closest to ``name`` (a typo's intended name), or None if none is close:
    the whole dotted name, else its last part among the names under the same parent."""
    names = list(names)
    match = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
    if match:
        return match[0]
    parent, _, leaf = name.rpartition(".")
    siblings = {n.rpartition(".")[2]: n for n in names if n.rpartition(".")[0] == parent}
    match = difflib.get_close_matches(leaf, list(siblings), n=1, cutoff=0.5)
    return siblings[match[0]] if match else None


def unknown_text(unknown, names, what: str) -> str:
    """One line naming each unknown name with the nearest valid one:
    ``gains.x.kp: unknown parameter of ct_controller (nearest valid name: gains.x.p)``."""
    parts = []
    for name in sorted(unknown, key=str):
        near = nearest_name(str(name), names)
        hint = f" (nearest valid name: {near})" if near else ""
        parts.append(f"{name}: unknown {what}{hint}")
    return "; ".join(parts)


STRICT = ParamSpec(
    "strict",
    "bool",
    False,
    "Unknown names (a typo of a name) are an error, not a warning",
    read_only=True,
)


@dataclass(frozen=True)
class NodeSpec:
    """A node's parameters (or a file's keys, a tool's options), the rules that relate
    several of them, and what it does. ``what`` names an unknown one in a message; every
    spec has ``strict``."""

    node: str
    summary: str
    params: tuple[ParamSpec, ...]
    rules: tuple[Rule, ...] = ()
    example: str = ""
    what: str = ""  # default: "parameter of <node>"

    def __post_init__(self):
        if not any(p.name == STRICT.name for p in self.params):
            object.__setattr__(self, "params", (*self.params, STRICT))
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.node}: a parameter is declared twice")
        for p in self.params:  # the defaults must pass their own checks
            if not p.required:
                p.check(p.default_value)

    def prefixed(self, prefix: str) -> NodeSpec:
        """The same spec as the keys under ``prefix`` of a larger mapping (``vary.mass.``)."""
        params = tuple(p.named(f"{prefix}.{p.name}") for p in self.params if p is not STRICT)
        return replace(self, params=params)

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

    @property
    def unknown_what(self) -> str:
        return self.what or f"parameter of {self.node}"

    def unknown(self, names) -> list[str]:
        """The names this spec does not have, sorted."""
        return sorted(set(names) - set(self.by_name), key=str)

    def check_unknown(self, names, warn=None, strict: bool = False) -> None:
        """Unknown names: one ConfigError naming each with its nearest valid name when
        ``strict`` or no ``warn`` callback is given, else one ``warn(text)``. A name that
        holds others (``controller`` of ``controller.type``) is a mapping, never a value."""
        unknown = self.unknown(names)
        if not unknown:
            return
        for name in unknown:
            children = sorted(n for n in self.by_name if n.startswith(f"{name}."))
            if children:
                keys = ", ".join(c[len(name) + 1 :] for c in children[:6])
                more = ", ..." if len(children) > 6 else ""
                raise ConfigError(f"{name}: expected a mapping of {keys}{more}")
        text = unknown_text(unknown, self.by_name, self.unknown_what)
        if strict or warn is None:
            raise ConfigError(text)
        warn(f"{text}: ignored ({STRICT.name}: true makes this an error)")

    def validate(self, values: dict | None = None, warn=None) -> dict:
        """The defaults updated with ``values``, each checked (and a double made a float),
        then the rules; ConfigError naming the first bad parameter. Unknown names are refused,
        or with a ``warn`` callback (and ``strict`` not set) one warning, and left out."""
        values = dict(values or {})
        strict = values.get(STRICT.name, STRICT.default_value)
        self.check_unknown(values, warn, strict is True)
        merged = {p.name: p.check(values.get(p.name, p.default_value)) for p in self.params}
        self.check_rules(merged)
        return merged

    # ---- documentation -----------------------------------------------------------------------
    def table(self, label: str = "parameter", skip=()) -> str:
        """The Markdown table of the parameters (``label``: the first column's head; ``skip``:
        names left out)."""
        lines = [
            f"| {label} | type | default | range | description |",
            "|---|---|---|---|---|",
        ]
        for p in self.params:
            if p.name in skip:
                continue
            text = p.description_text().replace("|", "\\|")
            ro = " (read only)" if p.read_only and label == "parameter" else ""
            rng = p.range_text().replace("|", "\\|")
            default = f"`{p.default_value!r}`" if p.default_value is not None else p.default_repr()
            lines.append(f"| `{p.name}` | {p.type} | {default} | {rng} | {text}{ro} |")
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
            lines.append(f"  {p.name:<{width}}  {p.type} = {p.default_repr()}{rng}{ro}")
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
# ``options`` of every builder: read_only, required (no default), default_text (what an unset
# default means)
def double(
    name, default, description, unit="", minimum=None, maximum=None, *, gt=None, lt=None, **options
) -> ParamSpec:
    """A ``double`` ParamSpec: ``minimum``/``maximum`` inclusive, ``gt``/``lt`` exclusive;
    ``default`` None: required, or unset (``default_text`` says what that means)."""
    value = None if default is None else float(default)
    validation = _numeric_validation(minimum, maximum, gt, lt)
    return ParamSpec(name, "double", value, description, unit, validation=validation, **options)


def doubles(
    name, default, description, unit="", size=None, minimum=None, maximum=None, *, gt=None,
    **options,
) -> ParamSpec:  # fmt: skip
    """A ``double_array`` ParamSpec of ``size`` values (any number if None), each in range."""
    validation = _numeric_validation(minimum, maximum, gt, None)
    if size is not None:
        validation["fixed_size<>"] = [size]
    value = None if default is None else [float(v) for v in default]
    return ParamSpec(name, "double_array", value, description, unit, validation=validation,
                     **options)  # fmt: skip


def integer_param(
    name, default, description, unit="", minimum=None, maximum=None, read_only=False, **options
) -> ParamSpec:
    value = None if default is None else int(default)
    validation = _numeric_validation(minimum, maximum, None, None)
    return ParamSpec(name, "int", value, description, unit, read_only, validation, **options)


def choice(name, default, choices, description, read_only=False, **options) -> ParamSpec:
    validation = {"one_of<>": [list(choices)]}
    return ParamSpec(name, "string", default, description, "", read_only, validation, **options)


def string(name, default, description, read_only=False, **options) -> ParamSpec:
    return ParamSpec(name, "string", default, description, "", read_only, **options)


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
