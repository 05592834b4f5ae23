"""The command line of every tool: one parser style, complete --help, one-line errors.

``Parser`` is an argparse parser whose --help ends with examples, and whose errors are
``UsageError``s (ConfigErrors) that the tool's main prints as one line ``prog: reason (see
--help)`` with exit code 2. ``option`` adds an option whose help says
its type, unit, range and default in one way for every tool:

    --integration-step S   RK4 step of the plant [s]; number > 0 (default 0.01)
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from wmr_controller.common.errors import ConfigError

TYPE_NAMES = {float: "number", int: "integer", str: "text", Path: "path"}
SCENARIO_HELP = (
    "scenario YAML: a path, a name under config/ (paper/pd_digital_case1) or a bare name "
    "in config/paper/ or config/controllers/ (pd_digital_case1); .yaml may be left out"
)


class UsageError(ConfigError):
    """A command line argparse refuses."""


class Parser(argparse.ArgumentParser):
    def __init__(self, prog: str, description: str, examples=(), notes: str = "", **kwargs):
        epilog = "\n".join(
            ([textwrap.fill(notes, 79), ""] if notes else [])
            + (["examples:"] + [f"  {e}" for e in examples] if examples else [])
        )
        super().__init__(
            prog=prog,
            description="\n".join(textwrap.fill(p, 79) for p in description.split("\n\n")),
            epilog=epilog or None,
            formatter_class=argparse.RawDescriptionHelpFormatter,
            **kwargs,
        )

    def error(self, message):
        """UsageError: the tool's main prints it as one line and returns 2 (argparse would
        dump the usage first and exit)."""
        raise UsageError(f"{message} (see --help)")


def describe(help_text: str, type_=None, unit="", range_text="", default=None, nargs=None):
    """``help [unit]; type range (default X)``: what every option's help says."""
    text = help_text + (f" [{unit}]" if unit else "")
    kind = TYPE_NAMES.get(type_, "")
    if kind and nargs not in (None, "?"):
        kind = f"{nargs if isinstance(nargs, int) else 'several'} {kind}s"
    what = " ".join(w for w in (kind, range_text) if w)
    if what:
        text += f"; {what}"
    if default is not None and default is not False:
        if isinstance(default, list | tuple):
            default = " ".join(f"{v:g}" for v in default)
        elif isinstance(default, float):
            default = f"{default:g}"
        text += f" (default {default})"
    return text


def option(parser, *flags, help, type=None, unit="", range="", default=None, **kwargs):  # noqa: A002
    """parser.add_argument with the help made by ``describe``; ``help`` may say the default
    itself (pass ``default_text``) when it is not a plain value."""
    default_text = kwargs.pop("default_text", None)
    text = describe(
        help,
        type,
        unit,
        range,
        default if default_text is None else default_text,
        kwargs.get("nargs"),
    )
    if type is not None:
        kwargs["type"] = type
    if default is not None:  # else argparse's own (False for store_true, None otherwise)
        kwargs["default"] = default
    return parser.add_argument(*flags, help=text, **kwargs)


def parse(parser: Parser, argv=None):
    """The parsed arguments, or None once a UsageError was printed as one line (return 2)."""
    try:
        return parser.parse_args(argv)
    except UsageError as exc:
        print(f"{parser.prog}: {exc}", file=sys.stderr)
        return None
