"""Node processes and what an observer sees of them, shared by the system tests (crashes,
links, load, two hosts): the installed executables, realtime clock, one DDS domain per test."""

import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry  # noqa: E402
from nodes_harness import executor_with, spin_until  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from wmr_controller.common.topics import parse_command_label  # noqa: E402
from wmr_controller.laws.parameters import axis_gains  # noqa: E402
from wmr_controller.nodes.messages import stamp_to_ns  # noqa: E402
from wmr_controller.nodes.reference_msgs import sampled_from_msg  # noqa: E402
from wmr_controller.sim.scenario import parse_scenario  # noqa: E402
from wmr_controller.tools.scenario_params import node_parameters, params_file_text  # noqa: E402

REPO = Path(__file__).resolve().parents[1]  # test/ is one level below the repository
PREFIX = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller"
NS = 1_000_000_000
CMD = "/wheel_effort_controller/commands"
T = 0.02
TIMEOUT = 0.25  # input_timeout and command_timeout [s]
SLACK = 0.06  # DDS latency and clock reads between two processes [s]
LATENCY_BOUND = 0.05  # how late a woken node runs on a 2-core machine with a hog per core [s]
PID_CIRCLE = {
    "trajectory": {"type": "circle", "radius": 1.0, "speed": 0.3},
    "controller": {
        "type": "pid_ct",
        "gains": axis_gains(kp=9.0, kv=6.0, ki=4.0),
        "sample_period": T,
    },
    "duration": 60.0,
}


# ---- processes ------------------------------------------------------------------------------
def executable(name: str) -> Path:
    path = PREFIX / name
    if not os.access(path, os.X_OK):
        pytest.skip(f"{path} is missing: run bash scripts/setup.sh (scripts/test.sh does)")
    return path


def write_params(folder: Path, scenario: dict, clock="realtime", recording=True, **nodes):
    """A params file for the three nodes; ``nodes[name]`` updates that node's parameters."""
    params = node_parameters(parse_scenario(scenario), clock, recording=recording)
    params["plant_sim"]["duration"] = 0.0
    for name, values in nodes.items():
        params[name].update(values)
    path = folder / "params.yaml"
    path.write_text(params_file_text(params))
    return path, params


class Processes:
    """Node processes, each with its log file; all stopped (SIGINT, then SIGKILL) by stop_all."""

    def __init__(self, folder: Path, env: dict):
        self.folder, self.env = folder, env
        self.running: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}

    def start(self, name, *args, exe=None, prefix=(), env=None):
        log = self.folder / f"{name}.log"
        self.logs[name] = log
        command = [*prefix, str(executable(exe or name)), "--ros-args", *args]
        with open(log, "ab") as out:
            self.running[name] = subprocess.Popen(
                command, env=env or self.env, stdout=out, stderr=subprocess.STDOUT
            )
        return self.running[name]

    def kill(self, name, sig=signal.SIGKILL):
        process = self.running.pop(name)
        process.send_signal(sig)
        return process.wait(timeout=20)

    def stop_all(self):
        for process in self.running.values():
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 10.0
        for process in self.running.values():
            try:
                process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=10)
        self.running.clear()

    def log(self, name) -> str:
        return self.logs[name].read_text(errors="replace")


def domain_env(domain_id: int) -> dict:
    """The environment of node processes on ``domain_id``; their log lines reach the log file
    as they are written (rcutils buffers a stream that is not a terminal)."""
    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id), RCUTILS_LOGGING_BUFFERED_STREAM="0")


# ---- what the observer sees -----------------------------------------------------------------
def sent(info) -> int:
    """The instant a message was published [ns, system clock], from its message info."""
    return int(info["source_timestamp"])


class ReferenceWindows:
    """The /desired_trajectory windows; all are samples of one trajectory on one time grid."""

    def __init__(self):
        self.windows = []

    def add(self, msg):
        self.windows.append(sampled_from_msg(msg))

    def evaluate(self, t_ns):
        for stamp, traj in reversed(self.windows):
            t = (t_ns - stamp) / NS
            if traj.start_time <= t <= traj.end_time:
                return [a.tolist() for a in traj.evaluate(t)]
        return None


class Observer:
    """What the loop publishes, each message with the instant its publisher sent it.

    The instants are the DDS source timestamps (the publisher's system clock, the clock of
    realtime ROS time, at publish): unlike the instant a callback here runs, they do not
    depend on how late this process gets the CPU on a loaded machine. Callbacks that take
    message info need the SingleThreadedExecutor (rclpy's EventsExecutor refuses them).
    """

    def __init__(self, context):
        self.node = rclpy.create_node("observer", context=context)
        self.odom, self.commands, self.efforts, self.errors = [], [], [], []
        self.command_ticks = []  # (the tick's clock read, ns, data) of each command
        self.reference = ReferenceWindows()
        sub = self.node.create_subscription
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        sub(JointTrajectory, "/desired_trajectory", self.reference.add, latched)
        sub(Odometry, "/odom", lambda m, i: self.odom.append((sent(i), m)), 1000)
        sub(Float64MultiArray, CMD, self._on_command, 1000)
        sub(
            JointState,
            "/joint_states",
            lambda m: self.efforts.append((stamp_to_ns(m.header.stamp), tuple(m.effort))),
            1000,
        )
        sub(JointState, "/tracking_error", lambda m, i: self.errors.append((sent(i), m)), 1000)
        self.executor = executor_with(context, [self.node], kind="single")

    def _on_command(self, msg, info):
        self.commands.append((sent(info), tuple(msg.data)))
        # the instant the controller's tick read its clock (its label: ct_controller@<ns>)
        _, read = parse_command_label(msg.layout.dim[0].label if msg.layout.dim else "")
        self.command_ticks.append((read, tuple(msg.data)))

    def now(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def spin(self, seconds):
        spin_until(self.executor, lambda: False, seconds)

    def loop_closed(self) -> bool:
        """A second of samples seen, and of the odometry they came from (this process may
        discover the plant later than the controller)."""
        return len(self.errors) > 50 and len(self.odom) > 50

    def wait_for(self, condition, timeout, what):
        assert spin_until(self.executor, condition, timeout), what

    def true_errors(self, start_ns, end_ns):
        """Position error of the plant's own state against the reference at its stamp."""
        out = []
        for _, m in self.odom:
            t = stamp_to_ns(m.header.stamp)
            ref = self.reference.evaluate(t) if start_ns <= t < end_ns else None
            if ref is not None:
                p = m.pose.pose.position
                out.append(math.hypot(ref[0][0] - p.x, ref[0][1] - p.y))
        return np.array(out)


def start_loop(procs, params_path, recorder_args=None):
    if recorder_args is not None:
        procs.start("recorder", *recorder_args)
    procs.start("path_publisher", "--params-file", str(params_path))
    procs.start("ct_controller", "--params-file", str(params_path))
    procs.start("plant_sim", "--params-file", str(params_path))


def max_gap(times, start, end):
    """The longest interval between consecutive instants in [start, end] [s]."""
    inside = np.array(sorted(t for t in times if start <= t <= end))
    return float(np.diff(inside).max()) / NS if len(inside) > 1 else math.inf
