"""A node's ``NodeSpec`` declared on an rclpy node: descriptors, start-up and set-time checks.

Everything is generated from the spec (wmr_controller.common.params): the descriptor's text,
range (as ``additional_constraints``) and read-only flag, the check of the initial values
(parameter file, ``-p``) and of every later ``ros2 param set``. Doubles are declared with
dynamic typing so that an integer literal (``-p rate:=5``) is accepted; the spec's own check
then refuses anything that is not a number (a bool, a string) and turns the value into a float.

A node also sees the overrides it does not have (``-p gains.x.kp:=50.0``, a typo of
``gains.x.p``): one warning naming each with the nearest valid name, or, with ``strict`` set,
an error; rclpy would otherwise drop them without a word.
"""

from __future__ import annotations

from collections.abc import Callable

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import STRICT, NodeSpec, ParamSpec

RCLPY_OWN = ("use_sim_time", "start_type_description_service")  # rclpy declares these itself


# the type an empty-list default is declared with (rclpy would guess a byte array)
EMPTY_ARRAY_TYPES = {
    "double_array": Parameter.Type.DOUBLE_ARRAY,
    "int_array": Parameter.Type.INTEGER_ARRAY,
    "string_array": Parameter.Type.STRING_ARRAY,
}


def descriptor(p: ParamSpec) -> ParameterDescriptor:
    """The rclpy descriptor: the description, the range in ``additional_constraints`` (the
    spec checks it, so every refusal has the spec's words, offline and here), read-only, and
    dynamic typing for a double (an int literal is a number too)."""
    text = p.description_text()
    if p.choices:
        text += f" One of: {', '.join(p.choices)}."
    return ParameterDescriptor(
        description=text,
        additional_constraints=p.range_text(),
        read_only=p.read_only,
        dynamic_typing=p.type == "double",
    )


class DeclaredParameters:
    """The spec's parameters declared on ``node``; ``values`` holds them as checked (doubles as
    floats). A set request is refused with the spec's reason when a value or a rule fails on
    the values it would leave; accepted changes update ``values`` and reach the listeners."""

    def __init__(self, node, spec: NodeSpec):
        self.spec = spec
        self._check_overrides(node)
        raw = {}
        for p in spec.params:
            if node.has_parameter(p.name):  # rclpy's own (use_sim_time): documented, not ours
                raw[p.name] = node.get_parameter(p.name).value
                continue
            default = p.default_value
            if p.type in EMPTY_ARRAY_TYPES and not default:
                kind = EMPTY_ARRAY_TYPES[p.type]
                value = node.declare_parameter(p.name, kind, descriptor(p)).value
            else:
                value = node.declare_parameter(p.name, default, descriptor(p)).value
            raw[p.name] = [] if value is None else value
        self.values = spec.validate(raw)  # ConfigError (a ValueError) names the parameter
        self._listeners: list[Callable[[set[str]], None]] = []
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._after_set)

    def _check_overrides(self, node) -> None:
        """One warning naming the overrides (command line, params files) the spec does not
        have; an error with ``strict``. rclpy has no public list of a node's overrides: its
        ``_parameter_overrides`` (the node's own, as rcl parsed them) is read."""
        overrides = getattr(node, "_parameter_overrides", {})
        given = set(overrides) - set(RCLPY_OWN)
        if not given:
            return
        strict = STRICT.name in given and overrides[STRICT.name].value is True
        self.spec.check_unknown(given, node.get_logger().warning, strict)

    def on_change(self, callback: Callable[[set[str]], None]) -> None:
        """Call ``callback(names)`` after each accepted change of the spec's parameters."""
        self._listeners.append(callback)

    def _checked(self, changes) -> dict:
        spec = self.spec.by_name
        merged = dict(self.values)
        for change in changes:
            if change.name in spec:
                merged[change.name] = spec[change.name].check(change.value)
        self.spec.check_rules(merged)
        return merged

    def _on_set(self, changes):
        try:
            self._checked(changes)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _after_set(self, changes):
        self.values = self._checked(changes)
        names = {c.name for c in changes if c.name in self.spec.by_name}
        if names:
            for listener in self._listeners:
                listener(names)
