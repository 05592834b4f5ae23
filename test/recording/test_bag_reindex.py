"""bag_reindex: a recorder killed with SIGKILL leaves a bag that, reindexed, every reader
opens: rosbags, mcap's own reader (through the summary) and mcap_ros2 (decoding)."""

import hashlib
import os
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from mcap.exceptions import McapError  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap.writer import Writer as McapWriter  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.rosbag2 import Reader as RosbagsReader  # noqa: E402

from wmr_controller.recording import reindex as reindex_module  # noqa: E402
from wmr_controller.recording.bag_reader import BagReader  # noqa: E402
from wmr_controller.recording.bag_writer import BagWriter  # noqa: E402
from wmr_controller.recording.reindex import ReindexError, reindex  # noqa: E402
from wmr_controller.recording.schemas import build_schema_text  # noqa: E402

with warnings.catch_warnings():  # mcap_ros2.reader imports a deprecated mcap_ros1 module
    warnings.simplefilter("ignore", DeprecationWarning)
    from mcap_ros2.reader import read_ros2_messages

REPO = Path(__file__).resolve().parents[2]
ODOM = "nav_msgs/msg/Odometry"
SHARED_WBAG = next(
    (
        p
        for p in (
            REPO.parent / "shared/rosbag2_test_bags/wbag",
            REPO.parents[1] / "shared/rosbag2_test_bags/wbag",
            Path("/work/shared/rosbag2_test_bags/wbag"),
        )
        if (p / "metadata.yaml").is_file()
    ),
    None,
)


def odometry(i: int) -> Odometry:
    message = Odometry()
    message.header.stamp = Time(sec=70 + i // 1000, nanosec=(i % 1000) * 1_000_000)
    message.header.frame_id = "odom"
    message.pose.pose.position.x = 0.25 * i
    return message


def recovered(bag):
    """(topic, log time, publish time, bytes) of what the tolerant reader gets."""
    with BagReader(bag, on_warning=lambda text: None) as reader:
        return [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in reader]


def run_cli(*args):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run(
        [sys.executable, "-m", "wmr_controller.tools.bag_reindex", *map(str, args)],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


def assert_complete_everywhere(folder: Path, expected):
    """rosbags, mcap's reader with its summary and mcap_ros2 all read ``expected``."""
    files = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert files["message_count"] == len(expected)
    total = 0
    for name in files["relative_file_paths"]:
        with open(folder / name, "rb") as stream:
            reader = make_reader(stream)
            summary = reader.get_summary()
            count = sum(1 for _ in reader.iter_messages(log_time_order=False))
            assert summary is not None and (summary.chunk_indexes or count == 0)
            assert summary.statistics.message_count == count
            total += count
    assert total == len(expected)
    with RosbagsReader(folder) as theirs:
        got = sorted((c.topic, t, bytes(raw)) for c, t, raw in theirs.messages())
    assert got == sorted((m[0], m[1], m[3]) for m in expected)


def _record_and_kill(tmp_path, ros_context, count=1500):
    folder = tmp_path / "bag"
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_context.test_domain_id), PYTHONPATH=str(REPO))
    command = [sys.executable, "-m", "wmr_controller.nodes.recorder_node", "--ros-args"]
    command += ["-p", f"output:={folder}", "-p", "topics:=['/odom']", "-p", "chunk_size:=16384"]
    process = subprocess.Popen(
        command, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    node = rclpy.create_node("odom_source", context=ros_context)
    publisher = node.create_publisher(Odometry, "/odom", 10)
    try:
        deadline = time.monotonic() + 30
        while publisher.get_subscription_count() == 0:
            assert time.monotonic() < deadline, "recorder never subscribed"
            time.sleep(0.05)
        for i in range(count):
            publisher.publish(odometry(i))
            time.sleep(0.0005)
        deadline = time.monotonic() + 30  # wait until half of it is on disk, then kill
        while len(recovered(folder)) < count // 2:
            assert time.monotonic() < deadline, "recorder wrote too little"
            time.sleep(0.1)
        process.kill()
        process.communicate(timeout=20)
    finally:
        node.destroy_node()
        if process.poll() is None:
            process.kill()
    return folder


def test_sigkilled_recording_is_reindexed_for_every_reader(ros_context, tmp_path):
    folder = _record_and_kill(tmp_path, ros_context)
    mcap = folder / "bag_0.mcap"
    before = recovered(folder)
    assert len(before) > 100
    # as the recorder left it: only the tolerant reader opens it
    with pytest.raises(Exception, match="[Mm]agic|length|[Ee]nd"):
        with AnyReader([folder]) as reader:
            list(reader.messages())
    with pytest.raises(McapError):  # RecordLengthLimitExceeded or InvalidMagic
        with open(mcap, "rb") as stream:
            make_reader(stream).get_summary()

    result = run_cli(folder)
    assert result.returncode == 0, result.stderr
    assert f"bag_0.mcap: rewritten, {len(before)} messages" in result.stdout
    assert not list(folder.glob("*.tmp"))
    assert recovered(folder) == before  # nothing that was readable is lost or changed
    assert_complete_everywhere(folder, before)
    with AnyReader([folder]) as reader:  # decodes (the schema and type hash agree)
        xs = [
            reader.deserialize(raw, c.msgtype).pose.pose.position.x
            for c, _, raw in reader.messages()
        ]
    assert xs == [deserialize_message(m[3], Odometry).pose.pose.position.x for m in before]
    decoded = list(read_ros2_messages(str(mcap)))
    assert [m.ros_msg.pose.pose.position.x for m in decoded] == xs
    assert [m.publish_time_ns for m in decoded] == [m[2] for m in before]  # header stamps
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    (topic,) = info["topics_with_message_count"]
    assert topic["message_count"] == len(before) and topic["topic_metadata"]["type"] == ODOM
    assert info["starting_time"]["nanoseconds_since_epoch"] == before[0][1]
    assert info["duration"]["nanoseconds"] == before[-1][1] - before[0][1]

    again = run_cli(folder)  # a complete bag is kept as it is
    assert again.returncode == 0 and "bag_0.mcap: kept" in again.stdout


def _crashed_bag(folder: Path, count=600) -> Path:
    """A BagWriter bag whose file is cut inside its last chunks, as a crash leaves it."""
    with BagWriter(folder, chunk_size=8192) as writer:
        for i in range(count):
            t = 10**18 + i * 1_000_000
            writer.write("/odom", ODOM, serialize_message(odometry(i)), t, t + 7)
    mcap = folder / f"{folder.name}_0.mcap"
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.8)])
    return mcap


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_output_folder_leaves_the_input_untouched(tmp_path):
    mcap = _crashed_bag(tmp_path / "bag")
    before, input_hash = recovered(tmp_path / "bag"), digest(mcap)
    (tmp_path / "fixed").mkdir()  # an empty folder is accepted
    result = run_cli(tmp_path / "bag", "--output", tmp_path / "fixed", "--compression", "lz4")
    assert result.returncode == 0, result.stderr
    assert digest(mcap) == input_hash
    assert recovered(tmp_path / "fixed") == before
    assert_complete_everywhere(tmp_path / "fixed", before)
    with open(tmp_path / "fixed/bag_0.mcap", "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert {c.compression for c in summary.chunk_indexes} == {"lz4"}
    refused = run_cli(tmp_path / "bag", "--output", tmp_path / "fixed")  # not empty now
    assert refused.returncode == 1 and "not an empty folder" in refused.stderr


def test_a_rewrite_that_fails_validation_keeps_the_input(tmp_path, monkeypatch):
    mcap = _crashed_bag(tmp_path / "bag")
    input_hash = digest(mcap)
    real_validate = reindex_module.validate

    def validate_a_damaged_copy(path, expected):
        with open(path, "rb") as stream:
            chunk = make_reader(stream).get_summary().chunk_indexes[0]
        data = bytearray(path.read_bytes())
        middle = chunk.chunk_start_offset + chunk.chunk_length // 2  # inside a chunk's data
        data[middle] ^= 0xFF
        path.write_bytes(bytes(data))
        real_validate(path, expected)

    monkeypatch.setattr(reindex_module, "validate", validate_a_damaged_copy)
    with pytest.raises(ReindexError, match="validation failed"):
        reindex(tmp_path / "bag")
    assert digest(mcap) == input_hash
    assert sorted(p.name for p in (tmp_path / "bag").iterdir()) == ["bag_0.mcap", "metadata.yaml"]


def test_an_intact_bag_is_kept_and_its_metadata_rebuilt(tmp_path):
    folder = tmp_path / "bag"
    with BagWriter(folder, chunk_size=4096) as writer:
        for i in range(300):
            writer.write("/odom", ODOM, serialize_message(odometry(i)), 10 + i, 10 + i)
            if i % 3 == 0:
                writer.write("/odom_slow", ODOM, serialize_message(odometry(i)), 11 + i, 11 + i)
    original = yaml.safe_load((folder / "metadata.yaml").read_text())
    (folder / "metadata.yaml").unlink()
    mcap_hash = digest(folder / "bag_0.mcap")
    reports = reindex(folder)
    assert [(r.name, r.action, r.messages) for r in reports] == [("bag_0.mcap", "kept", 400)]
    assert digest(folder / "bag_0.mcap") == mcap_hash
    rebuilt = yaml.safe_load((folder / "metadata.yaml").read_text())
    assert rebuilt == original  # the same description as the writer's own


@pytest.mark.skipif(SHARED_WBAG is None, reason="rosbag2's test bags are not here")
def test_multi_file_bag_with_a_cut_last_file(tmp_path):
    folder = tmp_path / "wbag"
    shutil.copytree(SHARED_WBAG, folder)
    for path in folder.iterdir():
        path.chmod(0o644)
    last = folder / "wbag_4.mcap"
    with open(last, "rb") as stream:
        summary = make_reader(stream).get_summary()
    (chunk,) = summary.chunk_indexes  # one chunk: cut inside it, the file's messages are gone
    data = last.read_bytes()
    last.write_bytes(data[: chunk.chunk_start_offset + chunk.chunk_length // 2])
    before = recovered(folder)
    assert len(before) == 6074 - summary.statistics.message_count
    reports = reindex(folder)
    assert [r.action for r in reports] == ["kept"] * 4 + ["rewritten"]
    assert recovered(folder) == before
    assert_complete_everywhere(folder, before)
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert [f["path"] for f in info["files"]] == [f"wbag_{i}.mcap" for i in range(5)]
    assert sum(f["message_count"] for f in info["files"]) == len(before)


def test_attachments_and_metadata_records_survive(tmp_path):
    path = tmp_path / "plain.mcap"
    with open(path, "wb") as stream:
        writer = McapWriter(stream, chunk_size=2048)
        writer.start("ros2", "somebody")
        schema = writer.register_schema(ODOM, "ros2msg", build_schema_text(ODOM).encode())
        channel = writer.register_channel("/odom", "cdr", schema, {"offered_qos_profiles": ""})
        writer.add_attachment(5, 6, "calibration.yaml", "text/yaml", b"k: 1\n")
        writer.add_metadata("run", {"operator": "ada"})
        for i in range(200):
            writer.add_message(channel, 100 + i, serialize_message(odometry(i)), 100 + i, i)
        writer.finish()
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 200])  # summary and footer gone
    before = recovered(path)
    reports = reindex(path)  # a bare file: rewritten in place, no metadata.yaml
    assert reports[0].action == "rewritten" and reports[0].messages == len(before) == 200
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plain.mcap"]
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        assert reader.get_header().library == "somebody; reindexed: bag_reindex"
        (attachment,) = list(reader.iter_attachments())
        assert (attachment.name, attachment.media_type, attachment.data) == (
            "calibration.yaml",
            "text/yaml",
            b"k: 1\n",
        )
        assert (attachment.create_time, attachment.log_time) == (5, 6)
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        sequences = [m.sequence for _, _, m in reader.iter_messages(log_time_order=False)]
    assert records["run"] == {"operator": "ada"} and "rosbag2" in records
    assert sequences == list(range(200))
    assert recovered(path) == before


def test_cli_help_and_one_line_errors(tmp_path):
    helped = run_cli("--help")
    assert helped.returncode == 0 and "--output" in helped.stdout
    (tmp_path / "junk.mcap").write_bytes(b"definitely not an mcap file")
    compressed = tmp_path / "compressed"
    compressed.mkdir()
    (compressed / "b_0.mcap.zstd").write_bytes(b"\x28\xb5\x2f\xfd" + b"\x00" * 20)
    for target, words in [
        (tmp_path / "nothing", "no bag"),
        (tmp_path / "junk.mcap", "bad magic"),
        (compressed, "compressed bag"),
    ]:
        result = run_cli(target)
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 1 and len(lines) == 1, result.stderr
        assert lines[0].startswith("bag_reindex: ") and words in lines[0], lines[0]
    assert (tmp_path / "junk.mcap").read_bytes() == b"definitely not an mcap file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["compressed", "junk.mcap"]
