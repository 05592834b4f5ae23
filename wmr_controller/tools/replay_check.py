"""``replay_check``: re-run ct_controller on a lockstep recording and compare its torques.

    replay_check runs/closed_loop/latest/bag                      # same gains: same torques?
    replay_check runs/closed_loop/latest/bag --set gains.y.p:=5.0 # what a gain change would do

A fresh ct_controller (its parameters from the run's params.yaml next to the bag, or
``--params-file``, with ``--set`` overrides checked against its parameter spec) gets the
recording's /clock, odometry and reference windows sample by sample, as plant_sim and
path_publisher give them in lockstep: the odometry of sample t_k goes out once the answer to
t_(k-1) came back, then the windows recorded up to t_k. Each
answer (the command labelled ``ct_controller@<t_k ns>``) is compared with the recorded
command of the same sample. The speed of the replay therefore cannot change the verdict.
Exit 0: equal within ``--tolerance``; 1: they differ (where and by how much is printed);
2: bad input, including a bag that is not a lockstep recording (a realtime run's commands
answer the controller's timer, whose phase the bag does not hold) and, unless
``--allow-partial``, a bag that is truncated, cut, contaminated or still being recorded (its
verdict, recording/bag_state.py).
"""

from __future__ import annotations

import contextlib
import math
import os
import random
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from wmr_controller.common import topics
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import number
from wmr_controller.common.topics import parse_command_label
from wmr_controller.common.yaml_io import load_yaml, safe_load
from wmr_controller.nodes.main import make_executor
from wmr_controller.nodes.messages import ns_to_stamp, stamp_to_ns
from wmr_controller.nodes.qos import contract_qos, matched_both_ways
from wmr_controller.recording import bag_state
from wmr_controller.recording.bag_reader import BagReader, BagReadError
from wmr_controller.recording.errors import PartialBagError
from wmr_controller.runtime.controller_params import controller_spec
from wmr_controller.tools.cli import Parser, option, parse

COMMANDS, ODOM = topics.WHEEL_COMMANDS, topics.ODOM
REFERENCE, CLOCK = topics.DESIRED_TRAJECTORY, topics.CLOCK
# what a replay is: the controller answers each odometry sample on the replayed /clock
FORCED = {"trigger": "odom", "use_sim_time": True, "lockstep.participate": False}
FORCED_TOO = {"metrics_file": ""}  # the replay writes no metrics over the run's


class NotLockstepError(ConfigError):
    """A bag whose commands do not answer its odometry samples."""


@dataclass
class Recording:
    """What a replay needs of a bag, in recording order."""

    odometry: list = field(default_factory=list)  # (stamp ns, raw CDR)
    references: list = field(default_factory=list)  # (log time ns, raw CDR)
    commands: dict = field(default_factory=dict)  # sample ns -> (left, right) [N m]
    unlabelled: int = 0  # commands without a sample label
    incomplete: list = field(default_factory=list)  # the reader's warnings: files cut short

    @property
    def samples(self) -> list[int]:
        """The odometry stamps the recorded controller answered, in order."""
        return [s for s, _ in self.odometry if s in self.commands]


def read_recording(bag: Path) -> Recording:
    """The bag's odometry, reference windows and labelled commands; NotLockstepError when its
    commands do not answer its odometry samples."""
    from nav_msgs.msg import Odometry  # noqa: PLC0415

    rec = Recording()
    reader = BagReader(bag, on_warning=lambda _w: None)
    rec.incomplete = reader.incomplete
    for m in reader:
        try:
            if m.topic == ODOM:
                stamp = stamp_to_ns(deserialize_message(m.data, Odometry).header.stamp)
                rec.odometry.append((stamp, m.data))
            elif m.topic == REFERENCE:
                rec.references.append((m.log_time_ns, m.data))
            elif m.topic == COMMANDS:
                msg = deserialize_message(m.data, Float64MultiArray)
                label = msg.layout.dim[0].label if msg.layout.dim else ""
                _, sample = parse_command_label(label)
                if sample is None or len(msg.data) != 2:
                    rec.unlabelled += 1
                else:
                    rec.commands[sample] = tuple(msg.data)
        except RuntimeError:  # rclpy's RMWError: bytes that are not a CDR message of the type
            continue
    if not rec.commands and not rec.unlabelled:
        raise ConfigError(f"{bag}: no recorded {COMMANDS}")
    if not rec.odometry or not rec.references:
        missing = ODOM if not rec.odometry else REFERENCE
        raise ConfigError(f"{bag}: no recorded {missing}: nothing to replay")
    answered = len(rec.samples)
    total = len(rec.commands) + rec.unlabelled
    if answered < 0.5 * total:  # lockstep: every command answers one recorded odometry
        raise NotLockstepError(
            f"{bag} is not a lockstep recording: {total - answered} of its {total} commands "
            "answer the controller's timer, not an odometry sample, and the bag does not hold "
            "the timer's phase; record with scripts/run_closed_loop.sh --clock lockstep "
            "(the default)"
        )
    return rec


def run_clock_mode(params_file: Path | None, bag: Path) -> str:
    """The plant's clock mode in the run's params file ('lockstep' when it says none)."""
    path = params_file or bag.parent / "params.yaml"
    try:
        plant = load_yaml(path, "--params-file").get("plant_sim", {})["ros__parameters"]
        return str(plant.get("clock_mode", "lockstep"))
    except (ConfigError, AttributeError, KeyError, TypeError):
        return "lockstep"


def controller_parameters(params_file: Path | None, bag: Path, overrides: list[str]) -> dict:
    """The run's ct_controller parameters with ``overrides`` (NAME:=VALUE), checked by the
    controller's spec, plus what a replay sets (FORCED); ConfigError naming what is wrong."""
    path = params_file or bag.parent / "params.yaml"
    if not path.is_file():
        raise ConfigError(f"--params-file: {path} not found (the run's params.yaml)")
    data = load_yaml(path, "--params-file")
    if not isinstance(data, dict):
        raise ConfigError(f"--params-file: {path} is not a ROS 2 params file (a mapping)")
    spec = controller_spec()
    params = {}
    for section in ("/**", "ct_controller", "/ct_controller"):
        node = data.get(section)
        if isinstance(node, dict) and isinstance(node.get("ros__parameters"), dict):
            values = _flatten(node["ros__parameters"])
            if section == "/**":  # every node's: only what is ct_controller's applies
                values = {k: v for k, v in values.items() if k in spec.by_name}
            params.update(values)
    for item in overrides:
        name, sep, value = item.partition(":=")
        if not sep or not name:
            raise ConfigError(f"--set: expected NAME:=VALUE, got {item!r}")
        if name not in spec.by_name:
            raise ConfigError(
                f"--set {name}: not a parameter of ct_controller (see ct_controller --help)"
            )
        if name in FORCED or name in FORCED_TOO:
            raise ConfigError(f"--set {name}: replay_check sets it itself")
        params[name] = safe_load(value)
    params.update(FORCED, **FORCED_TOO)
    try:
        return spec.validate(params)
    except ConfigError as exc:
        raise ConfigError(f"ct_controller parameters: {exc}") from None


def _flatten(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


@contextlib.contextmanager
def _no_discovery():
    """A context initialised meanwhile discovers no other participant, and none discovers it
    (ROS_AUTOMATIC_DISCOVERY_RANGE=OFF, read by rcl at init): the replay's two nodes share its
    participant and need none, and another run on the same domain (a live system, a second
    replay) can neither disturb it nor be disturbed. The environment is restored after."""
    names = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS")
    saved = {name: os.environ.get(name) for name in names}
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"], os.environ["ROS_STATIC_PEERS"] = "OFF", ""
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


class Replay:
    """A ct_controller and a driver on a private DDS domain; ``answer(t_k)`` plays one
    lockstep sample and returns the controller's command for it."""

    def __init__(self, params: dict, domain_id: int):
        from wmr_controller.nodes.controller_node import ControllerNode  # noqa: PLC0415

        self.context = rclpy.context.Context()
        with _no_discovery():
            rclpy.init(context=self.context, domain_id=domain_id)
        overrides = [Parameter(k, value=v) for k, v in params.items() if v != []]
        self.controller = ControllerNode(context=self.context, parameter_overrides=overrides)
        self.driver = Node("replay_check", context=self.context)
        self.answers: dict[int, tuple] = {}
        self.commands = self.driver.create_subscription(
            Float64MultiArray, COMMANDS, self._on_command, 1000
        )
        self.pub = {
            name: self.driver.create_publisher(kind, name, contract_qos(name))
            for name, kind in ((ODOM, _odometry_type()), (REFERENCE, _trajectory_type()),
                               (CLOCK, Clock))
        }  # fmt: skip
        self.executor = make_executor("single", self.context)
        for node in (self.controller, self.driver):
            self.executor.add_node(node)

    def _on_command(self, msg: Float64MultiArray):
        _, sample = parse_command_label(msg.layout.dim[0].label if msg.layout.dim else "")
        if sample is not None and len(msg.data) == 2:
            self.answers[sample] = tuple(msg.data)

    def spin_until(self, condition, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def connect(self, timeout: float) -> bool:
        """Our writers and the controller's readers matched both ways, and the controller's
        commands to our reader."""
        readers = list(self.controller.subscriptions)
        return self.spin_until(
            lambda: (
                all(matched_both_ways(p, readers) for p in self.pub.values())
                and self.commands.get_publisher_count() > 0
            ),
            timeout,
        )

    def publish(self, topic: str, data: bytes):
        self.pub[topic].publish(data)  # raw CDR, as recorded

    def set_clock(self, t_ns: int, timeout: float) -> bool:
        self.pub[CLOCK].publish(Clock(clock=ns_to_stamp(t_ns)))
        clock = self.controller.get_clock()
        return self.spin_until(lambda: clock.now().nanoseconds >= t_ns, timeout)

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown(context=self.context)


def _odometry_type():
    from nav_msgs.msg import Odometry  # noqa: PLC0415

    return Odometry


def _trajectory_type():
    from trajectory_msgs.msg import JointTrajectory  # noqa: PLC0415

    return JointTrajectory


def replay(rec: Recording, params: dict, domain_id: int, timeout: float):
    """The replayed commands by sample, and why the replay stopped early (or None)."""
    run = Replay(params, domain_id)
    try:
        if not run.connect(max(timeout, 15.0)):
            return {}, "the replay's ct_controller was not discovered (DDS)"
        refs = list(rec.references)
        answered = set(rec.samples)
        core = run.controller.core
        for stamp, data in rec.odometry:
            if not run.set_clock(stamp, timeout):
                return run.answers, f"the controller's clock did not reach t = {stamp / 1e9:.3f} s"
            run.publish(ODOM, data)
            # the windows logged up to t_k follow the odometry of t_k: in lockstep the path
            # publisher sends them on /clock t_k, while the controller answers with the
            # window it has (or waits for them when that one does not cover t_k)
            run.spin_until(
                lambda s=stamp: (
                    s in run.answers or (core.odometry is not None and core.odometry.stamp_ns == s)
                ),
                timeout,
            )
            while refs and refs[0][0] <= stamp:
                run.publish(REFERENCE, refs.pop(0)[1])
            if stamp in answered and not run.spin_until(lambda s=stamp: s in run.answers, timeout):
                return run.answers, (
                    f"no answer to the sample at t = {stamp / 1e9:.3f} s within {timeout:g} s "
                    "(the recorded controller answered it; see the controller's warnings above)"
                )
        return run.answers, None
    finally:
        run.close()


def build_parser() -> Parser:
    parser = Parser(
        "replay_check",
        "Re-run ct_controller on a lockstep recording, sample by sample, and compare its "
        "wheel torques with the recorded ones: exit 0 the same within --tolerance, 1 they "
        "differ, 2 bad input (a bag that is not a lockstep recording among them). The same "
        "gains reproduce a lockstep recording bit for bit; --set shows what a parameter "
        "change would do.",
        examples=(
            "replay_check runs/closed_loop/latest/bag",
            "replay_check runs/closed_loop/latest/bag --set gains.y.p:=5.0 --set gains.y.d:=3.0",
            "replay_check field/bag --params-file field/params.yaml --tolerance 1e-6",
        ),
    )
    parser.add_argument("bag", type=Path,
                        help="a lockstep recording: bag folder or .mcap file")  # fmt: skip
    option(parser, "--params-file", type=Path, metavar="FILE",
           default_text="params.yaml beside the bag, as scripts/run_closed_loop.sh writes it",
           help="the run's ROS 2 params file (its ct_controller and /** sections)")  # fmt: skip
    option(parser, "--set", action="append", default=[], metavar="NAME:=VALUE",
           help="override a ct_controller parameter (repeatable; names, types and ranges as "
           "in ct_controller --help; trigger, use_sim_time, lockstep.participate and "
           "metrics_file are set by the replay)", default_text="none")  # fmt: skip
    option(parser, "--tolerance", type=float, default=1e-9, unit="N m", range=">= 0",
           help="largest accepted |tau_replay - tau_recorded| per wheel")  # fmt: skip
    option(parser, "--timeout", type=float, default=10.0, unit="s", range="> 0",
           help="wall time to wait for the controller's answer to one sample")  # fmt: skip
    option(parser, "--allow-partial", action="store_true",
           help="replay a bag that is truncated, cut, contaminated or being recorded (its "
           "verdict is printed) instead of refusing it")  # fmt: skip
    option(parser, "--domain-id", type=int, metavar="ID", range="in [0, 232]",
           default_text="a random one in [150, 230)",
           help="private DDS domain of the replay (never the live system's)")  # fmt: skip
    return parser


def main(argv=None) -> int:
    args = parse(build_parser(), argv)
    if args is None:
        return 2
    try:
        number(args.tolerance, "--tolerance", minimum=0.0)
        number(args.timeout, "--timeout", minimum=0.0, exclusive_minimum=True)
        if args.domain_id is not None and not 0 <= args.domain_id <= 232:
            raise ConfigError(f"--domain-id: must be in [0, 232], got {args.domain_id}")
        params = controller_parameters(args.params_file, args.bag, args.set)
        if args.bag.is_symlink() or args.bag.parent.is_symlink():  # runs/closed_loop/latest
            print(f"replaying {args.bag.resolve()}")
        bag_state.require_usable(
            bag_state.condition(args.bag), args.bag, args.allow_partial
        )  # what the bag says of itself...
        rec = read_recording(args.bag)
        print(
            bag_state.require_usable(
                bag_state.condition(args.bag, rec.incomplete), args.bag, args.allow_partial
            ).line()
        )  # ...and reads
        domain = args.domain_id if args.domain_id is not None else random.randrange(150, 230)
        replayed, stopped = replay(rec, params, domain, args.timeout)
    except (ConfigError, BagReadError, PartialBagError, OSError) as exc:
        print(f"replay_check: {exc}", file=sys.stderr)
        return 2
    samples = rec.samples
    both = [s for s in samples if s in replayed]
    diff = np.array([np.abs(np.subtract(replayed[s], rec.commands[s])) for s in both])
    worst = float(diff.max()) if len(both) else math.inf
    mode = run_clock_mode(args.params_file, args.bag)
    print(
        f"{mode} recording: {len(samples)} samples answered; replayed {len(both)}; "
        f"max |tau_replay - tau_recorded| = {worst:.3g} N m (tolerance {args.tolerance:g})"
    )
    if stopped:
        print(f"replay stopped: {stopped}")
    if len(both) and worst > args.tolerance:
        k = int(np.argmax(diff.max(axis=1) > args.tolerance))
        print(
            f"first difference at sample {samples.index(both[k])} (t = {both[k] / 1e9:.3f} s): "
            f"recorded {list(rec.commands[both[k]])}, replayed {list(replayed[both[k]])} N m"
        )
    same = stopped is None and len(both) == len(samples) and worst <= args.tolerance
    print("same torques" if same else "torques differ")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
