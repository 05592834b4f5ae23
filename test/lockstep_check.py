"""Is a recorded lockstep run the offline simulation, byte for byte? Shared by the lockstep
stress test and bench/stress_lockstep.py.

The plant publishes, at each sample t_k = k T, an Odometry built from its state (plant_node:
position, yaw quaternion, twist v, d omega, omega in base_link). The offline simulator of the
same scenario gives the state at the same instants; the message built from it the same way
must hold exactly the recorded values: every field, every float bit for bit. (Comparing the
CDR bytes themselves needs the same serializer on both sides: rclpy's serialize_message
leaves alignment padding uninitialised, the publisher's zeroes it. Across runs the recorded
bytes themselves are compared.)
"""

from __future__ import annotations

import math
import os
import struct
import subprocess
from pathlib import Path

from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message

from wmr_controller.common.constants import NS
from wmr_controller.nodes.messages import ns_to_stamp, yaw_to_quaternion
from wmr_controller.recording.bag_reader import BagReader
from wmr_controller.sim.closed_loop import run_scenario
from wmr_controller.sim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "scripts" / "run_closed_loop.sh"


def fields(msg: Odometry) -> tuple:
    """Every value of an Odometry, floats as their IEEE bytes (so equality is bitwise)."""
    p, o, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    floats = [p.x, p.y, p.z, o.x, o.y, o.z, o.w, tw.linear.x, tw.linear.y, tw.linear.z]
    floats += [tw.angular.x, tw.angular.y, tw.angular.z]
    floats += list(msg.pose.covariance) + list(msg.twist.covariance)
    stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
    return (
        stamp,
        msg.header.frame_id,
        msg.child_frame_id,
        struct.pack(f"<{len(floats)}d", *floats),
    )


def expected_odometry(scenario_file, duration: float) -> list[tuple]:
    """The values of every /odom the plant publishes in a lockstep run of the scenario."""
    scenario = load_scenario(scenario_file)
    result = run_scenario(scenario, duration)
    stride = round(result.control_period / result.integration_step)
    period_ns = round(result.control_period * NS)
    d = scenario.plant.cg_offset
    out = []
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
    for k, row in enumerate(result.state[::stride]):
        x, y, theta, v, omega = (float(a) for a in row[:5])
        msg.header.stamp = ns_to_stamp(k * period_ns)
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation = yaw_to_quaternion(theta)
        msg.twist.twist.linear.x = v
        msg.twist.twist.linear.y = d * omega
        msg.twist.twist.angular.z = omega
        out.append(fields(msg))
    return out


def recorded_topics(bag) -> dict[str, list[bytes]]:
    """The recorded CDR of every message of every topic, each topic in order."""
    out: dict[str, list[bytes]] = {}
    for m in BagReader(bag, on_warning=lambda text: None):
        out.setdefault(m.topic, []).append(m.data)
    return out


def compare_runs(first: dict[str, list[bytes]], other: dict[str, list[bytes]]) -> str | None:
    """None when two runs recorded the same bytes on every topic (their log times aside: the
    recorder may lag), else the first difference."""
    if sorted(first) != sorted(other):
        return f"topics {sorted(other)} recorded, {sorted(first)} in the first run"
    for topic, payloads in sorted(first.items()):
        if len(other[topic]) != len(payloads):
            return f"{topic}: {len(other[topic])} messages, {len(payloads)} in the first run"
        for k, (a, b) in enumerate(zip(payloads, other[topic], strict=True)):
            if a != b:
                return f"{topic}: message {k} differs from the first run's"
    return None


def decoded(payloads: list[bytes]) -> list[tuple]:
    return [fields(deserialize_message(data, Odometry)) for data in payloads]


def run_lockstep(scenario_file, duration: float, output: Path, domain: int, timeout=600):
    """scripts/run_closed_loop.sh in lockstep, recorded: the completed process."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    command = ["bash", str(SCRIPT), "--scenario", str(scenario_file), "--clock", "lockstep"]
    command += ["--duration", str(duration), "--output", str(output)]
    return subprocess.run(command, env=env, capture_output=True, text=True, timeout=timeout)


def compare(expected: list, recorded: list) -> str | None:
    """None when identical, else what differs first."""
    if len(recorded) != len(expected):
        return f"{len(recorded)} /odom recorded, {len(expected)} expected"
    for k, (a, b) in enumerate(zip(expected, recorded, strict=True)):
        if a != b:
            return f"/odom {k} (t = {k * 0.02:.2f} s) differs from the offline simulation"
    return None


def samples(duration: float, period: float = 0.02) -> int:
    return math.floor(duration / period + 1e-9) + 1
