"""The parameters a node was given (``-p``, ``--params-file``, overrides), so that one it does
not have is refused by name, with the nearest one it has, instead of silently ignored.

Read from the command line as rcl reads it: ``-p``/``--param NAME:=VALUE`` (or
``NODE:NAME:=VALUE``) and the node's own sections of each ``--params-file`` (``NODE`` or
``/NODE``, nested keys joined with dots). ``/**`` sections are every node's: each takes
what it has of them, so they are not judged here.
"""

from __future__ import annotations

import difflib
import sys

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.yaml_io import load_yaml

ROS_OWN_PREFIXES = ("qos_overrides.",)  # rclpy's own families of parameters


def _ros_sections(argv: list[str]):
    """The items of each ``--ros-args`` section (a ``--`` ends one)."""
    inside = False
    for arg in argv:
        if arg == "--ros-args":
            inside = True
        elif arg == "--":
            inside = False
        elif inside:
            yield arg


def _flatten(tree: dict, prefix: str = "") -> list[str]:
    out = []
    for key, value in tree.items():
        if isinstance(value, dict):
            out += _flatten(value, f"{prefix}{key}.")
        else:
            out.append(f"{prefix}{key}")
    return out


def given_parameters(argv: list[str], node: str) -> list[str]:
    """The names given to node ``node`` on command line ``argv``, in order."""
    items = list(_ros_sections(argv))
    names = []
    for flag, value in zip(items, items[1:], strict=False):
        if flag in ("-p", "--param") and ":=" in value:
            target, _, name = value.partition(":=")[0].rpartition(":")
            if target in ("", node, f"/{node}"):
                names.append(name)
        elif flag == "--params-file":
            data = load_yaml(value, "--params-file")
            for section in (node, f"/{node}"):
                entry = data.get(section) if isinstance(data, dict) else None
                params = entry.get("ros__parameters") if isinstance(entry, dict) else None
                if isinstance(params, dict):
                    names += _flatten(params)
    return names


def refuse_unknown(node, overrides=(), argv: list[str] | None = None) -> None:
    """ConfigError naming the first parameter given to ``node`` (on the command line, or in
    ``overrides``: rclpy Parameters) that it has not declared, and the nearest it has."""
    argv = sys.argv if argv is None else argv
    given = given_parameters(argv, node.get_name()) + [p.name for p in overrides]
    known = sorted(node.get_parameters_by_prefix(""))  # every declared name
    for name in given:
        if node.has_parameter(name) or name.startswith(ROS_OWN_PREFIXES):
            continue
        nearest = difflib.get_close_matches(name, known, n=1)
        hint = f" (did you mean {nearest[0]}?)" if nearest else ""
        raise ConfigError(
            f"{name}: not a parameter of {node.get_name()}{hint}; {node.get_name()} --help "
            "lists them"
        )
