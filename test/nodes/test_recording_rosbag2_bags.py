"""Bags any ROS 2 tool can take: rosbag2's own test bags through our player and reader,
file-compressed bags, service events recorded and replayed.

rosbag2's MCAP test bags are read from shared/rosbag2_test_bags (beside the repository);
the tests that need them skip, saying so, when that folder is absent.
"""

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

import lz4.frame  # noqa: E402
import zstandard  # noqa: E402
from bag_listener import BagListener, aligned, bag_messages  # noqa: E402
from conftest import fresh_domain_id  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap.writer import Writer as McapWriter  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import Log, ParameterEvent  # noqa: E402
from rcl_interfaces.srv import GetParameters  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rclpy.service_introspection import ServiceIntrospectionState  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.rosbag2 import Reader as RosbagsReader  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from wmr_controller.nodes.messages import message_class  # noqa: E402
from wmr_controller.nodes.player_node import PlayerNode  # noqa: E402
from wmr_controller.nodes.recorder_node import RecorderNode  # noqa: E402
from wmr_controller.recording import bag_reader as bag_reader_module  # noqa: E402
from wmr_controller.recording import player_wait, schemas  # noqa: E402
from wmr_controller.recording.bag_reader import BagReader, BagReadError  # noqa: E402
from wmr_controller.recording.bag_writer import BagWriter  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
_CANDIDATES = [
    os.environ.get("WMR_ROSBAG2_TEST_BAGS", ""),
    REPO.parent / "shared/rosbag2_test_bags",
    REPO.parents[1] / "shared/rosbag2_test_bags",
    "/work/shared/rosbag2_test_bags",
]
TEST_BAGS = next((Path(c) for c in _CANDIDATES if c and Path(c, "README.md").is_file()), None)
needs_test_bags = pytest.mark.skipif(
    TEST_BAGS is None, reason="rosbag2's test bags (shared/rosbag2_test_bags) are not here"
)
PLAYED_BAGS = ["talker", "wbag", "topics_and_services.mcap"]
WAIT_S = 60.0  # generous: a busy machine; every wait below ends on its condition


def rosbag2_bag(name: str) -> Path:
    return TEST_BAGS / name


def _process_env(domain_id: int) -> dict:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONPATH=f"{REPO}:{REPO / 'test'}")


def _player_process(bag, domain_id, *params):
    command = [sys.executable, "-m", "wmr_controller.nodes.player_node", "--ros-args"]
    command += ["-p", f"bag:={bag}", "-p", f"wait_timeout:={WAIT_S}"]
    for p in params:
        command += ["-p", p]
    return subprocess.Popen(
        command, cwd=REPO, env=_process_env(domain_id), stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _listener_process(bag, out, domain_id):
    command = [sys.executable, str(REPO / "test/bag_listener.py"), str(bag), str(out), str(WAIT_S)]
    return subprocess.Popen(
        command, cwd=REPO, env=_process_env(domain_id), stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def assert_every_message_arrived(expected, received, own_nodes=("player",)):
    """Per topic, the bag's messages arrived each once and in bag order; anything else that
    arrived was published by our own nodes (their /rosout logs, parameter events)."""
    assert set(expected) <= set(received)
    for topic, wanted in expected.items():
        wanted_set = set(wanted)
        from_bag = [p for p in received[topic] if p in wanted_set]
        assert from_bag == wanted, (topic, len(from_bag), len(wanted))
        for extra in (p for p in received[topic] if p not in wanted_set):
            if topic == "/rosout":
                assert deserialize_message(extra, Log).name in own_nodes, topic
            elif topic == "/parameter_events":
                assert deserialize_message(extra, ParameterEvent).node.strip("/") in own_nodes
            else:
                raise AssertionError(f"{topic}: a message that is not in the bag")


# ---- the player against rosbag2's test bags -------------------------------------------------


@needs_test_bags
@pytest.mark.parametrize("name", PLAYED_BAGS)
def test_player_process_delivers_every_message_to_a_listener_started_with_it(tmp_path, name):
    bag = rosbag2_bag(name)
    domain = fresh_domain_id()
    out = tmp_path / "received.json"
    listener = _listener_process(bag, out, domain)
    player = _player_process(bag, domain, "rate:=4.0")  # both start now, nobody waits
    _, player_err = player.communicate(timeout=3 * WAIT_S)
    listener.communicate(timeout=3 * WAIT_S)
    assert player.returncode == 0, player_err[-3000:]
    expected = bag_messages(bag)
    received = {t: [bytes.fromhex(p) for p in v] for t, v in json.loads(out.read_text()).items()}
    assert_every_message_arrived(expected, received)
    for topic, payloads in expected.items():  # the report names each topic and its count
        assert re.search(f"{topic}: published {len(payloads)}, [1-9]\\d* subscriptions", player_err)


@needs_test_bags
@pytest.mark.parametrize("name", PLAYED_BAGS)
def test_player_in_process_delivers_every_message(ros_context, name):
    bag = rosbag2_bag(name)
    listener = BagListener(ros_context, bag)
    player = PlayerNode(
        context=ros_context,
        parameter_overrides=[Parameter("bag", value=str(bag)), Parameter("rate", value=0.0)],
        enable_rosout=False,
    )
    try:
        stats = player.run()
        assert listener.wait(WAIT_S)
    finally:
        player.destroy_node()
        listener.stop()
    assert player.wait_failure is None
    assert stats.published == sum(len(v) for v in listener.expected.values())
    assert_every_message_arrived(listener.expected, listener.received)
    assert all(entry["acknowledged"] for entry in player.report.values()), player.report


def _cpu_hogs(count=2):
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]


@needs_test_bags
def test_player_delivers_the_burst_of_wbag_under_cpu_load(tmp_path):
    """6074 messages on 8 topics published within 2 us of bag time, both processes fighting
    two busy loops for the two cores: still every message, in order."""
    bag, domain, out = rosbag2_bag("wbag"), fresh_domain_id(), tmp_path / "received.json"
    hogs = _cpu_hogs()
    try:
        listener = _listener_process(bag, out, domain)
        player = _player_process(bag, domain)
        _, player_err = player.communicate(timeout=3 * WAIT_S)
        listener.communicate(timeout=3 * WAIT_S)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    assert player.returncode == 0, player_err[-3000:]
    received = {t: [bytes.fromhex(p) for p in v] for t, v in json.loads(out.read_text()).items()}
    assert_every_message_arrived(bag_messages(bag), received)


def _small_bag(folder, topics=("/odom",), count=5, compression="zstd"):
    with BagWriter(folder, compression=compression) as writer:
        for i in range(count):
            for topic in topics:
                message = Odometry()
                message.pose.pose.position.x = float(i)
                data = serialize_message(message)
                writer.write(topic, "nav_msgs/msg/Odometry", data, 10**9 + i, 10**9 + i)
    return folder


def test_player_process_exits_1_with_one_line_when_nobody_comes(tmp_path):
    """By default the player waits for somebody to subscribe; nobody within wait_timeout is
    one line that says what the graph shows and names the parameter to change."""
    unheard = f"/unheard_{os.getpid()}"  # no other test (or suite on this domain) uses it
    bag = _small_bag(tmp_path / "bag", topics=(f"{unheard}/a", f"{unheard}/b"))
    command = [sys.executable, "-m", "wmr_controller.nodes.player_node", "--ros-args"]
    command += ["-p", f"bag:={bag}", "-p", "wait_timeout:=0.5"]
    result = subprocess.run(
        command, cwd=REPO, env=_process_env(fresh_domain_id()), capture_output=True, text=True,
        timeout=WAIT_S,
    )  # fmt: skip
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert lines[-1].startswith(
        "player: not played, subscribers missing (none within 0.5 s): "
        "nobody subscribes to any played topic"
    )
    assert lines[-1].endswith(
        f" [{unheard}/a: no subscription on the graph; {unheard}/b: no subscription on the graph]"
        "; wait_for_subscribers:=0 plays without them, or a longer wait_timeout"
    )
    assert "Traceback" not in result.stderr


def _in_process_player(ros_context, bag, **parameters):
    overrides = [Parameter("bag", value=str(bag))]
    overrides += [Parameter(name, value=value) for name, value in parameters.items()]
    return PlayerNode(context=ros_context, parameter_overrides=overrides, enable_rosout=False)


def test_wait_for_a_number_of_subscribers_and_for_named_nodes(ros_context, tmp_path):
    a, b = f"/waited_{os.getpid()}/a", f"/waited_{os.getpid()}/b"  # nobody else's topics
    bag = _small_bag(tmp_path / "bag", topics=(a, b))
    listeners = [BagListener(ros_context, bag, node_name="first")]
    player = _in_process_player(ros_context, bag, wait_for_subscribers=2, wait_timeout=0.3)
    by_name = None
    try:
        assert player.run().published == 0  # one listener of the two asked for
        assert f"{a} has 1/2" in player.wait_failure and f"{b} has 1/2" in player.wait_failure
        # what the graph shows: the one listener, matched (nothing compatible left unmatched)
        assert f"[{a}: the graph shows /first; {b}: the graph shows /first]" in player.wait_failure
        listeners.append(BagListener(ros_context, bag, node_name="second"))
        player.wait_failure, player.wait_timeout_s = None, WAIT_S
        assert player.run().published == 10
        assert all(listener.wait(WAIT_S) for listener in listeners)
        by_name = _in_process_player(
            ros_context, bag, wait_for_subscribers=0, wait_for_nodes=["/second", "first"],
            wait_timeout=WAIT_S,
        )  # fmt: skip
        assert by_name.run().published == 10 and by_name.wait_failure is None
        assert all(listener.wait(WAIT_S) for listener in listeners)
        by_name.destroy_node()
        by_name = _in_process_player(
            ros_context, bag, wait_for_subscribers=0, wait_for_nodes=["absent"], wait_timeout=0.3
        )
        assert by_name.run().published == 0
        assert by_name.wait_failure.endswith(": node absent subscribes to none of the topics")
    finally:
        for node in (player, by_name):
            if node is not None:
                node.destroy_node()
        for listener in listeners:
            listener.stop()


def test_wait_rules_without_ros():
    match = player_wait.TopicMatch
    rule = player_wait.WaitRequirement(2, ("/ns/a", "b"))
    matches = [match("/x", 2, ("/ns/a", "/b")), match("/y", 1, ("/ns/a",))]
    assert player_wait.unmet(rule, matches) == ["/y has 1/2"]
    assert player_wait.unmet(rule, [match("/x", 2, ("/ns/a", "/c/b", "/d"))]) == [
        "/x has 2/3 (node /ns/a)",
        "/x has 2/3 (node b)",
    ]
    assert player_wait.unmet(player_wait.WaitRequirement(0, ("/a",)), [match("/x", 0)]) == [
        "node /a subscribes to none of the topics"
    ]
    assert not player_wait.WaitRequirement(0).waits
    note = player_wait.graph_note
    assert note("/x", 0, [], []) == "/x: no subscription on the graph"
    assert note("/x", 1, ["/a", "/b"], ["/c"]) == (
        "/x: the graph shows /a, /b, /c (QoS incompatible) (1 compatible, not matched)"
    )
    assert note("/x", 0, [], ["/c"]) == "/x: the graph shows /c (QoS incompatible)"
    assert player_wait.fully_qualified("n", "/") == "/n"
    assert player_wait.parse_node_names([" a ", "", "/ns/b"]) == ("a", "/ns/b")
    with pytest.raises(ValueError, match="not a node name"):
        player_wait.parse_node_names(["bad name!"])


def test_channels_not_in_cdr_are_skipped_with_a_reason(ros_context, tmp_path):
    path = tmp_path / "mixed.mcap"
    with open(path, "wb") as stream:
        writer = McapWriter(stream)
        writer.start("ros2", "test")
        schema = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        cdr = writer.register_channel("/cdr", "cdr", schema)
        as_json = writer.register_channel("/json", "json", schema)
        writer.add_message(cdr, 1, b"\x00\x01\x00\x00\x01\x00\x00\x00\x00", 1)
        writer.add_message(as_json, 2, b'{"data": ""}', 2)
        writer.finish()
    player = _in_process_player(ros_context, path, wait_for_subscribers=0)
    try:
        assert list(player.publishers_by_topic) == ["/cdr"]
        assert player.skipped_topics == {
            "/json": "message encoding 'json' cannot be published (only cdr)"
        }
        assert player.run().published == 1
    finally:
        player.destroy_node()


# ---- file-compressed bags ---------------------------------------------------------------------


def _file_compressed_copy(source: Path, target: Path, compression: str) -> Path:
    """rosbag2's FILE compression of a bag folder: every file compressed whole, metadata.yaml
    naming the compressed files and the format."""
    target.mkdir()
    compress = {
        "zstd": zstandard.ZstdCompressor().compress,
        "lz4": lambda data: lz4.frame.compress(data),
    }[compression]
    info = yaml.safe_load((source / "metadata.yaml").read_text())
    node = info["rosbag2_bagfile_information"]
    names = node["relative_file_paths"]
    for name in names:
        (target / f"{name}.{compression}").write_bytes(compress((source / name).read_bytes()))
    node["relative_file_paths"] = [f"{name}.{compression}" for name in names]
    for entry in node.get("files") or []:
        entry["path"] = f"{entry['path']}.{compression}"
    node["compression_format"], node["compression_mode"] = compression, "FILE"
    (target / "metadata.yaml").write_text(yaml.safe_dump(info, sort_keys=False))
    return target


def _ours(bag):
    with BagReader(bag, on_warning=lambda text: None) as reader:
        return [(m.topic, m.type_name, m.log_time_ns, m.publish_time_ns, m.data) for m in reader]


@needs_test_bags
def test_file_compressed_wbag_reads_like_rosbags_reads_it(tmp_path):
    plain = rosbag2_bag("wbag")
    bag = _file_compressed_copy(plain, tmp_path / "wbag_zstd", "zstd")
    reader = BagReader(bag, on_warning=lambda text: None)
    ours = [(m.topic, m.log_time_ns, m.data) for m in reader]
    temporary = Path(reader._temporary)
    assert len(list(temporary.iterdir())) == 5  # one inflated copy per file
    counts = {t: info.message_count for t, info in reader.topics().items()}
    reader.close()
    assert not temporary.exists()
    with RosbagsReader(bag) as theirs_reader:
        assert theirs_reader.compression_mode == "file"
        theirs = [(c.topic, t, bytes(raw)) for c, t, raw in theirs_reader.messages()]
        theirs_counts = {c.topic: c.msgcount for c in theirs_reader.connections}
    assert len(ours) == 6074 and sorted(ours) == sorted(theirs)
    assert ours == [(m[0], m[2], m[4]) for m in _ours(plain)]  # and in the same order
    assert counts == theirs_counts


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_file_compressed_recorded_run_reads_in_reader_rosbags_and_bag_report(tmp_path, compression):
    plain = tmp_path / "run"
    with BagWriter(plain, chunk_size=4096) as writer:
        for i in range(300):
            t = 10**18 + i * 10_000_000
            odom = Odometry()
            odom.header.stamp.sec, odom.header.stamp.nanosec = divmod(t, 10**9)
            odom.pose.pose.position.x, odom.pose.pose.orientation.w = 0.01 * i, 1.0
            error = JointState(position=[0.1, -0.2, 0.01 * (i % 7)], effort=[1.0, 2.0, 3.0])
            error.header.stamp = odom.header.stamp
            writer.write("/odom", "nav_msgs/msg/Odometry", serialize_message(odom), t, t)
            writer.write(
                "/tracking_error", "sensor_msgs/msg/JointState", serialize_message(error), t, t
            )
    bag = _file_compressed_copy(plain, tmp_path / "run_compressed", compression)
    assert _ours(bag) == _ours(plain) and len(_ours(bag)) == 600
    if compression == "zstd":  # rosbags knows zstd only, as rosbag2 does
        with AnyReader([bag]) as reader:
            xs = [
                reader.deserialize(raw, c.msgtype).pose.pose.position.x
                for c, _, raw in reader.messages()
                if c.topic == "/odom"
            ]
        assert xs == [0.01 * i for i in range(300)]
    from wmr_controller.tools.bag_report import main as bag_report

    for folder in (plain, bag):
        assert bag_report([str(folder), "--output", str(folder / "report"), "--no-plots"]) == 0
    metrics = [json.loads((f / "report/metrics.json").read_text()) for f in (plain, bag)]
    assert metrics[0]["metrics"] == metrics[1]["metrics"] and metrics[1]["samples"] == 300


def test_player_plays_a_file_compressed_bag(ros_context, tmp_path):
    bag = _file_compressed_copy(_small_bag(tmp_path / "plain", count=50), tmp_path / "z", "zstd")
    listener = BagListener(ros_context, bag)
    player = _in_process_player(ros_context, bag, rate=0.0)
    try:
        assert player.run().published == 50
        assert listener.wait(WAIT_S)
    finally:
        player.destroy_node()
        listener.stop()
    assert listener.received["/odom"] == [aligned(m[4]) for m in _ours(tmp_path / "plain")]


def test_damaged_compressed_file_gives_what_inflates_and_says_where(tmp_path):
    plain = tmp_path / "plain"
    with BagWriter(plain, chunk_size=2048, compression="none") as writer:
        for i in range(400):
            writer.write("/odom", "nav_msgs/msg/Odometry", serialize_message(Odometry()), i, i)
    bag = _file_compressed_copy(plain, tmp_path / "z", "zstd")
    compressed = bag / "plain_0.mcap.zstd"
    data = compressed.read_bytes()
    compressed.write_bytes(data[: len(data) // 2])
    reader = BagReader(bag, on_warning=lambda text: None)
    recovered = list(reader)
    reader.close()
    assert 0 < len(recovered) < 400
    assert "zstd stream ends after" in reader.warnings[0] and "cut short" in reader.warnings[0]
    assert "recovered" in reader.warnings[-1]


def test_message_compressed_bags_are_refused_in_one_line(tmp_path):
    bag = _small_bag(tmp_path / "bag")
    info = yaml.safe_load((bag / "metadata.yaml").read_text())
    info["rosbag2_bagfile_information"].update(
        compression_format="zstd", compression_mode="MESSAGE"
    )
    (bag / "metadata.yaml").write_text(yaml.safe_dump(info))
    with pytest.raises(BagReadError, match="message-compressed bag") as error:
        BagReader(bag)
    assert "\n" not in str(error.value) and "rosbag2 Jazzy" in str(error.value)
    env = _process_env(fresh_domain_id())
    for module, args in [
        ("wmr_controller.tools.bag_report", [str(bag), "--no-plots"]),
        ("wmr_controller.nodes.player_node", ["--ros-args", "-p", f"bag:={bag}"]),
    ]:
        result = subprocess.run(
            [sys.executable, "-m", module, *args], cwd=REPO, env=env, capture_output=True,
            text=True, timeout=WAIT_S,
        )  # fmt: skip
        lines = result.stderr.strip().splitlines()
        assert result.returncode != 0 and len(lines) == 1, result.stderr
        assert "message-compressed bag" in lines[0]


# ---- service events -------------------------------------------------------------------------


@needs_test_bags
def test_service_event_schemas_match_rosbag2_byte_for_byte():
    path = rosbag2_bag("bag_with_topics_and_service_events/bag_with_topics_and_service_events.mcap")
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    compared = 0
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        if not schema.name.startswith("test_msgs/"):
            continue  # rosbag2_interfaces is not installed
        assert schema.encoding == "ros2msg"
        assert schemas.build_schema_text(schema.name).encode() == schema.data, schema.name
        assert schemas.type_description_hash(schema.name) == channel.metadata["topic_type_hash"]
        compared += 1
    assert compared == 4  # two service-event channels, two topics


@needs_test_bags
def test_service_events_of_rosbag2_replay_with_their_types(ros_context):
    bag = rosbag2_bag("bag_with_topics_and_service_events")
    listener = BagListener(ros_context, bag)
    assert set(listener.expected) == {
        "/test_service1/_service_event",
        "/test_service2/_service_event",
        "/test_topic1",
        "/test_topic2",
    }
    player = _in_process_player(ros_context, bag, rate=0.0)
    try:
        assert player.run().published == 10
        assert listener.wait(WAIT_S)
    finally:
        player.destroy_node()
        listener.stop()
    assert "/events/write_split" in player.skipped_topics  # rosbag2_interfaces not installed
    assert_every_message_arrived(listener.expected, listener.received)
    with RosbagsReader(bag) as reader:  # rosbags reads the raw bytes (not the srv schema)
        theirs = [(c.topic, aligned(raw)) for c, _, raw in reader.messages()]
    assert sorted(p for v in listener.received.values() for p in v) == sorted(p for _, p in theirs)
    event_class = message_class("test_msgs/srv/BasicTypes_Event")
    payloads = listener.received["/test_service1/_service_event"]
    events = [deserialize_message(p, event_class) for p in payloads]
    assert len(events) == 4
    for event in events:  # 0, 1: request sent/received; 2, 3: response sent/received
        assert len(event.request if event.info.event_type < 2 else event.response) == 1
        assert len(event.response if event.info.event_type < 2 else event.request) == 0


def test_recorded_parameter_service_events_read_and_replay(ros_context, tmp_path):
    """A real service with introspection on: the recorder stores its events with the
    rosbag2-layout schema, the bag decodes with rclpy and replays to a listener."""
    topic = "/server/get_parameters/_service_event"
    server = rclpy.create_node("server", context=ros_context)
    server.declare_parameter("gain", 2.5)
    service = next(s for s in server.services if s.srv_name.endswith("/get_parameters"))
    service.configure_introspection(
        server.get_clock(), QoSProfile(depth=100), ServiceIntrospectionState.CONTENTS
    )
    client_node = rclpy.create_node("client", context=ros_context)
    client = client_node.create_client(GetParameters, "/server/get_parameters")
    folder = tmp_path / "bag"
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("output", value=str(folder)),
            Parameter("topics", value=[topic]),
        ],
    )
    executor = SingleThreadedExecutor(context=ros_context)
    for node in (server, client_node, recorder):
        executor.add_node(node)

    def spin_until(condition):
        deadline = time.monotonic() + WAIT_S
        while not condition():
            assert time.monotonic() < deadline, "timed out"
            executor.spin_once(timeout_sec=0.02)

    try:
        spin_until(lambda: topic in recorder.recorded_subscriptions and client.service_is_ready())
        spin_until(lambda: recorder.recorded_subscriptions[topic].get_publisher_count() > 0)
        publisher_hash = server.get_publishers_info_by_topic(topic)[0].topic_type_hash
        answers = []
        for names in (["gain"], ["gain", "nothing"]):
            future = client.call_async(GetParameters.Request(names=names))
            spin_until(future.done)
            answers.append([v.double_value for v in future.result().values])
        spin_until(lambda: recorder.bag.message_count == 4)  # request + response, twice
    finally:
        recorder.close()
        executor.shutdown()
        for node in (recorder, client_node, server):
            node.destroy_node()

    event_type = "rcl_interfaces/srv/GetParameters_Event"
    with open(folder / "bag_0.mcap", "rb") as stream:
        summary = make_reader(stream).get_summary()
    (channel,) = summary.channels.values()
    schema = summary.schemas[channel.schema_id]
    srv_text = Path(os.environ["VIRTUAL_ENV"], "share/rcl_interfaces/srv/GetParameters.srv")
    assert (schema.name, schema.encoding, channel.topic) == (event_type, "ros2msg", topic)
    assert schema.data.decode().startswith(srv_text.read_text() + "\n" + "=" * 80)
    assert "\nMSG: rcl_interfaces/ParameterValue\n" in schema.data.decode()
    assert channel.metadata["topic_type_hash"] == str(publisher_hash)  # what the graph says
    event_class = message_class(event_type)
    events = [deserialize_message(m.data, event_class) for m in BagReader(folder)]
    requests = [list(e.request[0].names) for e in events if e.request]
    responses = [[v.double_value for v in e.response[0].values] for e in events if e.response]
    assert requests == [["gain"], ["gain", "nothing"]]
    assert responses == answers and answers[0] == [2.5]  # what the client got, both times
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    (entry,) = info["topics_with_message_count"]
    assert entry["topic_metadata"]["type"] == event_type and entry["message_count"] == 4
    with RosbagsReader(folder) as reader:
        assert [aligned(raw) for _, _, raw in reader.messages()] == [
            aligned(m.data) for m in BagReader(folder)
        ]

    listener = BagListener(ros_context, folder)
    player = _in_process_player(ros_context, folder, rate=0.0)
    try:
        assert player.run().published == 4
        assert listener.wait(WAIT_S)
    finally:
        player.destroy_node()
        listener.stop()
    assert listener.received[topic] == listener.expected[topic]


def test_unknown_service_event_types_are_clear(tmp_path):
    with pytest.raises(schemas.UnknownMessageTypeError, match="NoSuch"):
        schemas.build_schema_text("rcl_interfaces/srv/NoSuch_Event")
    assert message_class("example_interfaces/srv/AddTwoInts_Event") is None
    assert not schemas.starts_with_header("rcl_interfaces/srv/GetParameters_Event")
    assert schemas.type_description_hash("rcl_interfaces/srv/GetParameters_Event").startswith(
        "RIHS01_"
    )


def test_inflation_stops_before_the_disk_is_full(tmp_path, monkeypatch):
    plain = _small_bag(tmp_path / "plain", count=200, compression="none")
    bag = _file_compressed_copy(plain, tmp_path / "z", "lz4")
    monkeypatch.setattr(bag_reader_module, "DISK_RESERVE_BYTES", 0)
    real_usage = bag_reader_module.shutil.disk_usage

    def almost_full(path):
        usage = real_usage(path)
        return usage._replace(free=3000)  # room for a few blocks' worth only

    monkeypatch.setattr(bag_reader_module.shutil, "disk_usage", almost_full)
    monkeypatch.setattr(bag_reader_module, "INFLATE_BLOCK_BYTES", 1000)
    reader = BagReader(bag, on_warning=lambda text: None)
    assert len(list(reader)) < 200
    reader.close()
    assert "is full" in reader.warnings[0]
