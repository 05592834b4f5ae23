"""``bag_report``: a recorded run in, metrics JSON and the paper-style plots out.

    ros2 run wmr_controller bag_report runs/closed_loop/bag --output runs/closed_loop/report

Reads /odom (the actual q) and /tracking_error (e, de, tau3 per sample, stamped with the
sample instant); the desired q_d = q + e at each sample. The metrics are the ones
``experiment`` prints for an offline run (max |e|, RMS, ISE, min..max per axis).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message

from wmr_controller.nodes.messages import quaternion_to_yaw, stamp_to_ns
from wmr_controller.recording.bag_reader import BagReader, BagReadError
from wmr_controller.sim.metrics import tracking_metrics
from wmr_controller.tools.cli import Parser, option, parse
from wmr_controller.tools.plots import write_plots
from wmr_controller.tools.report import metrics_table, write_metrics_json

ODOM, ERROR, COMMANDS = "/odom", "/tracking_error", "/wheel_effort_controller/commands"


class RunData:
    """Per-sample arrays of a recorded closed-loop run."""

    def __init__(self, t, q, error, tau3, commands, warnings):
        self.t, self.q, self.error, self.tau3 = t, q, error, tau3
        self.commands = commands
        self.warnings = warnings
        self.lockstep = True  # each sample's q is the odometry it answered (exact q_d)

    @property
    def q_d(self):
        return self.q + self.error


def read_run(bag_path, odom_topic=ODOM, error_topic=ERROR) -> RunData:
    from nav_msgs.msg import Odometry  # noqa: PLC0415
    from sensor_msgs.msg import JointState  # noqa: PLC0415
    from std_msgs.msg import Float64MultiArray  # noqa: PLC0415

    warnings: list[str] = []
    reader = BagReader(bag_path, on_warning=warnings.append)
    poses, errors, commands = {}, {}, []
    undecodable: dict[str, int] = {}
    types = {odom_topic: Odometry, error_topic: JointState, COMMANDS: Float64MultiArray}
    for m in reader:
        if m.topic not in types:
            continue
        try:
            msg = deserialize_message(m.data, types[m.topic])
        except RuntimeError:  # rclpy's RMWError: bytes that are not a CDR message of the type
            undecodable[m.topic] = undecodable.get(m.topic, 0) + 1
            continue
        if m.topic == odom_topic:
            yaw = quaternion_to_yaw(msg.pose.pose.orientation)
            p = msg.pose.pose.position
            if yaw is not None:
                poses[stamp_to_ns(msg.header.stamp)] = (p.x, p.y, yaw)
        elif m.topic == error_topic:
            if len(msg.position) == 3 and len(msg.effort) == 3:
                errors[stamp_to_ns(msg.header.stamp)] = (list(msg.position), list(msg.effort))
        else:
            commands.append((m.log_time_ns, list(msg.data)))
    warnings += [f"{topic}: skipped {n} undecodable messages" for topic, n in undecodable.items()]
    if not errors or not poses:
        missing = error_topic if not errors else odom_topic
        why = f" ({warnings[0]})" if warnings else ""
        raise BagReadError(f"{bag_path}: no {missing} message{why}")
    stamps = sorted(errors)
    exact = set(stamps) <= set(poses)  # lockstep: each sample answers one odometry stamp
    if exact:
        q = np.array([poses[s] for s in stamps])
    else:  # realtime: a sample used the latest odometry before it (what had arrived)
        odom_t = np.array(sorted(poses))
        k = np.searchsorted(odom_t, stamps, side="right") - 1
        keep = k >= 0
        stamps = [s for s, ok in zip(stamps, keep, strict=True) if ok]
        if not stamps:
            raise BagReadError(f"{bag_path}: no {error_topic} after the first {odom_topic}")
        q = np.array([poses[odom_t[i]] for i in k[keep]])
    t = (np.array(stamps) - stamps[0]) / 1e9
    error = np.array([errors[s][0] for s in stamps])
    tau3 = np.array([errors[s][1] for s in stamps])
    run = RunData(t, q, error, tau3, commands, warnings)
    run.lockstep = exact
    return run


def build_parser() -> Parser:
    parser = Parser(
        "bag_report",
        "A recorded closed-loop run in (the recorder's bag: /odom and /tracking_error), the "
        "tracking-error table, metrics.json and the three paper-style PNG plots out, as "
        "experiment writes them for an offline run.",
        examples=(
            "bag_report runs/closed_loop/bag",
            "bag_report runs/closed_loop/bag --output runs/closed_loop/report --no-plots",
        ),
    )
    parser.add_argument("bag", help="bag folder (or .mcap file) written by the recorder")
    option(parser, "--output", type=Path, metavar="DIR", default_text="<bag>/report",
           help="folder for metrics.json and the PNGs")  # fmt: skip
    option(parser, "--no-plots", action="store_true", help="write no PNG plots")
    return parser


def main(argv=None) -> int:
    args = parse(build_parser(), argv)
    if args is None:
        return 2
    output = args.output or Path(args.bag) / "report"
    try:
        run = read_run(args.bag)
        metrics = tracking_metrics(run.t, run.error)
        write_metrics_json(
            output / "metrics.json",
            {
                "bag": str(args.bag),
                "samples": len(run.t),
                "duration": float(run.t[-1]),
                "metrics": metrics,
                "lockstep": run.lockstep,
                "reader_warnings": run.warnings,
            },
        )
        plots = (
            []
            if args.no_plots
            else write_plots(run.t, run.q, run.q_d, run.error, output, Path(args.bag).name)
        )
    except (BagReadError, OSError, ValueError) as exc:
        print(f"bag_report: {exc}", file=sys.stderr)
        return 2
    for w in run.warnings:
        print(f"bag_report: warning: {w}", file=sys.stderr)
    print(f"bag {args.bag}: {len(run.t)} samples over {run.t[-1]:.2f} s")
    title = "tracking error from the bag, at the controller's samples (/tracking_error):"
    print(metrics_table(metrics, title))
    if not run.lockstep:
        print("(realtime run: the plots take q as the last odometry before each sample)")
    print(f"wrote {output / 'metrics.json'}" + "".join(f"\nwrote {p}" for p in plots))
    return 0


if __name__ == "__main__":
    sys.exit(main())
