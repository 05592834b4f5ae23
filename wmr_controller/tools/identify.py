"""``identify``: the robot's dynamics from a bag, as a robot file the controller loads.

    identify runs/closed_loop/latest/bag --output runs/identify/mine
    identify BAG --fix mass=195 --robot config/bearcat_iii.yaml

Reads the wheel efforts (sensor_msgs/JointState on /joint_states, the two wheel joints by
name) and the body twist (nav_msgs/Odometry on /odom: forward speed v = twist.linear.x, yaw
rate omega = twist.angular.z), fits theta = [m_v, m d, c, I_w] of the reduced dynamics
(model/identification.py: integrated regressors, no differentiated data), checks the fit on
the last ``--validation`` part of the recording it did not use, and writes:

- identification.json: theta, standard errors, condition, the physical parameters, and the
  one-step and free-run prediction errors of the identified and of the nominal model;
- robot.yaml: a robot parameter file in the format of config/bearcat_iii.yaml (``/**:
  ros__parameters: robot:``), geometry and torque limit from ``--robot``, one of the wheel
  inertia or the mass fixed (``--fix``: theta does not tell them apart);
- accelerations.png: measured against predicted accelerations on the validation part.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import yaml

from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError, WmrError
from wmr_controller.common.topics import JOINT_STATES, ODOM
from wmr_controller.model import identification as ident
from wmr_controller.model.dynamics import ROBOT_PARAMETERS, DiffDriveModel
from wmr_controller.model.robot_file import DEFAULT_ROBOT_FILE, robot_from_parameter_file
from wmr_controller.recording.bag_reader import BagReader
from wmr_controller.tools.cli import Parser, option, parse
from wmr_controller.wire.cdr import CdrError, read_joint_state, read_odometry

DEFAULT_OUTPUT = Path("runs") / "identify"


def read_samples(bag, joint_topic, odom_topic, left, right, warnings) -> ident.Samples:
    """Samples at the odometry's stamps; each takes the wheel efforts stamped at or before it
    (the same stamp in a plant_sim recording)."""
    efforts: dict[int, tuple[float, float]] = {}
    odom: dict[int, tuple[float, float]] = {}
    bad = {joint_topic: 0, odom_topic: 0}
    with BagReader(bag, on_warning=warnings.append) as reader:
        for m in reader:
            if m.topic == joint_topic:
                try:
                    stamp, _, names, _, _, effort = read_joint_state(m.data)
                    efforts[stamp] = (effort[names.index(left)], effort[names.index(right)])
                except (CdrError, ValueError, IndexError):
                    bad[joint_topic] += 1
            elif m.topic == odom_topic:
                try:
                    stamp, _, _, linear, angular = read_odometry(m.data)
                    odom[stamp] = (linear[0], angular[2])
                except CdrError:
                    bad[odom_topic] += 1
    warnings += [f"{topic}: skipped {n} messages" for topic, n in bad.items() if n]
    for topic, found in ((joint_topic, efforts), (odom_topic, odom)):
        if not found:
            raise ConfigError(
                f"{bag}: no usable {topic} message (joints {left!r} and {right!r} with efforts "
                "on the joint states; a twist on the odometry)"
            )
    effort_stamps = np.array(sorted(efforts), dtype=np.int64)
    stamps = np.array(sorted(odom), dtype=np.int64)
    stamps = stamps[stamps >= effort_stamps[0]]
    at = effort_stamps[np.searchsorted(effort_stamps, stamps, "right") - 1]
    tau = np.array([efforts[int(s)] for s in at]).reshape(-1, 2)
    twist = np.array([odom[int(s)] for s in stamps]).reshape(-1, 2)
    t = (stamps - stamps[0]) / NS if len(stamps) else np.zeros(0)
    return ident.Samples(t, twist[:, 0], twist[:, 1], tau[:, 0], tau[:, 1])


def robot_file_text(robot, source: str) -> str:
    """A robot parameter file as config/bearcat_iii.yaml lays it out."""
    values = {name: float(getattr(robot, name)) for name in ROBOT_PARAMETERS}
    head = f"# Identified by `identify` from {source}: see identification.json beside it.\n"
    return head + yaml.safe_dump({"/**": {"ros__parameters": {"robot": values}}}, sort_keys=False)


def build_parser() -> Parser:
    parser = Parser(
        "identify",
        "Identify the reduced dynamics of the robot (theta = [m_v, m d, c, I_w]) from a bag "
        "with wheel efforts and odometry, validate the fit on data it did not use, and write "
        "the robot parameter file ct_controller and scenarios load.",
        examples=(
            "identify runs/closed_loop/latest/bag",
            "identify BAG --fix mass=195 --output runs/identify/heavy",
            "identify BAG --joint-states /robot/joint_states --left-joint wl --right-joint wr",
        ),
        notes="Record the excitation reference (config/identification/excitation.yaml; "
        "docs/controllers.md, 'Know the robot') for at least 30 s.",
    )
    parser.add_argument("bag", help="bag folder (or .mcap file) with joint states and odometry")
    option(parser, "--output", type=Path, metavar="DIR", default_text="runs/identify/<bag name>",
           help="folder for identification.json, robot.yaml and accelerations.png")  # fmt: skip
    option(parser, "--force", action="store_true", help="write into an existing --output folder")
    option(parser, "--robot", type=Path, metavar="FILE", default=DEFAULT_ROBOT_FILE,
           help="robot file: the geometry, the torque limit, the nominal model")  # fmt: skip
    option(parser, "--fix", metavar="NAME=VALUE", default_text="wheel_inertia of --robot",
           help="what theta leaves free: wheel_inertia=J [kg m^2] or mass=m [kg]")  # fmt: skip
    option(parser, "--joint-states", metavar="TOPIC", default=JOINT_STATES,
           help="sensor_msgs/JointState topic with the wheel efforts")  # fmt: skip
    option(parser, "--odom", metavar="TOPIC", default=ODOM, help="nav_msgs/Odometry topic")
    option(parser, "--left-joint", metavar="NAME", default="left_wheel_joint",
           help="joint name of the left wheel")  # fmt: skip
    option(parser, "--right-joint", metavar="NAME", default="right_wheel_joint",
           help="joint name of the right wheel")  # fmt: skip
    option(parser, "--efforts", choices=ident.EFFORT_HOLDS, default="held",
           help="held: each effort is the torque applied up to its stamp (plant_sim, a "
                "zero-order hold); sampled: an instantaneous measurement")  # fmt: skip
    option(parser, "--window", type=float, metavar="S", unit="s", range="> 0", default=1.0,
           help="length of each integration window")  # fmt: skip
    option(parser, "--skip", type=float, metavar="S", unit="s", range=">= 0", default=0.0,
           help="leave out the first seconds (a start-up transient)")  # fmt: skip
    option(parser, "--validation", type=float, metavar="FRACTION", range="[0, 0.8]",
           default=0.3, help="last part of the recording kept for validation")  # fmt: skip
    option(parser, "--no-plots", action="store_true", help="write no PNG plot")
    return parser


def parse_fix(text: str | None, nominal) -> tuple[str, float]:
    if text is None:
        return "wheel_inertia", nominal.wheel_inertia
    name, sep, value = text.partition("=")
    if not sep or name not in ident.FIXABLE:
        raise ConfigError(f"--fix: expected wheel_inertia=VALUE or mass=VALUE, got {text!r}")
    try:
        return name, float(value)
    except ValueError:
        raise ConfigError(f"--fix: {value!r} is not a number") from None


def check_output(folder: Path, force: bool) -> None:
    """Before any work: refuse an existing non-empty folder without --force."""
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"--output: {folder} exists and is not a folder")
    if folder.is_dir() and any(folder.iterdir()) and not force:
        raise ConfigError(f"--output: {folder} is not empty (use --force to write into it)")


def main(argv=None) -> int:
    args = parse(build_parser(), argv)
    if args is None:
        return 2
    warnings: list[str] = []
    output = args.output or DEFAULT_OUTPUT / Path(args.bag).resolve().name
    try:
        for name, value, ok in (
            ("--window", args.window, 0.0 < args.window < 1e4),
            ("--skip", args.skip, 0.0 <= args.skip < 1e7),
            ("--validation", args.validation, 0.0 <= args.validation <= 0.8),
        ):
            if not ok:
                raise ConfigError(f"{name}: out of range, got {value!r} (see --help)")
        nominal = robot_from_parameter_file(args.robot, "--robot")
        fixed, value = parse_fix(args.fix, nominal)
        check_output(output, args.force)
        samples = read_samples(
            args.bag, args.joint_states, args.odom, args.left_joint, args.right_joint, warnings
        )
        start = int(np.searchsorted(samples.t, args.skip))
        split = start + int(round((len(samples) - start) * (1.0 - args.validation)))
        fit_part = samples.part(start, split)
        r, b = nominal.wheel_radius, 0.5 * nominal.wheel_separation
        result = ident.identify(fit_part, r, b, args.window, args.efforts)
        robot = ident.physical_parameters(result.theta, nominal, fixed, value)
        report = {
            "bag": str(args.bag),
            "samples": {"fit": len(fit_part), "validation": len(samples) - split},
            "window_s": args.window,
            "efforts": args.efforts,
            **result.as_dict(),
            "nominal_theta": dict(
                zip(ident.THETA_NAMES, map(float, ident.reduced_parameters(nominal)), strict=True)
            ),
            "fixed": {fixed: value},
            "robot": {n: float(getattr(robot, n)) for n in ROBOT_PARAMETERS},
            "warnings": warnings,
        }
        plots = []
        if len(samples) - split >= 3:
            check = samples.part(split, len(samples))
            identified_model = DiffDriveModel(robot)
            report["validation"] = {
                "identified": ident.prediction_errors(identified_model, check, args.efforts),
                "nominal": ident.prediction_errors(DiffDriveModel(nominal), check, args.efforts),
            }
            if not args.no_plots:
                plots.append(write_plot(output, identified_model, check, args.efforts))
        output.mkdir(parents=True, exist_ok=True)
        (output / "identification.json").write_text(json.dumps(report, indent=2) + "\n")
        (output / "robot.yaml").write_text(robot_file_text(robot, str(args.bag)))
    except (WmrError, OSError) as exc:
        print(f"identify: {exc}", file=sys.stderr)
        return 2
    for w in warnings:
        print(f"identify: warning: {w}", file=sys.stderr)
    print_summary(result, report, output, plots)
    return 0


def print_summary(result, report, output: Path, plots) -> None:
    print(
        f"identify: {report['samples']['fit']} samples in {result.windows} windows of "
        f"{report['window_s']:g} s; condition {result.condition:.1f}"
    )
    nominal = report["nominal_theta"]
    for name, unit, theta, se in zip(
        ident.THETA_NAMES, ident.THETA_UNITS, result.theta, result.standard_error, strict=True
    ):
        print(f"  {name:<24} {theta:12.5g} +- {se:.2g} {unit:<10} (nominal {nominal[name]:.5g})")
    if "validation" in report:
        for which in ("identified", "nominal"):
            errors = report["validation"][which]
            print(
                f"  validation, {which} model: one step v {errors['one_step']['v']:.3g} m/s, "
                f"omega {errors['one_step']['omega']:.3g} rad/s; free run v "
                f"{errors['free_run']['v']:.3g} m/s, omega {errors['free_run']['omega']:.3g} rad/s"
            )
    written = [output / "identification.json", output / "robot.yaml", *plots]
    print("\n".join(f"wrote {p}" for p in written))


def write_plot(output: Path, model, samples, hold) -> Path:
    import matplotlib.pyplot as plt  # noqa: PLC0415 - only when plotting

    measured, predicted = ident.accelerations(model, samples, hold)
    t = samples.t[1:]
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    for ax, k, label in ((axes[0], 0, "dv/dt [m/s^2]"), (axes[1], 1, "domega/dt [rad/s^2]")):
        ax.plot(t, measured[:, k], lw=0.8, label="measured (speed differences)")
        ax.plot(t, predicted[:, k], lw=0.8, label="identified model")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("Accelerations on the validation part")
    axes[1].set_xlabel("t [s]")
    output.mkdir(parents=True, exist_ok=True)
    path = output / "accelerations.png"
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


if __name__ == "__main__":
    sys.exit(main())
