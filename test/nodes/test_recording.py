"""Recorder and player nodes: in-process on a fresh DDS domain, and as subprocesses."""

import os
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap.writer import Writer as McapWriter  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from wmr_controller.nodes.player_node import PlayerNode  # noqa: E402
from wmr_controller.nodes.qos import matched_both_ways  # noqa: E402
from wmr_controller.nodes.recorder_node import RecorderNode  # noqa: E402
from wmr_controller.recording.bag_reader import BagReader  # noqa: E402
from wmr_controller.recording.bag_writer import BagWriter  # noqa: E402
from wmr_controller.recording.schemas import build_schema_text  # noqa: E402

with warnings.catch_warnings():  # mcap_ros2.reader imports a deprecated mcap_ros1 module
    warnings.simplefilter("ignore", DeprecationWarning)
    from mcap_ros2.reader import read_ros2_messages

REPO = Path(__file__).resolve().parents[2]
ODOM = "nav_msgs/msg/Odometry"


def spin_until(executor, condition, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        executor.spin_once(timeout_sec=0.02)


def odometry(i: int) -> Odometry:
    message = Odometry()
    message.header.stamp = Time(sec=50 + i // 100, nanosec=(i % 100) * 10_000_000)
    message.header.frame_id = "odom"
    message.child_frame_id = "base_link"
    message.pose.pose.position.x = 0.5 * i
    message.twist.twist.angular.z = -0.25
    return message


def test_recorder_in_process_reads_back_with_mcap_ros2_and_rosbags(ros_context, tmp_path):
    folder = tmp_path / "bag"
    source = rclpy.create_node("source", context=ros_context)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    path_publisher = source.create_publisher(PathMsg, "/desired_path", latched)
    desired_path = PathMsg()
    desired_path.header.frame_id = "map"
    desired_path.poses = [PoseStamped(), PoseStamped()]
    desired_path.poses[1].pose.position.y = 2.0
    path_publisher.publish(desired_path)  # before the recorder exists: must arrive latched
    publishers = {
        "/odom": source.create_publisher(Odometry, "/odom", 10),
        "/desired_trajectory": source.create_publisher(JointTrajectory, "/desired_trajectory", 10),
        "/wheel_effort_controller/commands": source.create_publisher(
            Float64MultiArray, "/wheel_effort_controller/commands", 10
        ),
        "/clock": source.create_publisher(Clock, "/clock", 10),
    }
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[Parameter("output", value=str(folder))],
    )
    executor = EventsExecutor(context=ros_context)
    executor.add_node(source)
    executor.add_node(recorder)
    try:
        wanted = set(publishers) | {"/desired_path"}
        spin_until(
            executor,
            lambda: (
                wanted <= set(recorder.recorded_subscriptions)
                and all(recorder.recorded_subscriptions[t].get_publisher_count() for t in wanted)
            ),
        )
        spin_until(executor, lambda: all(p.get_subscription_count() for p in publishers.values()))
        trajectory = JointTrajectory(joint_names=["x", "y", "theta"])
        trajectory.points = [JointTrajectoryPoint(positions=[1.0, 2.0, 0.5])]
        for i in range(50):
            publishers["/odom"].publish(odometry(i))
            publishers["/wheel_effort_controller/commands"].publish(
                Float64MultiArray(data=[float(i), -float(i)])
            )
            publishers["/clock"].publish(Clock(clock=Time(sec=i)))
            if i % 10 == 0:
                publishers["/desired_trajectory"].publish(trajectory)
            executor.spin_once(timeout_sec=0.001)
        spin_until(executor, lambda: recorder.bag.message_count == 50 * 3 + 5 + 1)
    finally:
        recorder.close()
        executor.shutdown()
        recorder.destroy_node()
        source.destroy_node()

    mcap_path = folder / "bag_0.mcap"
    decoded = {}
    for message in read_ros2_messages(str(mcap_path)):
        decoded.setdefault(message.channel.topic, []).append(message)
    assert {topic: len(v) for topic, v in decoded.items()} == {
        "/odom": 50,
        "/wheel_effort_controller/commands": 50,
        "/clock": 50,
        "/desired_trajectory": 5,
        "/desired_path": 1,
    }
    odom = decoded["/odom"]
    assert [m.ros_msg.pose.pose.position.x for m in odom] == [0.5 * i for i in range(50)]
    assert odom[3].ros_msg.child_frame_id == "base_link" and odom[3].schema.name == ODOM
    assert odom[7].publish_time_ns == 50 * 10**9 + 7 * 10_000_000  # the header stamp
    assert decoded["/desired_path"][0].ros_msg.poses[1].pose.position.y == 2.0
    assert list(decoded["/desired_trajectory"][0].ros_msg.points[0].positions) == [1.0, 2.0, 0.5]
    assert decoded["/clock"][9].ros_msg.clock.sec == 9
    assert list(decoded["/wheel_effort_controller/commands"][4].ros_msg.data) == [4.0, -4.0]

    with AnyReader([folder]) as reader:
        connections = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        assert connections["/odom"] == (ODOM, 50)
        assert connections["/desired_path"] == ("nav_msgs/msg/Path", 1)
        assert connections["/clock"] == ("rosgraph_msgs/msg/Clock", 50)
        log_times = [t for _, t, _ in reader.messages()]
        assert log_times == sorted(log_times)
        path_connection = next(c for c in reader.connections if c.topic == "/desired_path")
        assert path_connection.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"

    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 156
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
    }
    assert (
        counts["/odom"] == 50
        and counts["/desired_trajectory"] == 5
        and counts["/desired_path"] == 1
    )


# A topic outside the contract: the recorder subscribes when it sees the publisher, with the
# QoS offered (rosbag2's rule), here reliable and transient local.
PROBE_TOPIC = "/probe_odom"


def _recorder_process(folder, domain_id, *extra, topic=PROBE_TOPIC):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONPATH=str(REPO))
    command = [sys.executable, "-m", "wmr_controller.nodes.recorder_node", "--ros-args"]
    command += ["-p", f"output:={folder}", "-p", f"topics:=['{topic}']", *extra]
    return subprocess.Popen(
        command, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _publish_odometry(ros_context, count, period_s=0.0005):
    """Publish ``count`` Odometry messages on PROBE_TOPIC and return once the recorder holds
    every one. The publisher is transient local and keeps them all, so the order in which the
    two sides discover each other does not matter: a volatile reader that matched the writer
    only after the writer had matched it (and sent) would take those messages as past and
    acknowledge them unread, which is what made this test lose the whole run under load."""
    node = rclpy.create_node("odom_source", context=ros_context)
    qos = QoSProfile(depth=count, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publisher = node.create_publisher(Odometry, PROBE_TOPIC, qos)
    deadline = time.monotonic() + 60  # a recorder process starts slowly on a loaded machine
    while publisher.get_subscription_count() == 0:
        assert time.monotonic() < deadline, "recorder never subscribed"
        time.sleep(0.05)
    for i in range(count):
        publisher.publish(odometry(i))
        time.sleep(period_s)
    assert publisher.wait_for_all_acked(Duration(seconds=60)), "recorder never acknowledged"
    return node


@pytest.mark.parametrize("signal_number", [signal.SIGINT, signal.SIGTERM])
def test_signal_finishes_the_bag(ros_context, tmp_path, signal_number):
    """Acknowledged means in the recorder's reader; the stop drains it before the bag closes."""
    folder = tmp_path / "bag"
    process = _recorder_process(folder, ros_context.test_domain_id)
    node = _publish_odometry(ros_context, 200)
    process.send_signal(signal_number)
    _, stderr = process.communicate(timeout=60)
    node.destroy_node()
    assert process.returncode == 0, stderr
    summary = make_reader(open(folder / "bag_0.mcap", "rb")).get_summary()
    assert summary is not None and summary.statistics.message_count == 200, stderr
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 200


def _recovered(folder) -> list:
    try:
        return list(BagReader(folder, on_warning=lambda text: None))
    except Exception:  # noqa: BLE001 - the file is being written: nothing readable yet
        return []


def test_sigkill_loses_at_most_one_chunk(ros_context, tmp_path):
    """What the recorder has written in finished chunks survives SIGKILL: once the file holds
    all but (at most) the open chunk, a kill loses nothing more, and recovery reads it back in
    order. Should the recorder keep more than one chunk in memory, the wait fails."""
    folder = tmp_path / "bag"
    chunk_size = 16 * 1024
    record_size = len(serialize_message(odometry(0))) + 9 + 22  # record header + message fields
    per_chunk = chunk_size // record_size + 1
    process = _recorder_process(
        folder, ros_context.test_domain_id, "-p", f"chunk_size:={chunk_size}"
    )
    published = 1000
    node = _publish_odometry(ros_context, published)
    deadline = time.monotonic() + 60  # the recorder takes its reader's backlog under load
    while len(_recovered(folder)) < published - per_chunk:
        assert time.monotonic() < deadline, f"the file never held {published - per_chunk}"
        time.sleep(0.1)
    process.kill()
    process.communicate(timeout=10)
    node.destroy_node()
    reader = BagReader(folder, on_warning=lambda text: None)
    recovered = list(reader)
    lost = published - len(recovered)
    assert 0 <= lost <= per_chunk, f"lost {lost}, a chunk holds {per_chunk}"
    assert [m.publish_time_ns for m in recovered] == [
        50 * 10**9 + i * 10_000_000 for i in range(len(recovered))
    ]
    assert reader.warnings and "recovered" in reader.warnings[-1]
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert 0 < info["message_count"] <= len(recovered)  # never claims more than is on disk


def test_unwritable_output_exits_with_one_line(ros_context, tmp_path):
    (tmp_path / "a_file").write_text("x")
    process = _recorder_process(tmp_path / "a_file" / "bag", ros_context.test_domain_id)
    _, stderr = process.communicate(timeout=20)
    assert process.returncode != 0
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "a_file" in lines[0] and "Traceback" not in stderr


def _synthetic_bag(folder, count, period_ns, topics=("/odom",)):
    with BagWriter(folder) as writer:
        for i in range(count):
            t = 10**18 + i * period_ns
            for topic in topics:
                if topic == "/joint_states":
                    data = serialize_message(JointState(name=["x"], position=[float(i)]))
                    writer.write(topic, "sensor_msgs/msg/JointState", data, t, t)
                else:
                    writer.write(topic, ODOM, serialize_message(odometry(i)), t, t)
    return folder


def _player(ros_context, bag, **parameters):
    overrides = [Parameter("bag", value=str(bag)), Parameter("wait_for_subscribers", value=0)]
    overrides += [Parameter(name, value=value) for name, value in parameters.items()]
    return PlayerNode(context=ros_context, parameter_overrides=overrides)


def test_player_timing_at_rate_one(ros_context, tmp_path):
    """Every message is published, none before its time, and the run lasts the bag's span.
    How late they are is a figure of the machine's load: bench/bench_recording.py measures it
    (player_p99_us, with and without realtime_priority), a test cannot bound it."""
    count, period_ns = 400, 4_000_000
    bag = _synthetic_bag(tmp_path / "bag", count, period_ns)
    player = _player(ros_context, bag, realtime_priority=10)  # falls back with a warning
    try:
        started = time.perf_counter_ns()
        stats = player.run()
        elapsed = time.perf_counter_ns() - started
    finally:
        player.destroy_node()
    assert stats.published == count and len(stats.errors_ns) == count
    assert min(stats.errors_ns) >= 0, stats.summary()  # never early
    assert elapsed >= (count - 1) * period_ns


class _Collector:
    def __init__(self, ros_context, topics):
        self.node = rclpy.create_node("collector", context=ros_context)
        self.received = {topic: [] for topic in topics}
        for topic in topics:
            self.node.create_subscription(
                Odometry if "odom" in topic else JointState,
                topic,
                lambda message, topic=topic: self.received[topic].append(message),
                1000,
            )
        self.executor = EventsExecutor(context=ros_context)
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self.running:
            self.executor.spin_once(timeout_sec=0.05)

    def stop(self):
        self.running = False
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()


def test_player_topic_filter_and_remap(ros_context, tmp_path):
    bag = _synthetic_bag(tmp_path / "bag", 100, 1_000_000, topics=("/odom", "/joint_states"))
    collector = _Collector(ros_context, ["/odom", "/replayed_odom", "/joint_states"])
    player = _player(ros_context, bag, rate=0.0, topics=["/odom"], remap=["/odom:=/replayed_odom"])
    try:
        deadline = time.monotonic() + 10
        publisher = player.publishers_by_topic["/odom"]
        while not matched_both_ways(publisher, collector.node.subscriptions):
            assert time.monotonic() < deadline
            time.sleep(0.02)
        assert player.run().published == 100
        deadline = time.monotonic() + 5
        while len(collector.received["/replayed_odom"]) < 100 and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        player.destroy_node()
        collector.stop()
    replayed = collector.received["/replayed_odom"]
    assert [m.pose.pose.position.x for m in replayed] == [0.5 * i for i in range(100)]
    assert collector.received["/odom"] == [] and collector.received["/joint_states"] == []


def test_player_skips_unknown_types_and_plays_truncated_bags(ros_context, tmp_path):
    mcap_path = tmp_path / "plain.mcap"  # a bare .mcap file, not a bag folder
    with open(mcap_path, "wb") as stream:
        writer = McapWriter(stream, chunk_size=8 * 1024)
        writer.start("ros2", "test")
        odom_schema = writer.register_schema(ODOM, "ros2msg", build_schema_text(ODOM).encode())
        ghost_schema = writer.register_schema("ghost_msgs/msg/Spooky", "ros2msg", b"int32 x\n")
        odom_channel = writer.register_channel("/odom", "cdr", odom_schema)
        ghost_channel = writer.register_channel("/ghost", "cdr", ghost_schema)
        for i in range(300):
            writer.add_message(odom_channel, 10**9 + i, serialize_message(odometry(i)), 10**9 + i)
            writer.add_message(ghost_channel, 10**9 + i, b"\x00\x01\x00\x00\x05\x00\x00\x00", 0)
        writer.finish()
    data = mcap_path.read_bytes()
    mcap_path.write_bytes(data[: len(data) * 2 // 3])  # cut mid-chunk, no summary
    folder = mcap_path

    player = _player(ros_context, folder, rate=0.0)
    try:
        assert player.skipped_topics == {
            "/ghost": "message type ghost_msgs/msg/Spooky is not installed"
        }
        stats = player.run()
    finally:
        player.destroy_node()
    recoverable = sum(1 for m in BagReader(folder, on_warning=lambda t: None) if m.topic == "/odom")
    assert 0 < stats.published == recoverable < 300
    assert player.reader.warnings and "recovered" in player.reader.warnings[-1]
