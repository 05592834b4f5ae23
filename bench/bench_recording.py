"""Benchmark the MCAP recorder and player; prints one JSON document.

1. Sustained recording: a separate publisher process floods nav_msgs/Odometry at increasing
   rates into a ``recorder`` subprocess; loss = published - recorded.
2. Write cost per message of BagWriter vs rosbags' rosbag2 Writer on the same CDR bytes.
3. Player timing at rate 1: the player's own schedule error and the arrival jitter seen
   by a subscriber in this process.

Run: ``source scripts/env.sh && python bench/bench_recording.py [--quick | --player-only]``
(about 70 s; --quick about 25 s). The player is timed without and with realtime_priority.
Internal: ``bench_recording.py --publish RATE SECONDS`` is the publisher process.
"""

import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

TARGETS = {"lossless_rate_msg_s": 10_000, "lossless_seconds": 10, "player_p99_us": 1000}
RATES = [(2_000, 3.0), (5_000, 3.0), (10_000, 10.0), (15_000, 3.0)]
QUICK_RATES = [(2_000, 2.0), (10_000, 3.0)]


def odometry(i):
    from builtin_interfaces.msg import Time
    from nav_msgs.msg import Odometry

    message = Odometry()
    message.header.stamp = Time(sec=1000 + i // 1_000_000, nanosec=(i % 1_000_000) * 1000)
    message.header.frame_id = "odom"
    message.child_frame_id = "base_link"
    message.pose.pose.position.x = float(i)
    return message


def run_publisher(rate: float, seconds: float) -> None:
    """Publisher process: publish rate*seconds Odometry on an absolute schedule."""
    import rclpy
    from nav_msgs.msg import Odometry

    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    publisher = node.create_publisher(Odometry, "/odom", 10)
    deadline = time.monotonic() + 20
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    message = odometry(0)
    count = int(rate * seconds)
    start = time.perf_counter()
    for i in range(count):
        message.header.stamp.nanosec = (i % 1_000_000) * 1000
        message.header.stamp.sec = 1000 + i // 1_000_000
        message.pose.pose.position.x = float(i)
        publisher.publish(message)
        ahead = start + (i + 1) / rate - time.perf_counter()
        if ahead > 0.002:
            time.sleep(ahead - 0.001)
    elapsed = time.perf_counter() - start
    print(json.dumps({"published": count, "elapsed_s": elapsed}), flush=True)
    time.sleep(1.0)  # let reliable delivery finish before the publisher goes away
    node.destroy_node()
    rclpy.shutdown()


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def recording_point(rate: float, seconds: float, workdir: Path, domain_id: int) -> dict:
    from wmr_controller.recording.bag_reader import BagReader

    folder = workdir / f"bag_{int(rate)}"
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONPATH=str(REPO))
    recorder = subprocess.Popen(
        [sys.executable, "-m", "wmr_controller.nodes.recorder_node", "--ros-args"]
        + ["-p", f"output:={folder}", "-p", "topics:=['/odom']"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    publisher = subprocess.Popen(
        [sys.executable, __file__, "--publish", str(rate), str(seconds)],
        env=env,
        stdout=subprocess.PIPE,
        text=True,
    )
    time.sleep(1.0)
    cpu_before = cpu_seconds(recorder.pid)
    published = json.loads(publisher.communicate(timeout=seconds + 60)[0].strip().splitlines()[-1])
    cpu_used = cpu_seconds(recorder.pid) - cpu_before
    recorder.send_signal(signal.SIGINT)
    recorder.communicate(timeout=30)
    messages = list(BagReader(folder, on_warning=lambda text: None))
    recorded = len({m.publish_time_ns for m in messages})
    payload = sum(len(m.data) for m in messages)
    mcap_size = (folder / f"{folder.name}_0.mcap").stat().st_size
    elapsed = published["elapsed_s"]
    return {
        "target_rate_msg_s": rate,
        "seconds": seconds,
        "published": published["published"],
        "achieved_publish_rate_msg_s": round(published["published"] / elapsed),
        "recorded": recorded,
        "lost": published["published"] - recorded,
        "recorded_msg_s": round(recorded / elapsed),
        "payload_MB_s": round(payload / elapsed / 1e6, 2),
        "file_MB_s": round(mcap_size / elapsed / 1e6, 3),
        "recorder_cpu_us_per_msg": round(cpu_used / max(recorded, 1) * 1e6, 1),
        "recorder_exit_code": recorder.returncode,
    }


def writer_comparison(workdir: Path, count: int = 20_000) -> dict:
    """Per-message write cost of BagWriter and rosbags' Writer on identical CDR bytes."""
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from wmr_controller.recording.bag_writer import BagWriter

    data = [serialize_message(odometry(i)) for i in range(count)]
    start = time.perf_counter()
    for i in range(count):
        serialize_message(odometry(i))
    serialize_us = (time.perf_counter() - start) / count * 1e6
    results = {"messages": count, "odometry_cdr_bytes": len(data[0])}
    results["serialize_message_plus_build_us"] = round(serialize_us, 2)
    for compression in ("zstd", "lz4", "none"):
        folder = workdir / f"ours_{compression}"
        start = time.perf_counter()
        with BagWriter(folder, compression=compression) as writer:
            for i, cdr in enumerate(data):
                writer.write("/odom", "nav_msgs/msg/Odometry", cdr, i * 100_000, i * 100_000)
        elapsed = time.perf_counter() - start
        results[f"bag_writer_{compression}_us_per_msg"] = round(elapsed / count * 1e6, 2)
        results[f"bag_writer_{compression}_file_bytes"] = sum(
            f.stat().st_size for f in folder.iterdir()
        )
    typestore = get_typestore(Stores.ROS2_JAZZY)
    for plugin in (StoragePlugin.MCAP, StoragePlugin.SQLITE3):
        folder = workdir / f"rosbags_{plugin.name.lower()}"
        start = time.perf_counter()
        with Writer(folder, version=9, storage_plugin=plugin) as writer:
            connection = writer.add_connection(
                "/odom", "nav_msgs/msg/Odometry", typestore=typestore
            )
            for i, cdr in enumerate(data):
                writer.write(connection, i * 100_000, cdr)
        elapsed = time.perf_counter() - start
        key = f"rosbags_{plugin.name.lower()}"
        results[f"{key}_us_per_msg"] = round(elapsed / count * 1e6, 2)
        results[f"{key}_file_bytes"] = sum(f.stat().st_size for f in folder.iterdir())
    results["rosbags_storage_note"] = (
        "rosbags 0.11.9 Writer supports mcap (uncompressed) and sqlite3"
    )
    return results


def percentiles(values: list[float]) -> dict:
    ordered = sorted(values)
    if not ordered:
        return {}

    def pick(q):
        return round(ordered[min(len(ordered) - 1, int(q * len(ordered)))], 1)

    return {"p50_us": pick(0.5), "p99_us": pick(0.99), "max_us": round(ordered[-1], 1)}


def player_timing(
    workdir: Path, domain_id: int, realtime_priority: int, seconds: float = 5.0, rate_hz: int = 1000
):
    """Play a rate_hz Odometry bag at rate 1 in a subprocess; measure both ends."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.experimental import EventsExecutor
    from rclpy.serialization import serialize_message

    from wmr_controller.recording.bag_writer import BagWriter

    folder = workdir / "play_bag"
    period_ns = 1_000_000_000 // rate_hz
    if not folder.exists():
        with BagWriter(folder) as writer:
            for i in range(int(seconds * rate_hz)):
                t = 10**18 + i * period_ns
                cdr = serialize_message(odometry(i))
                writer.write("/odom", "nav_msgs/msg/Odometry", cdr, t, t)
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node("bench_listener", context=context)
    arrivals, indices = [], []

    def on_odometry(message):
        arrivals.append(time.perf_counter_ns())
        indices.append(int(message.pose.pose.position.x))

    node.create_subscription(Odometry, "/odom", on_odometry, 1000)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONPATH=str(REPO))
    player = subprocess.Popen(
        [sys.executable, "-m", "wmr_controller.nodes.player_node", "--ros-args"]
        + ["-p", f"bag:={folder}", "-p", "start_delay:=3.0"]
        + ["-p", f"realtime_priority:={realtime_priority}"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    while player.poll() is None:
        executor.spin_once(timeout_sec=0.01)
    log = player.stdout.read()
    for _ in range(20):
        executor.spin_once(timeout_sec=0.01)
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)
    found = re.search(r"p50 (\d+) us, p99 (\d+) us, max (\d+) us", log)
    result = {
        "realtime_priority": realtime_priority,
        "messages": int(seconds * rate_hz),
        "bag_rate_hz": rate_hz,
        "received": len(arrivals),
        "first_received_index": indices[0] if indices else None,
    }
    if found:
        result["player_schedule_error"] = dict(
            zip(("p50_us", "p99_us", "max_us"), map(int, found.groups()), strict=True)
        )
    if len(arrivals) > 10:
        # Arrival i should be period*i after arrival 0 plus a constant latency: remove the
        # median offset, keep the spread (includes DDS delivery jitter).
        offsets = [
            (a - arrivals[0]) - (i - indices[0]) * period_ns
            for i, a in zip(indices, arrivals, strict=True)
        ]
        median = sorted(offsets)[len(offsets) // 2]
        result["subscriber_arrival_jitter"] = percentiles([abs(o - median) / 1e3 for o in offsets])
    return result


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--publish":
        run_publisher(float(sys.argv[2]), float(sys.argv[3]))
        return
    quick = "--quick" in sys.argv
    player_only = "--player-only" in sys.argv
    domain_id = random.Random(os.getpid()).randrange(100, 200)
    report = {"targets": TARGETS, "load_average_at_start": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory(prefix="bench_recording_") as tmp:
        workdir = Path(tmp)
        points = []
        for rate, seconds in [] if player_only else QUICK_RATES if quick else RATES:
            points.append(recording_point(rate, seconds, workdir, domain_id))
            print(json.dumps(points[-1]), file=sys.stderr, flush=True)
        report["recording"] = points
        lossless = [p["target_rate_msg_s"] for p in points if p["lost"] == 0]
        report["highest_lossless_rate_msg_s"] = max(lossless) if lossless else 0
        ten_k = next((p for p in points if p["target_rate_msg_s"] == 10_000), None)
        report["target_10k_10s_lossless"] = bool(
            ten_k and ten_k["lost"] == 0 and ten_k["seconds"] >= 10
        )
        if not player_only:
            report["writer_comparison"] = writer_comparison(workdir)
        report["player_rate_1"] = player_timing(workdir, domain_id, 0)
        report["player_rate_1_realtime"] = player_timing(workdir, domain_id, 10)
        for key in ("player_rate_1", "player_rate_1_realtime"):
            p99 = report[key].get("player_schedule_error", {}).get("p99_us")
            report[f"target_p99_met_{key}"] = p99 is not None and p99 <= TARGETS["player_p99_us"]
    report["load_average_at_end"] = os.getloadavg()[0]
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
