"""The command line of every tool: one parser style, complete --help, one-line errors.

``Parser`` is an argparse parser whose --help ends with examples, and whose errors are
``UsageError``s (ConfigErrors) that the tool's main prints as one line ``prog: reason (see
--help)`` with exit code 2. ``option`` adds an option whose help says
its type, unit, range and default in one way for every tool:

    --integration-step S   RK4 step of the plant [s]; number [1e-06, 0.1] (default 0.001)

``spec_options`` adds the options of a NodeSpec (the vocabulary of the nodes' parameters and
of the files), and ``checked_options`` checks their values with that same spec: a range is
written once, for the help and the check. ``guarded`` runs a tool's main: a ConfigError or an
OSError is one line and exit 2, Ctrl-C one line and exit 130, a closed pipe (``--help |
head``) a quiet end. ``check_new_output`` refuses to replace an existing output without
``--force``.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import tempfile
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

    def print_help(self, file=None):
        """The help, and a quiet end if the reader is gone (``--help | head``)."""
        try:
            super().print_help(file)
            (file or sys.stdout).flush()
        except BrokenPipeError:
            silence_stdout()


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


def silence_stdout() -> None:
    """stdout to /dev/null: the reader of a pipe has gone (``| head``), and Python would print
    a BrokenPipeError traceback when it flushes what is left at exit."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def guarded(prog: str, interrupted: str = "nothing written"):
    """Decorate a tool's ``main(argv) -> int``: a ConfigError or OSError is one line ``prog:
    reason`` and exit 2, MemoryError one line, Ctrl-C one line ``prog: interrupted (...)`` and
    exit 130 (no library's traceback), a reader that closed the pipe a quiet end."""

    def wrap(main):
        @functools.wraps(main)
        def run(argv=None) -> int:
            try:
                return main(argv)
            except (ConfigError, OSError) as exc:
                if isinstance(exc, BrokenPipeError):
                    silence_stdout()
                    return 0
                print(f"{prog}: {exc}", file=sys.stderr)
                return 2
            except MemoryError:
                print(f"{prog}: out of memory", file=sys.stderr)
                return 2
            except KeyboardInterrupt:
                print(f"\n{prog}: interrupted (Ctrl-C): {interrupted}", file=sys.stderr)
                return 130

        return run

    return wrap


def warner(prog: str):
    """The warning of a tool: one line ``prog: warning: text`` on stderr."""

    def warn(text: str) -> None:
        print(f"{prog}: warning: {text}", file=sys.stderr)

    return warn


def check_new_output(path: Path, force: bool, what: str = "--output") -> None:
    """ConfigError when ``path`` exists and ``force`` is not set (nothing is replaced without
    --force), or when its folder cannot be written to (checked before any work)."""
    path = Path(path)
    if path.exists() and not force:
        raise ConfigError(f"{what}: {path} exists (--force replaces it)")
    check_writable_folder(path.parent, what)


def check_writable_folder(folder: Path, what: str = "--output") -> None:
    """ConfigError unless ``folder`` (or the nearest folder that exists above it, where it
    would be created) can be written to."""
    folder = Path(folder).absolute()
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(f"{what}: {existing} is not a folder")
    try:  # what the write will do (root passes every access() check, not every mkdir)
        os.rmdir(tempfile.mkdtemp(prefix=".wmr_write_check.", dir=existing))
    except OSError as exc:
        raise ConfigError(f"{what}: {existing} is not writable ({exc.strerror})") from None


# ---- options from a spec -------------------------------------------------------------------
PY_TYPES = {"double": float, "int": int, "string": str, "double_array": float, "int_array": int}


def flag_of(name: str) -> str:
    """``elite_fraction`` -> ``--elite-fraction``."""
    return "--" + name.replace("_", "-").replace(".", "-")


def spec_options(parser, spec, metavars=None, skip=()) -> None:
    """An option per ParamSpec of ``spec`` (but ``skip``): its help (description, unit, type,
    range, default) from the spec, its value checked by ``checked_options``."""
    metavars = metavars or {}
    for p in spec.params:
        if p.name in skip:
            continue
        kwargs = {"dest": p.name.replace(".", "_")}
        if p.type == "bool":
            kwargs["action"] = "store_true"
        else:
            kwargs["type"] = PY_TYPES[p.type]
            if p.type.endswith("_array"):
                kwargs["nargs"] = p.validation.get("fixed_size<>", ["+"])[0]
            if p.choices:
                kwargs["choices"] = p.choices
                metavars.setdefault(p.name, p.name.upper())
        if p.name in metavars:
            kwargs["metavar"] = metavars[p.name]
        elif p.type in ("int", "double"):
            kwargs["metavar"] = "N" if p.type == "int" else "X"
        default = None if p.type == "bool" else p.default_value
        text, first = p.description, p.description.split()[0]
        if first[1:] == first[1:].lower():  # a word, not an acronym (RK4)
            text = text[:1].lower() + text[1:]
        option(
            parser, flag_of(p.name), help=text,
            unit=p.unit, range=p.range_text(), default=default,
            default_text=None if default is not None else (p.default_text or None), **kwargs,
        )  # fmt: skip


def checked_options(args, spec, skip=()) -> dict:
    """{name: value} of ``spec``'s options in ``args``, each checked by its ParamSpec (the
    error names the option: ``--elite-fraction: must be < 1, got 1.5``), then the rules."""
    values = {}
    for p in spec.params:
        if p.name in skip:
            continue
        value = getattr(args, p.name.replace(".", "_"))
        values[p.name] = p.named(flag_of(p.name)).check(value)
    spec.check_rules(values)
    return values
