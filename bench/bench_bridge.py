"""foxglove_bridge figures, printed as JSON, each next to its baseline from the same run.

    python bench/bench_bridge.py [--quick]

- forwarding: a publisher process sends /odom (nav_msgs/Odometry) at a set rate (and as fast
  as it can); the bridge process forwards it to a Foxglove WebSocket client process. Reported:
  messages/s the client got, next to what a plain raw ROS subscriber process got of the same
  stream (the baseline), and the bridge's CPU time per message. Target: >= 1000 msg/s.
- the controller at 50 Hz in realtime (path_publisher, ct_controller, plant_sim as processes):
  missed ticks and tick jitter with the bridge off and on (a client subscribed to every
  channel), interleaved off/on/off/on. Target: no extra missed ticks.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "test")]

from wmr_controller.laws.parameters import axis_gains  # noqa: E402
from wmr_controller.sim.scenario import parse_scenario  # noqa: E402
from wmr_controller.tools.scenario_params import node_parameters, params_file_text  # noqa: E402

INSTALL = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller"
SCENARIO = {
    "controller": {
        "type": "pd_digital",
        "gains": axis_gains(kp=2.0, kv=1.0),
        "sample_period": 0.02,
    },
    "trajectory": {"type": "figure_eight", "size": 2.0, "peak_speed": 0.5},
    "duration": 20.0,
}
_domain = [int(os.environ.get("WMR_TEST_DOMAINS", "150-199").split("-")[0]) + os.getpid() % 20]

PUBLISHER = """
import sys, time, rclpy
from rclpy.node import Node
from nav_msgs.msg import Odometry
rate, seconds = float(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = Node("flood")
pub = node.create_publisher(Odometry, "/odom", 1000)
deadline = time.monotonic() + 30
while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
    time.sleep(0.05)
time.sleep(1.0)  # discovery completes on the subscribers' side too
msg = Odometry()
msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
n, start = 0, time.perf_counter()
while (now := time.perf_counter()) < start + seconds:
    if rate > 0 and n >= (now - start) * rate:
        time.sleep(min(0.0005, n / rate - (now - start)))
        continue
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(n, 10**9)
    msg.pose.pose.position.x = float(n)
    pub.publish(msg)
    n += 1
print(n, time.perf_counter() - start, flush=True)
time.sleep(1.0)
"""

ROS_SUBSCRIBER = """
import sys, time, rclpy
from rclpy.node import Node
from nav_msgs.msg import Odometry
sys.path.insert(0, sys.argv[1])
from wmr_controller.nodes.main import make_executor
rclpy.init()
node = Node("baseline")
times = []
node.create_subscription(Odometry, "/odom", lambda d: times.append(time.perf_counter()), 1000,
                         raw=True)
ex = make_executor("events"); ex.add_node(node)
idle_until = time.monotonic() + 60
while time.monotonic() < idle_until:
    before = len(times)
    ex.spin_once(timeout_sec=0.1)
    if times and len(times) == before and time.perf_counter() - times[-1] > 2.0:
        break
print(len(times), (times[-1] - times[0]) if len(times) > 1 else 0.0, flush=True)
"""

WS_CLIENT = """
import json, sys, time
from websockets.sync.client import connect
url, topics = sys.argv[1], sys.argv[2].split(",")
with connect(url, subprotocols=["foxglove.sdk.v1"], max_queue=None) as ws:
    channels = {}
    deadline = time.monotonic() + 30
    while not all(t in channels for t in topics) and time.monotonic() < deadline:
        frame = ws.recv(timeout=30)
        if isinstance(frame, str):
            m = json.loads(frame)
            if m["op"] == "advertise":
                channels.update({c["topic"]: c["id"] for c in m["channels"]})
    subs = [{"id": i, "channelId": channels[t]} for i, t in enumerate(topics)]
    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
    print("subscribed", flush=True)
    n, first, last = 0, None, None
    stop_after = float(sys.argv[3])  # idle seconds that end the count (<= 0: until killed)
    while True:
        try:
            frame = ws.recv(timeout=stop_after if stop_after > 0 and n else None)
        except TimeoutError:
            break
        if isinstance(frame, bytes) and frame[0] == 1:
            last = time.perf_counter()
            first = first or last
            n += 1
    print(n, (last - first) if n > 1 else 0.0, flush=True)
"""


def next_domain() -> int:
    _domain[0] += 1
    return _domain[0]


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start_bridge(env, *params) -> tuple[subprocess.Popen, str]:
    """The bridge executable on a free port; returns the process and its URL (from its log)."""
    proc = subprocess.Popen(
        [str(INSTALL / "foxglove_bridge"), "--ros-args", "-p", "port:=0", *params],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    for line in proc.stderr:
        match = re.search(r"serving (ws://\S+)", line)
        if match:
            return proc, match.group(1)
    raise RuntimeError(f"foxglove_bridge did not start (exit {proc.wait()})")


def stop(proc: subprocess.Popen) -> str:
    """SIGTERM; the rest of the process's log (stderr)."""
    proc.terminate()
    try:
        _, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err or ""


def forwarding(rate: float, seconds: float) -> dict:
    """One publisher -> (bridge -> WebSocket client) and (plain ROS subscriber)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain()))
    bridge, url = start_bridge(env, "-p", "topics:=['/odom']")
    py = [sys.executable, "-c"]
    client = subprocess.Popen(
        [*py, WS_CLIENT, url, "/odom", "3.0"], env=env, stdout=subprocess.PIPE, text=True
    )
    assert client.stdout.readline().strip() == "subscribed"
    baseline = subprocess.Popen(
        [*py, ROS_SUBSCRIBER, str(REPO)], env=env, stdout=subprocess.PIPE, text=True
    )
    publisher = subprocess.Popen(
        [*py, PUBLISHER, str(rate), str(seconds)], env=env, stdout=subprocess.PIPE, text=True
    )
    try:
        cpu_before = None
        while cpu_before is None or publisher.poll() is None:
            if cpu_before is None:
                cpu_before = cpu_seconds(bridge.pid)
            time.sleep(0.05)
        sent, sent_seconds = publisher.stdout.read().split()[:2]
        got_ros, span_ros = baseline.communicate(timeout=120)[0].split()
        got_ws, span_ws = client.communicate(timeout=120)[0].split()
        bridge_cpu = cpu_seconds(bridge.pid) - cpu_before
    finally:
        for proc in (publisher, baseline, client):
            if proc.poll() is None:
                proc.kill()
        log = stop(bridge)
    forwarded = re.search(r"forwarded (\d+) messages", log)
    forwarded = int(forwarded.group(1)) if forwarded else None
    sent, got_ros, got_ws = int(sent), int(got_ros), int(got_ws)
    return {
        "target_rate_msg_per_s": rate or "as fast as possible",
        "published": sent,
        "published_msg_per_s": sent / float(sent_seconds),
        "baseline_ros_subscriber": {
            "received": got_ros,
            "msg_per_s": got_ros / float(span_ros) if float(span_ros) else None,
        },
        "bridge_to_websocket_client": {
            "received": got_ws,
            "msg_per_s": got_ws / float(span_ws) if float(span_ws) else None,
            "bridge_forwarded": forwarded,
            # per message the bridge received and forwarded (or the client got, if unknown)
            "bridge_cpu_us_per_message": 1e6 * bridge_cpu / max(1, forwarded or got_ws),
        },
    }


CONTRACT = [
    "/odom",
    "/joint_states",
    "/tracking_error",
    "/wheel_effort_controller/commands",
    "/desired_path",
    "/desired_trajectory",
]


def controller_run(with_bridge: bool, duration: float, tmp: Path, k: int) -> dict:
    """The three nodes in realtime at T = 20 ms; the controller's missed ticks and jitter."""
    params = node_parameters(parse_scenario(SCENARIO), "realtime", duration)
    metrics = tmp / f"metrics_{k}.json"
    params["ct_controller"]["metrics_file"] = str(metrics)
    params["plant_sim"]["min_odom_subscribers"] = 3 if with_bridge else 2
    pfile = tmp / f"params_{k}.yaml"
    pfile.write_text(params_file_text(params))
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain()))
    extra = []
    if with_bridge:
        bridge, url = start_bridge(env)
        client = subprocess.Popen(
            [sys.executable, "-c", WS_CLIENT, url, ",".join(CONTRACT), "0"],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        assert client.stdout.readline().strip() == "subscribed"
        extra = [client, bridge]
    nodes = [
        subprocess.Popen(
            [str(INSTALL / exe), "--ros-args", "--params-file", str(pfile)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for exe in ("path_publisher", "ct_controller", "plant_sim")
    ]
    try:
        nodes[2].wait(timeout=duration * 3 + 60)
    finally:
        for proc in nodes[:2]:
            proc.send_signal(2)
        for proc in nodes[:2]:
            proc.wait(timeout=20)
    out = {"bridge": with_bridge}
    if with_bridge:
        client, bridge = extra
        client.kill()
        client.wait()
        log = stop(bridge)
        forwarded = re.search(r"forwarded (\d+) messages", log)
        out["bridge_forwarded"] = int(forwarded.group(1)) if forwarded else None
    timing = json.loads(metrics.read_text())["timing"]
    out.update(
        ticks=timing["jitter"].get("n", 0) + 1,
        missed_ticks=timing["missed_ticks"],
        overruns=timing["overruns"],
        jitter_p99_ms=timing["jitter"].get("p99_ms"),
        jitter_max_ms=timing["jitter"].get("max_ms"),
    )
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    seconds, duration = (2.0, 5.0) if args.quick else (5.0, 20.0)
    result = {"machine_cpus": os.cpu_count(), "forwarding": []}
    for rate in (1000.0, 5000.0, 0.0):
        result["forwarding"].append(forwarding(rate, seconds))
    with tempfile.TemporaryDirectory() as tmp:
        runs = [controller_run(k % 2 == 1, duration, Path(tmp), k) for k in range(4)]
    result["controller_50hz_realtime"] = {
        "duration_s": duration,
        "runs": runs,
        "missed_ticks_bridge_off": sum(r["missed_ticks"] for r in runs if not r["bridge"]),
        "missed_ticks_bridge_on": sum(r["missed_ticks"] for r in runs if r["bridge"]),
    }
    result["targets"] = {"forwarded_msg_per_s": 1000, "extra_missed_ticks_with_bridge": 0}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
