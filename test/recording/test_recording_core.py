"""Recording core without a ROS graph: schemas, writer, tolerant reader, playback schedule."""

import errno
import os
import struct
import warnings

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2._dynamic import generate_dynamic  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from wmr_controller.common.topics import CONTRACT_TOPICS  # noqa: E402
from wmr_controller.recording import bag_writer as bag_writer_module  # noqa: E402
from wmr_controller.recording import mcap_scan, playback, qos_profiles, schemas  # noqa: E402
from wmr_controller.recording.bag_reader import BagReader  # noqa: E402
from wmr_controller.recording.bag_writer import BagWriteError, BagWriter  # noqa: E402
from wmr_controller.wire.cdr import CdrError, read_stamp  # noqa: E402

with warnings.catch_warnings():  # mcap_ros2.reader imports a deprecated mcap_ros1 module
    warnings.simplefilter("ignore", DeprecationWarning)
    from mcap_ros2.reader import read_ros2_messages

ODOM = "nav_msgs/msg/Odometry"
ARRAY = "std_msgs/msg/Float64MultiArray"


def odometry_cdr(i: int) -> bytes:
    message = Odometry()
    message.header.stamp = Time(sec=100 + i // 1000, nanosec=(i % 1000) * 1_000_000)
    message.header.frame_id = "odom"
    message.pose.pose.position.x = float(i)
    return serialize_message(message)


def write_bag(folder, count=400, chunk_size=16 * 1024, compression="zstd"):
    with BagWriter(folder, compression=compression, chunk_size=chunk_size) as writer:
        writer.add_topic(
            "/odom", ODOM, [qos_profiles.QosProfileRecord(durability="transient_local")]
        )
        for i in range(count):
            t = 1_000_000_000 + i * 5_000_000
            writer.write("/odom", ODOM, odometry_cdr(i), t, t - 1000)
            if i % 10 == 0:
                array = serialize_message(Float64MultiArray(data=[float(i), 2.0]))
                writer.write("/wheel_effort_controller/commands", ARRAY, array, t + 1, t + 1)
    return folder / f"{folder.name}_0.mcap"


def test_contract_topics_are_all_known_types():
    assert CONTRACT_TOPICS["/clock"] == "rosgraph_msgs/msg/Clock"
    for type_name in CONTRACT_TOPICS.values():
        assert schemas.build_schema_text(type_name)


def test_odometry_schema_text_is_rosbag2_style_and_parses():
    text = schemas.build_schema_text(ODOM)
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert "MSG: std_msgs/Header" in headers
    assert "MSG: geometry_msgs/PoseWithCovariance" in headers
    assert "MSG: geometry_msgs/Pose" in headers  # short reference inside geometry_msgs
    assert "MSG: builtin_interfaces/Time" in headers  # cross-package reference
    assert len(headers) == len(set(headers))  # every dependency once
    assert text.count("=" * 80 + "\nMSG: ") == len(headers)
    assert text.startswith(schemas.message_file_text("nav_msgs", "Odometry"))
    generate_dynamic(ODOM, text)


def test_unknown_types_are_clear_errors():
    with pytest.raises(schemas.UnknownMessageTypeError, match="nope_msgs"):
        schemas.build_schema_text("nope_msgs/msg/Thing")
    with pytest.raises(schemas.UnknownMessageTypeError, match="Nope"):
        schemas.build_schema_text("std_msgs/msg/Nope")
    with pytest.raises(schemas.UnknownMessageTypeError, match="form"):
        schemas.build_schema_text("not a type")


@pytest.fixture
def fake_interfaces(tmp_path, monkeypatch):
    """An ament prefix with a package fake_msgs whose messages use every .msg feature."""
    prefix = tmp_path / "prefix"
    marker = prefix / "share/ament_index/resource_index/packages/fake_msgs"
    marker.parent.mkdir(parents=True)
    marker.write_text("")
    msg_dir = prefix / "share/fake_msgs/msg"
    msg_dir.mkdir(parents=True)
    (msg_dir / "Part.msg").write_text("# a part\nuint8 KIND_A=1\nuint8 kind\n")
    (msg_dir / "Thing.msg").write_text(
        "# comment line\n"
        "Header header  # ROS 1 style short name\n"
        "int32 LIMIT = 5\n"
        'string NAME_DEFAULT="a # b"\n'
        "string<=8 name\n"
        "int32[<=4] bounded\n"
        "float64[3] fixed\n"
        "Part[] parts\n"
        "builtin_interfaces/Time t\n"
        "geometry_msgs/Point p\n"
        "float64 gravity 9.81\n"
    )
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{prefix}:{os.environ.get('AMENT_PREFIX_PATH', '')}")
    schemas.clear_caches()
    yield "fake_msgs/msg/Thing"
    schemas.clear_caches()


def test_schema_handles_constants_bounds_arrays_and_references(fake_interfaces):
    assert schemas.dependencies("fake_msgs", "Thing") == [
        ("builtin_interfaces", "Time"),
        ("fake_msgs", "Part"),
        ("geometry_msgs", "Point"),
        ("std_msgs", "Header"),
    ]
    text = schemas.build_schema_text(fake_interfaces)
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert headers == [
        "MSG: builtin_interfaces/Time",
        "MSG: fake_msgs/Part",
        "MSG: geometry_msgs/Point",
        "MSG: std_msgs/Header",
    ]
    assert schemas.starts_with_header(fake_interfaces)
    assert not schemas.starts_with_header("fake_msgs/msg/Part")
    generate_dynamic(fake_interfaces, text)


def test_header_stamp_read_from_raw_cdr():
    assert read_stamp(odometry_cdr(1500)) == 101 * 10**9 + 500 * 10**6
    with pytest.raises(CdrError):
        read_stamp(b"\x00\x01")
    assert schemas.starts_with_header(ODOM) and not schemas.starts_with_header(ARRAY)


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_written_bag_reads_back_everywhere(tmp_path, compression):
    path = write_bag(tmp_path / "bag", compression=compression)
    reader = make_reader(open(path, "rb"))
    header, summary = reader.get_header(), reader.get_summary()
    assert header.profile == "ros2" and header.library.startswith("wmr_controller.recording")
    assert summary.statistics.message_count == 440 and summary.statistics.chunk_count > 5
    assert {c.compression for c in summary.chunk_indexes} == {
        "" if compression == "none" else compression
    }
    assert all(c.message_index_length > 0 for c in summary.chunk_indexes)
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    odom_channel = next(c for c in summary.channels.values() if c.topic == "/odom")
    assert odom_channel.message_encoding == "cdr"
    qos = qos_profiles.parse_qos_profiles(odom_channel.metadata["offered_qos_profiles"])
    assert qos[0].durability == "transient_local" and qos[0].deadline_ns == qos_profiles.INFINITE_NS
    assert "rosbag2" in {m.name for m in reader.iter_metadata()}

    decoded = [m for m in read_ros2_messages(str(path), topics=["/odom"])]
    assert [m.ros_msg.pose.pose.position.x for m in decoded] == [float(i) for i in range(400)]
    assert decoded[7].ros_msg.header.frame_id == "odom"

    with AnyReader([tmp_path / "bag"]) as any_reader:
        types = {c.topic: (c.msgtype, c.msgcount) for c in any_reader.connections}
        assert types == {"/odom": (ODOM, 400), "/wheel_effort_controller/commands": (ARRAY, 40)}
        times = [t for _, t, _ in any_reader.messages()]
        assert times == sorted(times) and len(times) == 440

    info = yaml.safe_load((tmp_path / "bag/metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == 440 and info["ros_distro"] == "jazzy"
    assert (
        info["relative_file_paths"] == ["bag_0.mcap"] and info["files"][0]["message_count"] == 440
    )
    assert info["starting_time"]["nanoseconds_since_epoch"] == 1_000_000_000
    assert info["duration"]["nanoseconds"] == 399 * 5_000_000
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
    }
    assert counts == {"/odom": 400, "/wheel_effort_controller/commands": 40}
    odom_meta = info["topics_with_message_count"][0]["topic_metadata"]
    assert odom_meta["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert odom_meta["type_description_hash"].startswith("RIHS01_")
    assert info["compression_format"] == "" and info["compression_mode"] == ""

    ours = list(BagReader(tmp_path / "bag"))
    assert (
        len(ours) == 440
        and ours[0].type_name == ODOM
        and ours[0].publish_time_ns == 1_000_000_000 - 1000
    )


def test_writer_refuses_unusable_folders(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(BagWriteError, match="file"):
        BagWriter(tmp_path / "file" / "bag")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "other").write_text("x")
    with pytest.raises(BagWriteError, match="not empty"):
        BagWriter(tmp_path / "full")


def test_failing_write_names_the_file(tmp_path, monkeypatch):
    writer = BagWriter(tmp_path / "bag", chunk_size=4096)
    real_write = os.write

    def disk_full(fd, data):
        if fd == writer._fd:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    monkeypatch.setattr(bag_writer_module.os, "write", disk_full)
    with pytest.raises(BagWriteError, match=r"bag_0\.mcap.*No space left"):
        for i in range(100):
            writer.write("/odom", ODOM, odometry_cdr(i), i + 1, i + 1)
    with pytest.raises(BagWriteError, match="No space left"):
        writer.write("/odom", ODOM, odometry_cdr(0), 1, 1)
    writer.close()  # does not raise the reported failure again


def _quiet_reader(path):
    return BagReader(path, on_warning=lambda text: None)


def test_truncated_files_yield_complete_chunks_and_warn(tmp_path):
    path = write_bag(tmp_path / "bag")
    data = path.read_bytes()
    chunks = [c for c in make_reader(open(path, "rb")).get_summary().chunk_indexes]
    cut_file = tmp_path / "cut.mcap"
    for cut in (len(data) - 30, chunks[3].chunk_start_offset + 100, 40, 8, 3, 0):
        cut_file.write_bytes(data[:cut])
        reader = _quiet_reader(cut_file)
        messages = list(reader)
        assert len(reader.warnings) == 1 and "recovered" in reader.warnings[0]
        if cut == chunks[3].chunk_start_offset + 100:  # mid-chunk: first three chunks survive
            assert "declares" in reader.warnings[0]
            assert len(messages) == sum(messages_per_chunk(path)[:3])
    cut_file.write_bytes(data[: len(data) - 30])
    assert len(list(_quiet_reader(cut_file))) == 440  # only the summary is lost


def messages_per_chunk(path):
    data = path.read_bytes()
    counts = []
    for index in make_reader(open(path, "rb")).get_summary().chunk_indexes:
        start = index.chunk_start_offset
        records = mcap_scan.chunk_records(data[start + 9 : start + index.chunk_length])
        counts.append(sum(op == mcap_scan.OP_MESSAGE for op, _ in mcap_scan.iter_records(records)))
    return counts


def test_wrong_magic_and_huge_lengths_are_reported_not_raised(tmp_path):
    path = write_bag(tmp_path / "bag")
    data = bytearray(path.read_bytes())
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"NOTMCAP!" + data[8:])
    reader = _quiet_reader(bad)
    assert list(reader) == [] and "bad magic" in reader.warnings[0]

    first_chunk = make_reader(open(path, "rb")).get_summary().chunk_indexes[0].chunk_start_offset
    huge = bytearray(data)
    huge[first_chunk + 1 : first_chunk + 9] = struct.pack("<Q", 2**63)
    bad.write_bytes(bytes(huge))
    reader = _quiet_reader(bad)
    assert list(reader) == [] and "declares" in reader.warnings[0]

    inflated = bytearray(data)  # chunk claims to inflate to 2**40 bytes
    inflated[first_chunk + 9 + 16 : first_chunk + 9 + 24] = struct.pack("<Q", 2**40)
    bad.write_bytes(bytes(inflated))
    reader = _quiet_reader(bad)
    # Only the first chunk is lost; channels come from the intact summary.
    assert len(list(reader)) == 440 - messages_per_chunk(path)[0]
    assert any("implausible" in w for w in reader.warnings)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(st.tuples(st.integers(0, 20_000), st.integers(0, 255)), min_size=1, max_size=8))
def test_random_corruption_never_raises(tmp_path, flips):
    folder = tmp_path / "fuzz"
    if not folder.exists():
        write_bag(folder, count=200, chunk_size=8 * 1024)
    data = bytearray((folder / "fuzz_0.mcap").read_bytes())
    for position, value in flips:
        data[position % len(data)] = value
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    assert len(list(_quiet_reader(damaged))) <= 220


class _VirtualClock:
    """A monotonic clock in ns that each reading advances by ``tick_ns`` and each sleep by
    its duration: playback's schedule without the machine's scheduling in it."""

    def __init__(self, tick_ns: int = 1_000):
        self.t_ns, self.tick_ns = 10**12, tick_ns

    def now_ns(self) -> int:
        self.t_ns += self.tick_ns
        return self.t_ns

    def sleep(self, seconds: float) -> None:
        self.t_ns += int(seconds * 1e9)


def test_playback_schedule_and_remaps(monkeypatch):
    class Message:
        def __init__(self, t):
            self.log_time_ns = t

    clock = _VirtualClock()
    monkeypatch.setattr(playback.time, "sleep", clock.sleep)
    published = []
    messages = [Message(i * 2_000_000) for i in range(200)]
    stats = playback.play(
        messages, lambda m: published.append((clock.t_ns, m)), rate=2.0, now_ns=clock.now_ns
    )
    monkeypatch.undo()
    assert [m for _, m in published] == messages and stats.published == 200
    # each at start + (log time - first log time) / rate, never early
    start = published[0][0] - stats.errors_ns[0]
    lateness = [t - (start + m.log_time_ns // 2) for t, m in published]
    assert all(0 <= e <= 5 * clock.tick_ns for e in lateness), lateness  # a few readings
    fast = playback.play([Message(i * 10**9) for i in range(5)], lambda m: None, rate=0)
    assert fast.published == 5 and fast.errors_ns == []
    assert playback.parse_remaps(["/a:=/b", " /c := /d "]) == {"/a": "/b", "/c": "/d"}
    with pytest.raises(ValueError, match="from:=to"):
        playback.parse_remaps(["/a=/b"])


def test_qos_yaml_round_trip_and_old_integer_codes():
    profile = qos_profiles.QosProfileRecord(history="keep_all", durability="transient_local")
    text = qos_profiles.to_yaml_string([profile])
    assert text.startswith("- history: keep_all\n  depth: 10\n  reliability: reliable")
    assert qos_profiles.parse_qos_profiles(text) == [profile]
    old = "- history: 1\n  depth: 5\n  reliability: 2\n  durability: 1\n  liveliness: 1\n"
    parsed = qos_profiles.parse_qos_profiles(old)[0]
    assert (parsed.reliability, parsed.durability) == ("best_effort", "transient_local")
    assert qos_profiles.parse_qos_profiles("") == []
    with pytest.raises(ValueError):
        qos_profiles.parse_qos_profiles("just text")
