"""``replay_check``: re-run ct_controller against a recorded run and compare its commands.

    replay_check runs/closed_loop/bag                      # same gains: same torques?
    replay_check runs/closed_loop/bag --set gains.y.p:=5.0 # what a gain change would do

The player replays the bag's /odom, /desired_trajectory and /clock into a fresh ct_controller
(its parameters from the run's params.yaml next to the bag, or ``--params-file``, with
``--set`` overrides), sampling on each odometry message as in lockstep; its commands are
compared, sample for sample, with the recorded ones. Exit 0: equal within ``--tolerance``;
1: they differ (the table says where and by how much); 2: bad input.
This is how a controller change is checked against a field recording made in lockstep (or by
any controller that samples on its odometry).
"""

from __future__ import annotations

import argparse
import random
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray

from wmr_controller.nodes.main import make_executor
from wmr_controller.nodes.player_node import PlayerNode
from wmr_controller.recording.bag_reader import BagReader, BagReadError

COMMANDS = "/wheel_effort_controller/commands"
REPLAYED = ["/odom", "/desired_trajectory", "/clock"]


def recorded_run(bag) -> tuple[np.ndarray, int]:
    """The recorded commands and the number of odometry samples."""
    messages = list(BagReader(bag, on_warning=lambda _w: None))
    data = [
        list(deserialize_message(m.data, Float64MultiArray).data)
        for m in messages
        if m.topic == COMMANDS
    ]
    odometry = sum(1 for m in messages if m.topic == "/odom")
    return np.array([d for d in data if len(d) == 2], dtype=float).reshape(-1, 2), odometry


def controller_parameters(params_file: Path | None, bag: Path, overrides: list[str]) -> dict:
    path = params_file or bag.parent / "params.yaml"
    if not path.is_file():
        raise ValueError(f"--params-file: {path} not found (the run's params.yaml)")
    data = yaml.safe_load(path.read_text()) or {}
    params = {}
    for section in ("/**", "ct_controller"):
        params.update((data.get(section) or {}).get("ros__parameters") or {})
    params = _flatten(params)
    for item in overrides:
        name, sep, value = item.partition(":=")
        if not sep:
            raise ValueError(f"--set: expected name:=value, got {item!r}")
        params[name] = yaml.safe_load(value)
    params.update(trigger="odom", use_sim_time=True, metrics_file="")
    return params


def _flatten(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def replay(
    bag: Path, params: dict, rate: float, timeout: float, domain_id: int, samples: int
) -> np.ndarray:
    """The commands a fresh ct_controller publishes when the bag is replayed into it, on a
    private DDS domain (never the live system's)."""
    from wmr_controller.nodes.controller_node import ControllerNode  # noqa: PLC0415

    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=domain_id)
    executor = thread = None
    try:
        controller = ControllerNode(
            context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]
        )
        listener = Node("replay_check", context=context)
        got = []
        listener.create_subscription(
            Float64MultiArray, COMMANDS, lambda m: got.append(list(m.data)), 1000
        )
        player = PlayerNode(
            context=context,
            parameter_overrides=[
                Parameter("bag", value=str(bag)),
                Parameter("rate", value=rate),
                Parameter("topics", value=REPLAYED),
                Parameter("start_delay", value=0.3),
            ],
        )
        executor = make_executor("events", context)
        for node in (controller, listener):
            executor.add_node(node)
        thread = threading.Thread(target=lambda: _spin(executor, context), daemon=True)
        thread.start()
        # play only once the controller is listening: the first window is the one it needs
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and not all(
            pub.get_subscription_count() > 0 for pub in player.publishers_by_topic.values()
        ):
            time.sleep(0.02)
        player.run()
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and len(got) < samples:
            time.sleep(0.05)
        return np.array(got, dtype=float).reshape(-1, 2)
    finally:
        rclpy.try_shutdown(context=context)
        if thread is not None:
            thread.join(timeout=2.0)
        if executor is not None:
            executor.shutdown()


def _spin(executor, context):
    while context.ok():
        try:
            executor.spin_once(timeout_sec=0.1)
        except Exception:  # noqa: BLE001 - the context shut down under the executor
            break


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="replay_check", description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path)
    parser.add_argument("--params-file", type=Path, default=None)
    parser.add_argument("--set", action="append", default=[], metavar="NAME:=VALUE")
    parser.add_argument("--rate", type=float, default=4.0, help="replay speed factor")
    parser.add_argument("--tolerance", type=float, default=1e-9, help="N m")
    parser.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="DDS domain of the replay (default: a random private one)",
    )
    args = parser.parse_args(argv)
    try:
        params = controller_parameters(args.params_file, args.bag, args.set)
        recorded, samples = recorded_run(args.bag)
        if len(recorded) == 0:
            raise ValueError(f"{args.bag}: no recorded {COMMANDS}")
        domain = args.domain_id if args.domain_id is not None else random.randrange(150, 230)
        replayed = replay(args.bag, params, args.rate, 10.0, domain, samples)
    except (ValueError, BagReadError, OSError, yaml.YAMLError) as exc:
        print(f"replay_check: {exc}", file=sys.stderr)
        return 2
    n = min(len(recorded), len(replayed))
    diff = np.abs(replayed[:n] - recorded[:n]) if n else np.zeros((0, 2))
    worst = float(diff.max()) if n else float("inf")
    print(
        f"recorded {len(recorded)} commands, replayed {len(replayed)}; "
        f"max |tau_replay - tau_recorded| = {worst:.3g} N m"
    )
    if n and worst > args.tolerance:
        k = int(np.argmax(diff.max(axis=1) > args.tolerance))
        print(
            f"first difference at sample {k}: recorded {recorded[k].tolist()}, "
            f"replayed {replayed[k].tolist()}"
        )
    same = len(recorded) == len(replayed) and worst <= args.tolerance
    print("same torques" if same else "torques differ")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
