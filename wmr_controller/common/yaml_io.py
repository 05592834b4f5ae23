"""Bounded YAML loading: every file the package reads goes through here.

A key written twice in one mapping (``duration:`` twice) is an error naming it and its line,
never the silent last-one-wins of PyYAML; a merge (``<<: *base``) may still be overridden.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from wmr_controller.common.errors import ConfigError, WmrError

MAX_YAML_BYTES = 1 << 20  # a scenario, robot or bag metadata file is a few kB


MAX_YAML_NODES = 100_000  # after alias expansion: a "billion laughs" file expands to 1e9


class DuplicateKeyError(WmrError, yaml.constructor.ConstructorError):
    """A mapping holds the same key twice."""

    def __init__(self, key, mark):
        super().__init__(None, None, f"duplicate key {key!r}", mark)
        self.key = key


class Loader(yaml.SafeLoader):
    """yaml.SafeLoader that also reads YAML 1.2 floats: ``1e308``, ``1.0e3``, ``-2E-5`` are
    numbers (YAML 1.1, PyYAML's default, makes them strings: an exponent needs a dot and a
    sign there). rcl reads them as numbers in a params file too. A duplicate key is a
    DuplicateKeyError."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:  # an unhashable key: PyYAML refuses it itself
                continue
            if duplicate:
                raise DuplicateKeyError(key, key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


# YAML 1.2 core schema float, with an exponent or a dot (plain integers stay ints)
Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$"),
    list("-+.0123456789"),
)


def safe_load(text: str):
    """yaml.safe_load with YAML 1.2 floats (``Loader``); no size bounds (safe_load_bounded)."""
    return yaml.load(text, Loader=Loader)  # noqa: S506 - Loader is a SafeLoader


class YamlTooLargeError(WmrError, yaml.YAMLError):
    """A YAML text refused before it is built: too long, too deep or too many nodes."""


def _expanded_size(root) -> int:
    """Nodes of the composed graph with every alias expanded; a cycle counts as too many.

    Iterative post-order over the graph (shared nodes are counted once per use, computed
    once), so neither a deep nor an exponentially aliased document costs more than its text.
    """
    size: dict[int, int] = {}  # id -> expanded size; -1 while its children are pending
    stack = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        if size.get(id(node), -2) >= 0:
            continue
        if isinstance(node, yaml.ScalarNode):
            size[id(node)] = 1
            continue
        kids = node.value
        if isinstance(node, yaml.MappingNode):
            kids = [k for pair in kids for k in pair]
        if children_done:
            size[id(node)] = min(1 + sum(size[id(k)] for k in kids), MAX_YAML_NODES + 1)
        elif size.get(id(node)) == -1:  # met again below itself: a recursive alias
            return MAX_YAML_NODES + 1
        else:
            size[id(node)] = -1
            stack.append((node, True))
            stack.extend((k, False) for k in kids if size.get(id(k), -2) < 0)
    return size[id(root)]


def safe_load_bounded(text: str):
    """yaml.safe_load, refusing a text over MAX_YAML_BYTES, nesting too deep for the parser,
    or aliases expanding to more than MAX_YAML_NODES nodes (YamlTooLargeError)."""
    if len(text) > MAX_YAML_BYTES:
        raise YamlTooLargeError(f"{len(text)} characters (limit {MAX_YAML_BYTES})")
    loader = Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        if _expanded_size(node) > MAX_YAML_NODES:
            raise YamlTooLargeError(f"more than {MAX_YAML_NODES} nodes once aliases are expanded")
        return loader.construct_document(node)
    except RecursionError:
        raise YamlTooLargeError("nested too deeply") from None
    finally:
        loader.dispose()


def read_yaml_file(path):
    """safe_load_bounded of a UTF-8 file, of which at most MAX_YAML_BYTES + 1 bytes are read.
    Raises OSError, UnicodeDecodeError or yaml.YAMLError (YamlTooLargeError)."""
    with open(path, "rb") as stream:
        data = stream.read(MAX_YAML_BYTES + 1)
    if len(data) > MAX_YAML_BYTES:
        raise YamlTooLargeError(f"larger than {MAX_YAML_BYTES} bytes")
    return safe_load_bounded(data.decode("utf-8"))


def load_yaml(path, where: str):
    """Parsed YAML, or a ConfigError naming ``where`` and the line of a syntax error."""
    path = Path(path)
    try:
        return read_yaml_file(path)
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or "not a UTF-8 text file"
        raise ConfigError(f"{where}: cannot read {path}: {reason}") from None
    except YamlTooLargeError as exc:
        raise ConfigError(f"{where}: {path} is refused: {exc}") from None
    except DuplicateKeyError as exc:
        line = exc.problem_mark.line + 1
        raise ConfigError(f"{where}: {path}: duplicate key {exc.key!r} at line {line}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark else ""
        raise ConfigError(f"{where}: {path} is not valid YAML{at}") from None
