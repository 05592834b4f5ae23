"""ROS 2 node figures, printed as JSON: EventsExecutor and SingleThreadedExecutor side by side.

    python bench/bench_nodes.py [--quick]

- ceiling: a bare rclpy ping-pong (Float64MultiArray), round trips/s, in one process and across
  two processes;
- lockstep real-time factor (T = 20 ms, 1 ms RK4 steps, 20 s figure-eight) with the three nodes
  in one process and as three processes, and the odometry-to-command latency (an observer sees
  /odom at t_k and the command answering it);
- realtime mode with the three processes: the controller's tick jitter p50/p99/max at 50 Hz.
Targets (2-core machine): lockstep >= 50x in one process, >= 25x across three; p99 jitter
<= 0.5 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "test")]

import rclpy  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from nodes_harness import executor_with, make_nodes, spin_until  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from wmr_controller.sim.scenario import parse_scenario  # noqa: E402
from wmr_controller.tools.scenario_params import node_parameters, params_file_text  # noqa: E402

SCENARIO = {
    "controller": {"type": "pd_digital", "kp": 2.0, "kv": 1.0, "sample_period": 0.02},
    "trajectory": {"type": "figure_eight", "size": 2.0, "peak_speed": 0.5},
    "duration": 20.0,
}
CMD = "/wheel_effort_controller/commands"
INSTALL = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller"
_domain = [150 + os.getpid() % 50]


def next_domain() -> int:
    _domain[0] += 1
    return _domain[0]


class Observer(Node):
    """Wall receive times of /odom and of the commands."""

    def __init__(self, context):
        super().__init__("bench_observer", context=context)
        self.odom, self.cmd = [], []
        self.create_subscription(
            Odometry,
            "/odom",
            lambda m: self.odom.append(
                (time.perf_counter(), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
            ),
            1000,
        )
        self.create_subscription(
            Float64MultiArray, CMD, lambda m: self.cmd.append(time.perf_counter()), 1000
        )

    def figures(self, paired: bool):
        """paired (lockstep): command k answers odometry k, latency = their gap. Otherwise
        (realtime, timer-driven): the age of the latest odometry when each command arrives."""
        n = min(len(self.odom), len(self.cmd))
        if n < 10:
            return {"samples": n}
        wall = self.odom[-1][0] - self.odom[0][0]
        sim = (self.odom[-1][1] - self.odom[0][1]) / 1e9
        odom_times = np.array([t for t, _ in self.odom])
        cmd = np.array(self.cmd)
        if paired:
            lat, name = cmd[:n] - odom_times[:n], "odom_to_command_us"
        else:
            cmd = cmd[(cmd > odom_times[0]) & (cmd < odom_times[-1])]  # while the plant runs
            k = np.searchsorted(odom_times, cmd) - 1
            lat = cmd - odom_times[k]
            name = "odometry_age_at_command_us"
        lat = lat * 1e6
        return {
            "samples": n,
            "real_time_factor": sim / wall,
            name: {
                "p50": float(np.percentile(lat, 50)),
                "p99": float(np.percentile(lat, 99)),
                "max": float(lat.max()),
            },
        }


def ping_pong_in_process(kind, seconds):
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=next_domain())
    a, b = Node("ping", context=ctx), Node("pong", context=ctx)
    pub_a = a.create_publisher(Float64MultiArray, "/ping", 10)
    pub_b = b.create_publisher(Float64MultiArray, "/pong", 10)
    count = [0]
    b.create_subscription(Float64MultiArray, "/ping", pub_b.publish, 10)

    def on_pong(msg):
        count[0] += 1
        pub_a.publish(msg)

    a.create_subscription(Float64MultiArray, "/pong", on_pong, 10)
    ex = executor_with(ctx, [a, b], kind)
    spin_until(ex, lambda: pub_a.get_subscription_count() and pub_b.get_subscription_count(), 5)
    pub_a.publish(Float64MultiArray(data=[0.0, 0.0]))
    start = time.perf_counter()
    deadline = start + seconds
    while time.perf_counter() < deadline:
        ex.spin_once(timeout_sec=0.1)
    rate = count[0] / (time.perf_counter() - start)
    ex.shutdown()
    rclpy.shutdown(context=ctx)
    return rate


PONG = """
import sys, rclpy
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
sys.path.insert(0, {repo!r})
from wmr_controller.nodes.main import make_executor
rclpy.init()
n = Node("pong")
pub = n.create_publisher(Float64MultiArray, "/pong", 10)
n.create_subscription(Float64MultiArray, "/ping", pub.publish, 10)
ex = make_executor({kind!r}); ex.add_node(n)
try:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
except Exception:  # shut down by SIGTERM
    pass
"""


def ping_pong_two_processes(kind, seconds):
    domain = next_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    proc = subprocess.Popen([sys.executable, "-c", PONG.format(repo=str(REPO), kind=kind)], env=env)
    try:
        ctx = rclpy.context.Context()
        rclpy.init(context=ctx, domain_id=domain)
        a = Node("ping", context=ctx)
        pub = a.create_publisher(Float64MultiArray, "/ping", 10)
        count = [0]

        def on_pong(msg):
            count[0] += 1
            pub.publish(msg)

        a.create_subscription(Float64MultiArray, "/pong", on_pong, 10)
        ex = executor_with(ctx, [a], kind)
        spin_until(
            ex, lambda: pub.get_subscription_count() > 0 and a.count_publishers("/pong") > 0, 15
        )
        time.sleep(0.5)
        pub.publish(Float64MultiArray(data=[0.0, 0.0]))
        start = time.perf_counter()
        while time.perf_counter() < start + seconds:
            ex.spin_once(timeout_sec=0.1)
        rate = count[0] / (time.perf_counter() - start)
        ex.shutdown()
        rclpy.shutdown(context=ctx)
        return rate
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def lockstep_in_process(kind, duration, observed):
    """The three nodes on one executor; with an observer (for the latency) or without (the
    real-time factor of the nodes alone, from the plant's own sample count)."""
    params = node_parameters(parse_scenario(SCENARIO), "lockstep", duration)
    params["plant_sim"]["min_odom_subscribers"] = 3 if observed else 2
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=next_domain())
    nodes = make_nodes(ctx, params)
    observer = Observer(ctx) if observed else None
    ex = executor_with(ctx, [*nodes.values(), *([observer] if observed else [])], kind)
    plant = nodes["plant_sim"]
    spin_until(ex, lambda: plant.samples_published > 0, 30)
    start, first = time.perf_counter(), plant.samples_published
    ex.spin_until_future_complete(plant.done, timeout_sec=300)
    wall = time.perf_counter() - start
    if observed:
        spin_until(ex, lambda: len(observer.cmd) >= plant.samples_published - 1, 2)
        out = observer.figures(paired=True)
    else:
        out = {
            "samples": plant.samples_published,
            "real_time_factor": (plant.samples_published - first) * 0.02 / wall,
        }
    ex.shutdown()
    rclpy.shutdown(context=ctx)
    return out


def processes(kind, clock, duration, tmp: Path):
    """The three executables as processes (from the colcon install), observed from here."""
    params = node_parameters(parse_scenario(SCENARIO), clock, duration)
    params["plant_sim"]["min_odom_subscribers"] = 3  # controller, path publisher, observer
    params["ct_controller"]["metrics_file"] = str(tmp / f"{clock}_{kind}.json")
    pfile = tmp / f"{clock}_{kind}.yaml"
    pfile.write_text(params_file_text(params))
    domain = next_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), WMR_EXECUTOR=kind)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain)
    observer = Observer(ctx)
    ex = executor_with(ctx, [observer], "events")
    procs = [
        subprocess.Popen(
            [str(INSTALL / exe), "--ros-args", "--params-file", str(pfile)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for exe in ("path_publisher", "ct_controller", "plant_sim")
    ]
    try:
        spin_until(ex, lambda: procs[2].poll() is not None, duration * 3 + 60)
        spin_until(ex, lambda: False, 0.3)
    finally:
        for p in procs:
            p.send_signal(2)
        for p in procs:
            p.wait(timeout=10)
    out = observer.figures(paired=clock == "lockstep")
    ex.shutdown()
    rclpy.shutdown(context=ctx)
    metrics = tmp / f"{clock}_{kind}.json"
    if clock == "realtime" and metrics.exists():  # in lockstep wall intervals mean nothing
        out["controller_tick_jitter_ms"] = json.loads(metrics.read_text())["timing"]["jitter"]
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    seconds, duration = (1.0, 5.0) if args.quick else (3.0, 20.0)
    result = {"machine_cpus": os.cpu_count(), "scenario_duration_s": duration}
    with tempfile.TemporaryDirectory() as tmp:
        for kind in ("events", "single"):
            result[kind] = {
                "ping_pong_round_trips_per_s_one_process": ping_pong_in_process(kind, seconds),
                "ping_pong_round_trips_per_s_two_processes": ping_pong_two_processes(kind, seconds),
                "lockstep_one_process": lockstep_in_process(kind, duration, observed=False),
                "lockstep_one_process_observed": lockstep_in_process(kind, duration, True),
                "lockstep_three_processes": processes(kind, "lockstep", duration, Path(tmp)),
                "realtime_three_processes": processes(
                    kind, "realtime", min(duration, 10.0), Path(tmp)
                ),
            }
    result["targets"] = {
        "lockstep_rtf_one_process": 50,
        "lockstep_rtf_three_processes": 25,
        "realtime_jitter_p99_ms": 0.5,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
