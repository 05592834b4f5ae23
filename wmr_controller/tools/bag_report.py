"""``bag_report``: a recorded run in, metrics JSON and the paper-style plots out.

    ros2 run wmr_controller bag_report runs/closed_loop/latest/bag --output /tmp/report

Reads /tracking_error (e, de, tau3 per controller sample, stamped with the sample instant)
and /odom (the actual q): each sample is paired with the odometry it was computed from (the
last /odom at or before its stamp), so the desired q_d = q + e. The metrics are those of
``experiment`` and of the controller: at the controller's samples, from ``--metrics-from`` s
after the first (sim.metrics.tracking_metrics).

It prints the bag's verdict (recording/bag_state.py) and refuses, exit 2 with one line, a bag
that is truncated, cut, contaminated or still being recorded, unless ``--allow-partial``.
The plots are titled with the run's scenario and folder (the bag's custom_data).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from wmr_controller.common.angles import quaternion_yaw
from wmr_controller.common.constants import NS
from wmr_controller.recording import bag_state
from wmr_controller.recording.bag_metadata import read_metadata_file
from wmr_controller.recording.bag_reader import BagReader, BagReadError
from wmr_controller.sim.metrics import tracking_metrics
from wmr_controller.tools.cli import Parser, option, parse
from wmr_controller.tools.plots import write_plots
from wmr_controller.tools.report import metrics_table, write_metrics_json
from wmr_controller.wire.cdr import CdrError, read_command, read_joint_state, read_odometry

ODOM, ERROR, COMMANDS = "/odom", "/tracking_error", "/wheel_effort_controller/commands"
PLOT_PROCESSES = min(2, os.cpu_count() or 1)  # the plots rendered side by side (plots.py)


class RunData:
    """Per-sample arrays of a recorded closed-loop run."""

    def __init__(self, t, q, error, tau3, commands, warnings, incomplete=()):
        self.t, self.q, self.error, self.tau3 = t, q, error, tau3
        self.commands = commands
        self.warnings = warnings
        self.incomplete = list(incomplete)  # the reader's warnings about files cut short
        self.lockstep = True  # each sample's q is the odometry it answered (exact q_d)

    @property
    def q_d(self):
        return self.q + self.error


def read_run(bag_path, odom_topic=ODOM, error_topic=ERROR) -> RunData:
    warnings: list[str] = []
    reader = BagReader(bag_path, on_warning=warnings.append)
    poses, errors, commands = {}, [], []  # every sample kept, even two at one stamp (fast)
    undecodable: dict[str, int] = {}
    readers = {odom_topic: read_odometry, error_topic: read_joint_state, COMMANDS: read_command}
    for m in reader:
        if m.topic not in readers:
            continue
        try:
            msg = readers[m.topic](m.data)
        except CdrError:  # bytes that are not a CDR message of the type
            undecodable[m.topic] = undecodable.get(m.topic, 0) + 1
            continue
        if m.topic == odom_topic:
            stamp, position, orientation, _, _ = msg
            yaw = quaternion_yaw(*orientation)
            if yaw is not None:
                poses[stamp] = (position[0], position[1], yaw)
        elif m.topic == error_topic:
            stamp, _, _, position, _, effort = msg
            if len(position) == 3 and len(effort) == 3:
                errors.append((stamp, list(position), list(effort)))
        else:
            commands.append((m.log_time_ns, list(msg[1])))
    warnings += [f"{topic}: skipped {n} undecodable messages" for topic, n in undecodable.items()]
    errors.sort(key=lambda sample: sample[0])  # stable: samples in the order they came
    stamps, odom_stamps = [s for s, _, _ in errors], sorted(poses)
    used = pair_with_odometry(stamps, odom_stamps)
    kept = [(e, o) for e, o in zip(errors, used, strict=True) if o is not None]
    if not kept:
        why = f" ({warnings[0]})" if warnings else ""
        absent = [name for name, held in ((odom_topic, poses), (error_topic, errors)) if not held]
        if absent:
            raise BagReadError(f"{bag_path}: the bag holds no {' and no '.join(absent)}{why}")
        raise BagReadError(
            f"{bag_path}: no {error_topic} sample has an {odom_topic} at or before it{why}"
        )
    t = (np.array([e[0] for e, _ in kept]) - kept[0][0][0]) / NS
    q = np.array([poses[o] for _, o in kept])
    error = np.array([e[1] for e, _ in kept])
    tau3 = np.array([e[2] for e, _ in kept])
    run = RunData(t, q, error, tau3, commands, warnings, reader.incomplete)
    run.lockstep = all(o == e[0] for e, o in kept)  # each sample answered its own odometry
    return run


def build_parser() -> Parser:
    parser = Parser(
        "bag_report",
        "A recorded closed-loop run in (the recorder's bag: /odom and /tracking_error), the "
        "tracking-error table, metrics.json and the three paper-style PNG plots out, as "
        "experiment writes them for an offline run.",
        examples=(
            "bag_report runs/closed_loop/latest/bag",
            "bag_report runs/closed_loop/latest/bag --output /tmp/report --no-plots",
        ),
    )
    parser.add_argument("bag", help="bag folder (or .mcap file) written by the recorder")
    option(parser, "--output", type=Path, metavar="DIR", default_text="<bag>/report",
           help="folder for metrics.json and the PNGs")  # fmt: skip
    option(parser, "--metrics-from", type=float, metavar="S", default=0.0,
           unit="s", help="metrics from this long after the first sample "
                "(the scenario's metrics_from)")  # fmt: skip
    option(parser, "--no-plots", action="store_true", help="write no PNG plots")
    option(parser, "--allow-partial", action="store_true",
           help="report a bag that is truncated, cut, contaminated or being recorded "
           "(its verdict is printed) instead of refusing it")  # fmt: skip
    return parser


def run_title(bag) -> str:
    """The plots' title: the run's scenario (the recorder's custom_data) and its folder (the
    one holding the bag folder run_closed_loop writes as ``bag``)."""
    bag = Path(bag).resolve()
    folder = bag if bag.is_dir() else bag.parent
    run = folder.parent.name if folder.name == "bag" else folder.name
    try:
        custom = read_metadata_file(folder).get("custom_data") or {}
    except (ValueError, OSError):
        custom = {}
    scenario = str(custom.get("scenario", "")) if isinstance(custom, dict) else ""
    scenario = Path(scenario).name.removesuffix(".yaml")  # as run_closed_loop was given it
    return f"{scenario} (run {run})" if scenario else f"(run {run})"


def pair_with_odometry(sample_stamps, odom_stamps) -> list:
    """For each controller sample (its /tracking_error stamp), the stamp of the odometry it
    was computed from: the last /odom stamped at or before it (in lockstep the one stamped at
    it; in realtime and fast the latest the controller had). None when there is none."""
    positions = np.searchsorted(np.asarray(odom_stamps, dtype=np.int64), sample_stamps, "right")
    return [odom_stamps[i - 1] if i > 0 else None for i in positions.tolist()]


def main(argv=None) -> int:
    args = parse(build_parser(), argv)
    if args is None:
        return 2
    output = args.output or Path(args.bag) / "report"
    try:
        bag_state.require_usable(
            bag_state.condition(args.bag), args.bag, args.allow_partial
        )  # what the bag says of itself...
        run = read_run(args.bag)
        condition = bag_state.require_usable(
            bag_state.condition(args.bag, run.incomplete), args.bag, args.allow_partial
        )  # ...and reads
        if not 0.0 <= args.metrics_from < float("inf"):
            raise ValueError(f"--metrics-from: must be >= 0 and finite, got {args.metrics_from}")
        metrics = tracking_metrics(run.t, run.error, args.metrics_from)
        write_metrics_json(
            output / "metrics.json",
            {
                "bag": str(args.bag),
                "samples": len(run.t),
                "metrics_from": args.metrics_from,
                "duration": float(run.t[-1]),
                "metrics": metrics,
                "lockstep": run.lockstep,
                "verdict": condition.state,
                "verdict_reason": condition.reason,
                "reader_warnings": run.warnings,
            },
        )
        plots = (
            []
            if args.no_plots
            else write_plots(
                run.t, run.q, run.q_d, run.error, output, run_title(args.bag), PLOT_PROCESSES
            )
        )
    except (BagReadError, OSError, ValueError) as exc:
        print(f"bag_report: {exc}", file=sys.stderr)
        return 2
    for w in run.warnings:
        print(f"bag_report: warning: {w}", file=sys.stderr)
    print(f"bag {args.bag}: {len(run.t)} samples over {run.t[-1]:.2f} s; {condition.line()}")
    title = (
        "tracking error from the bag, at the controller's samples (/tracking_error), from "
        f"{args.metrics_from:g} s after the first:"
    )
    print(
        metrics_table(metrics, title)
        if metrics
        else "(no sample from then on: the run ended before)"
    )
    if not run.lockstep:
        print("(realtime run: the plots take q as the last odometry before each sample)")
    print(f"wrote {output / 'metrics.json'}" + "".join(f"\nwrote {p}" for p in plots))
    return 0


if __name__ == "__main__":
    sys.exit(main())
