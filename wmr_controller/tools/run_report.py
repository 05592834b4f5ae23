"""The end of a ``run_closed_loop.sh`` run: its verdict in one line, the metrics of what ran,
the bag (repaired when the recorder did not close it) and its report.

    python -m wmr_controller.tools.run_report RUN_DIR --status completed|failed|interrupted \
        plant_sim=0 ct_controller=0 ...
    python -m wmr_controller.tools.run_report RUN_DIR --when-ready FILE &   # started early

With ``--when-ready FILE`` it imports what the report needs (numpy, matplotlib: most of its
time) while the run goes on, then waits for FILE to appear: its lines are the status and the
NODE=EXIT_CODE items. It gives up if the process that started it is gone.

Node exit codes are as bash reports them (128 + N: killed by signal N). Exit 0 only for a run
that completed with every node ending cleanly and a readable bag; 130 when interrupted.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.process import exit_without_teardown
from wmr_controller.common.yaml_io import load_yaml
from wmr_controller.recording import bag_state
from wmr_controller.recording.bag_reader import BagReader, BagReadError
from wmr_controller.runtime.tick_stats import PLANT_LATENCY_LOGS
from wmr_controller.tools.cli import Parser, UsageError, option
from wmr_controller.tools.report import metrics_table

STATUSES = ("completed", "failed", "interrupted")
ERROR_LINE = re.compile(r"\[(?:ERROR|FATAL)\][^:]*\]: (.*)")
LOG_TAIL = 5


def describe_exit(code: int) -> str:
    if code == 0:
        return "ended cleanly"
    if code > 128:
        try:
            name = signal.Signals(code - 128).name
        except ValueError:
            name = f"signal {code - 128}"
        return f"was killed by {name}"
    return f"exited with {code}"


def last_error(log: Path) -> str | None:
    """The last ERROR/FATAL line a node logged (its one-line reason), or a traceback's end."""
    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        match = ERROR_LINE.search(line)
        if match:
            return match.group(1)
    if any(line.startswith("Traceback") for line in lines):
        return "Traceback: " + next((x for x in reversed(lines) if x.strip()), "")
    return next((x for x in reversed(lines) if x.strip() and not x.startswith("[")), None)


def tail(log: Path, n: int = LOG_TAIL) -> list[str]:
    try:
        return log.read_text(errors="replace").splitlines()[-n:]
    except OSError:
        return []


def stopped_note(stopped: list[str]) -> str:
    """What the verdict adds for nodes found stopped as the run ended (a stopped process can
    hold up the others: the one the plant waited for is then not always the stopped one)."""
    if not stopped:
        return ""
    verb = "was" if len(stopped) == 1 else "were"
    return f" ({', '.join(stopped)} {verb} stopped: SIGSTOP or a debugger)"


def verdict(
    run: Path, status: str, codes: dict[str, int], stopped: Sequence[str] = ()
) -> tuple[int, list[str]]:
    """(exit code, lines for the terminal); ``stopped``: the nodes found stopped at the end."""
    logs = run / "logs"
    out = []
    if status == "interrupted":
        return 130, ["run_closed_loop: interrupted: the metrics below cover what ran"]
    first = next(iter(codes), None)
    stopped = [n for n in stopped if n != first]  # (the first to end was not)
    note = stopped_note(stopped)
    if status == "failed" and first is not None:
        reason = last_error(logs / f"{first}.log") or "no reason in its log"
        if not re.search(r"t = \d", reason):
            reason += robot_time(run)
        out.append(f"run_closed_loop: {first} {describe_exit(codes[first])}: {reason}{note}")
        named = [n for n in codes if n != first and n in reason]
        named += [n for n in stopped if n not in named]
        for name in named or [n for n in codes if n != first and codes[n] > 128]:
            out.append(f"  {name} {describe_exit(codes[name])}; the end of its log:")
            out += [f"    {line}" for line in tail(logs / f"{name}.log")]
        return 1, out
    bad = {n: c for n, c in codes.items() if c != 0}
    if bad:
        for name, code in bad.items():
            reason = last_error(logs / f"{name}.log") or "no reason in its log"
            out.append(f"run_closed_loop: {name} {describe_exit(code)}: {reason}{note}")
            note = ""
        return 1, out
    return 0, out


def robot_time(run: Path) -> str:
    """`` (robot time t = X s)``: the last /clock of the bag, else the controller's last
    sample (from its metrics), else ''."""
    last = None
    if (run / "bag").exists():
        try:
            clocks = [m.log_time_ns for m in BagReader(run / "bag", lambda text: None)]
            last = max(clocks) / NS if clocks else None
        except BagReadError:
            last = None
    if last is None:
        try:
            last = json.loads((run / "controller_metrics.json").read_text())["last_sample_s"]
        except (OSError, ValueError, KeyError, TypeError):
            return ""
    return "" if last is None else f" (robot time t = {last:.3f} s)"


ZERO_TORQUE_CAUSE = re.compile(r"\]: (?:zero torque|waiting): (.*?)(?: \[\w+: \d+ so far\])?$")


def zero_torque_causes(log: Path) -> list[str]:
    """The distinct reasons the controller logged for its zero-torque samples (each cause is
    logged at least once, repeats are throttled), in the order it first gave them."""
    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        return []
    causes = []
    for line in lines:
        match = ZERO_TORQUE_CAUSE.search(line)
        if match and match.group(1) not in causes:
            causes.append(match.group(1))
    return causes


def controller_metrics(run: Path) -> list[str]:
    path = run / "controller_metrics.json"
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return ["controller: no metrics (it did not write controller_metrics.json)"]
    lines = [
        f"controller: {data['samples']} samples, {data['zero_torque_samples']} with zero torque"
    ]
    causes = zero_torque_causes(run / "logs" / "ct_controller.log")
    if data["zero_torque_samples"] and causes:
        lines[0] += f" (why, from its log: {'; '.join(causes)})"
    skipped = (data.get("timing") or {}).get("missed_ticks", 0)
    if skipped:
        lines[0] += (
            f"; {skipped} sample instants skipped: its timer ran too late for them"
            " (a loaded machine; a lockstep run waits instead)"
        )
    window = data.get("metrics_window", "")
    lines.append(f"tracking error at the controller's samples{window}:")
    lines.append(
        metrics_table(data["metrics"])
        if data.get("metrics")
        else "(no sample from then on: the run ended before)"
    )
    return lines


def plant_latency(run: Path) -> list[str]:
    """The plant's latency lines from its log (lockstep: the round trip /odom to command;
    realtime: the commands' age on arrival): the last of each kind it logged."""
    try:
        log = (run / "logs" / "plant_sim.log").read_text(errors="replace")
    except OSError:
        return []
    out = []
    for kind in PLANT_LATENCY_LOGS:
        said = [line[line.index(kind) :] for line in log.splitlines() if kind in line]
        out += [f"plant_sim: {said[-1]}"] if said else []
    return out


def metrics_from(run: Path) -> float:
    try:
        params = load_yaml(run / "params.yaml", "params")
        return float(params["ct_controller"]["ros__parameters"].get("metrics_from", 0.0))
    except (ConfigError, KeyError, TypeError, ValueError):
        return 0.0


def finish_bag(run: Path, codes: dict[str, int]) -> tuple[int, list[str]]:
    """Repair the bag if the recorder did not close it, then report it."""
    bag = run / "bag"
    if not bag.exists():
        return 0, []
    out, rc = [], 0
    if codes.get("recorder", 0) != 0 or not (bag / "metadata.yaml").exists():
        repair = subprocess.run(
            [sys.executable, "-m", "wmr_controller.tools.bag_reindex", str(bag)],
            capture_output=True,
            text=True,
        )
        if repair.returncode == 0:
            out.append("run_closed_loop: the recorder did not close the bag: repaired it")
        else:
            out.append(f"run_closed_loop: bag not repaired: {repair.stderr.strip()}")
            rc = 1
    report_rc, lines = bag_report_here(
        [str(bag), "--output", str(run / "report"), "--metrics-from", str(metrics_from(run)),
         "--allow-partial"]
    )  # fmt: skip
    missing = bag_holds_every_error(run) + bag_not_sound(run) if report_rc == 0 else []
    return rc or (1 if report_rc or missing else 0), out + lines + missing


def bag_not_sound(run: Path) -> list[str]:
    """One line when bag_report found the bag cut, contaminated or truncated (its verdict,
    recording/bag_state.py): the run's numbers are then not the whole story."""
    try:
        report = json.loads((run / "report" / "metrics.json").read_text())
    except (OSError, ValueError):
        return []
    verdict, reason = report.get("verdict"), report.get("verdict_reason", "")
    if verdict is None or verdict in bag_state.USABLE:
        return []
    return [f"run_closed_loop: the bag is {verdict}" + (f": {reason}" if reason else "")]


def bag_holds_every_error(run: Path) -> list[str]:
    """The bag's table is at the controller's samples that ran the law (each publishes one
    /tracking_error), so it counts the controller's samples less its zero-torque ones; a
    shortfall is messages lost on the way to the recorder (a publisher that had not matched
    it yet): one line, else none."""
    try:
        controller = json.loads((run / "controller_metrics.json").read_text())
        bag = json.loads((run / "report" / "metrics.json").read_text())
        expected = controller["samples"] - controller["zero_torque_samples"]
        held = bag["samples"]
    except (OSError, ValueError, KeyError, TypeError):
        return []  # no table on one side: said by the reports themselves
    if held == expected:
        return []
    return [
        f"run_closed_loop: the bag holds the tracking errors of {held} of the controller's "
        f"{expected} samples that ran the law: /tracking_error messages missing from the bag"
    ]


def bag_report_here(argv: list[str]) -> tuple[int, list[str]]:
    """bag_report in this process (its imports paid once): (exit code, its output lines)."""
    from wmr_controller.tools import bag_report  # noqa: PLC0415

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = bag_report.main(argv)
        except SystemExit as exc:  # argparse
            rc = exc.code if isinstance(exc.code, int) else 1
    return rc, out.getvalue().rstrip().splitlines() + err.getvalue().rstrip().splitlines()


def wait_for_run(path: Path, poll: float = 0.02) -> list[str] | None:
    """--when-ready: import the report's modules, then wait for ``path`` (written when the run
    ended) and return its lines; None when the process that started us is gone."""
    from wmr_controller.tools import bag_report, plots  # noqa: F401, PLC0415

    plots._pyplot()  # matplotlib with its Agg backend: the bulk of the report's imports
    parent = os.getppid()
    while not path.exists():
        if os.getppid() != parent:
            return None
        time.sleep(poll)
    return path.read_text().split()


def parse_codes(items: list[str]) -> tuple[dict[str, int], list[str]]:
    """``NODE=CODE`` items (``NODE=CODE:stopped``: found stopped as the run ended), in order:
    ({node: code}, [stopped nodes]); a code that is not a number counts as 1."""
    codes, stopped = {}, []
    for item in items:
        name, _, code = item.partition("=")
        code, _, state = code.partition(":")
        codes[name] = int(code) if code.lstrip("-").isdigit() else 1
        if state == "stopped":
            stopped.append(name)
    return codes, stopped


def build_parser() -> Parser:
    parser = Parser(
        "run_report",
        "The end of a scripts/run_closed_loop.sh run: the verdict in one line (which node "
        "ended the run, with what code, at what robot time, and the tail of its log), the "
        "controller's metrics, and the bag closed (bag_reindex when the recorder did not close "
        "it) and reported. Exit 0 only for a completed run with a sound bag.",
        examples=(
            "python -m wmr_controller.tools.run_report runs/closed_loop/latest --status completed "
            "plant_sim=0 ct_controller=0",
        ),
    )
    parser.add_argument("run", type=Path, help="the run's folder")
    option(parser, "--status", choices=STATUSES,
           help="how the script saw the run end (required unless --when-ready)")  # fmt: skip
    option(parser, "--when-ready", type=Path, metavar="FILE",
           help="import the report's modules now, then wait for FILE (the status and the "
           "NODE=EXIT_CODE items, one a line; written when the run ended) and report; gives up "
           "when the process that started it is gone")  # fmt: skip
    parser.add_argument("codes", nargs="*",
                        help="NODE=EXIT_CODE, the first node to end first; NODE=EXIT_CODE:stopped "
                        "for one found stopped (SIGSTOP) as the run ended")  # fmt: skip
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_intermixed_args(argv)
        if args.when_ready is None and args.status is None:
            parser.error("--status is required")
    except UsageError as exc:
        print(f"run_report: {exc}", file=sys.stderr)
        return 2
    if args.when_ready is not None:
        lines = wait_for_run(args.when_ready)
        if not lines or lines[0] not in STATUSES:
            return 1  # the run's script is gone (or wrote nonsense): nothing to report to
        args.status, args.codes = lines[0], lines[1:]
        if args.run.is_symlink():  # run_closed_loop's link to the run's folder: name the folder
            args.run = args.run.parent / os.readlink(args.run)  # (a relative target: from there)
    codes, stopped = parse_codes(args.codes)
    bag_rc, bag_lines = finish_bag(args.run, codes)  # first: the verdict reads the bag's time
    rc, lines = verdict(args.run, args.status, codes, stopped)
    if lines:
        print("\n".join(lines), file=sys.stderr if rc else sys.stdout)
    print("\n".join(controller_metrics(args.run) + plant_latency(args.run)))
    if bag_lines:
        print("\n".join(bag_lines))
    return rc or bag_rc


if __name__ == "__main__":
    # the last step of every run: its plots are written and closed, its forked copies waited
    # for; the interpreter's teardown of matplotlib and numpy would add 0.15-0.25 s
    exit_without_teardown(main())
