"""What a bag says happened to it (recording/bag_state.py): the writer's lock (in use, not
closed), the verdict in metadata.yaml and the MCAP file, FILE compression as rosbag2 writes
it, bag_reindex's refusal and checks, a cut zstd stream, no metadata.yaml.tmp left behind."""

import errno
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytest.importorskip("rclpy")

import zstandard  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosbags.rosbag2 import Reader as RosbagsReader  # noqa: E402

from wmr_controller.recording import bag_metadata, bag_state, reindex  # noqa: E402
from wmr_controller.recording.bag_reader import BagReader, zstd_stream_end  # noqa: E402
from wmr_controller.recording.bag_writer import BagWriter  # noqa: E402
from wmr_controller.recording.errors import PartialBagError, ReindexError  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
ODOM = "nav_msgs/msg/Odometry"


def write_odometry(writer, count, start=0):
    for i in range(start, start + count):
        message = Odometry()
        message.header.stamp.sec, message.pose.pose.position.x = 100 + i, float(i)
        writer.write("/odom", ODOM, serialize_message(message), 10**9 + i, 10**9 + i)


def metadata(folder):
    return yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def embedded_record(mcap_path):
    """The custom_data of the last 'rosbag2' metadata record of an MCAP file."""
    with open(mcap_path, "rb") as stream:
        reader = make_reader(stream)
        records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    return yaml.safe_load(records[-1].metadata["serialized_metadata"])["custom_data"]


def test_a_closed_bag_holds_its_verdict_in_metadata_yaml_and_in_the_mcap_file(tmp_path):
    folder = tmp_path / "bag"
    writer = BagWriter(folder, custom_data={"scenario": "pd_digital_case1"})
    write_odometry(writer, 5)
    assert (folder / bag_state.LOCK_FILE_NAME).exists()
    assert metadata(folder)["custom_data"]["run_verdict"] == "recording"
    assert bag_state.condition(folder).state == bag_state.IN_USE  # this process holds it
    writer.close(bag_state.Verdict(bag_state.INTERRUPTED, "the run failed"))
    assert not (folder / bag_state.LOCK_FILE_NAME).exists()
    custom = metadata(folder)["custom_data"]
    assert custom == {
        "scenario": "pd_digital_case1",
        "run_verdict": "interrupted",
        "run_verdict_reason": "the run failed",
    }
    assert embedded_record(folder / "bag_0.mcap") == custom
    condition = bag_state.condition(folder)
    assert condition.usable and condition.line() == "bag verdict: interrupted (the run failed)"
    with RosbagsReader(folder) as reader:  # rosbags opens metadata.yaml with custom_data
        assert reader.message_count == 5 and reader.ros_distro == "jazzy"


def _holder(folder: Path):
    """A process that writes a bag and then waits (its lock held) until it is killed."""
    script = (
        "import sys, time\n"
        "from wmr_controller.recording.bag_writer import BagWriter\n"
        "writer = BagWriter(sys.argv[1])\n"
        "print('open', flush=True)\n"
        "time.sleep(600)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    process = subprocess.Popen(
        [sys.executable, "-c", script, str(folder)], stdout=subprocess.PIPE, text=True, env=env
    )
    assert process.stdout.readline().strip() == "open"
    return process


def test_the_lock_tells_a_bag_in_use_from_one_whose_writer_died(tmp_path):
    folder = tmp_path / "bag"
    process = _holder(folder)
    try:
        state, why = bag_state.lock_state(folder)
        assert state == bag_state.IN_USE and f"process {process.pid} holds" in why
        with pytest.raises(ReindexError, match="is being recorded .* stop the recorder first"):
            reindex.reindex(folder)
        assert (folder / "bag_0.mcap").stat().st_size > 0  # untouched
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    assert bag_state.lock_state(folder)[0] == bag_state.NOT_CLOSED
    assert bag_state.condition(folder).state == bag_state.NOT_CLOSED
    with pytest.raises(PartialBagError, match="bag verdict: not closed .* --allow-partial"):
        bag_state.require_usable(bag_state.condition(folder), folder, False)
    reports = reindex.reindex(folder)  # whole again, and said to be cut
    assert reports[0].cut and not (folder / bag_state.LOCK_FILE_NAME).exists()
    assert metadata(folder)["custom_data"]["run_verdict"] == "cut"
    assert bag_state.condition(folder).state == bag_state.CUT
    assert embedded_record(folder / "bag_0.mcap")["run_verdict"] == "cut"


def test_reindex_in_place_keeps_a_file_that_grew_while_it_was_read(tmp_path, monkeypatch):
    """The recorder writes on while bag_reindex rewrites: the rewrite is not put in place,
    the file is left as the recorder has it."""
    folder = tmp_path / "bag"
    writer = BagWriter(folder, chunk_size=2048)
    write_odometry(writer, 300)
    data = (folder / "bag_0.mcap").read_bytes()
    writer.close()
    cut = data  # as it was mid-recording: no summary, no footer
    (folder / bag_state.LOCK_FILE_NAME).unlink(missing_ok=True)
    mcap = folder / "bag_0.mcap"
    mcap.write_bytes(cut)
    validate = reindex.validate

    def validate_while_the_file_grows(path, digest):
        validate(path, digest)
        with open(mcap, "ab") as stream:  # the recorder's next chunk lands
            stream.write(b"\x05" + (0).to_bytes(8, "little"))

    monkeypatch.setattr(reindex, "validate", validate_while_the_file_grows)
    with pytest.raises(ReindexError, match="changed while it was reindexed"):
        reindex.reindex(folder)
    assert mcap.read_bytes() == cut + b"\x05" + bytes(8)  # the recorder's file, not the rewrite
    assert not list(folder.glob("*.tmp"))


def test_a_rewrite_holding_fewer_messages_than_the_original_is_not_put_in_place(tmp_path):
    folder = tmp_path / "bag"
    with BagWriter(folder) as writer:
        write_odometry(writer, 50)
    mcap = folder / "bag_0.mcap"
    before = reindex._identity(mcap)
    with pytest.raises(ReindexError, match="the rewrite holds 10 messages, the file 50"):
        reindex._check_unchanged(mcap, before, 10)
    reindex._check_unchanged(mcap, before, 50)


def test_file_compression_is_written_as_rosbag2_writes_it(tmp_path):
    folder = tmp_path / "bag"
    with BagWriter(folder, compression="none", file_compression="zstd") as writer:
        write_odometry(writer, 200)
    assert sorted(p.name for p in folder.iterdir()) == ["bag_0.mcap.zstd", "metadata.yaml"]
    info = metadata(folder)
    assert (info["compression_mode"], info["compression_format"]) == ("FILE", "zstd")
    assert info["relative_file_paths"] == ["bag_0.mcap.zstd"]
    assert info["files"][0]["path"] == "bag_0.mcap.zstd" and info["message_count"] == 200
    with RosbagsReader(folder) as theirs:  # rosbag2's conventions, read by rosbags
        assert theirs.compression_mode == "file" and theirs.compression_format == "zstd"
        xs = [raw for _, _, raw in theirs.messages()]
    with BagReader(folder) as ours:
        assert [m.data for m in ours] == [bytes(x) for x in xs] and len(xs) == 200
    raw = zstandard.ZstdDecompressor().decompress((folder / "bag_0.mcap.zstd").read_bytes())
    with open(tmp_path / "plain.mcap", "wb") as stream:
        stream.write(raw)
    with open(tmp_path / "plain.mcap", "rb") as stream:
        assert make_reader(stream).get_summary().statistics.message_count == 200


def test_a_cut_zstd_stream_says_so_even_without_a_declared_size(tmp_path):
    """rosbag2 compresses streaming: the frame declares no content size."""
    plain = tmp_path / "plain"
    with BagWriter(plain, compression="none", chunk_size=2048) as writer:
        write_odometry(writer, 400)
    data = (plain / "plain_0.mcap").read_bytes()
    folder = tmp_path / "z"
    folder.mkdir()
    compressed = folder / "z_0.mcap.zstd"
    with open(compressed, "wb") as out:
        with zstandard.ZstdCompressor().stream_writer(out, closefd=False) as stream:
            stream.write(data)
    assert zstandard.frame_content_size(compressed.read_bytes()[:18]) == -1
    assert zstd_stream_end(compressed) is None
    compressed.write_bytes(compressed.read_bytes()[: compressed.stat().st_size // 2])
    assert "is cut short" in zstd_stream_end(compressed)
    with BagReader(folder, on_warning=lambda text: None) as reader:
        recovered = list(reader)
    assert len(recovered) < 400
    assert "zstd stream ends early" in reader.incomplete[0] and "cut short" in reader.incomplete[0]
    condition = bag_state.condition(folder, reader.incomplete)
    assert condition.state == bag_state.TRUNCATED and "zstd stream ends early" in condition.reason


def test_a_failed_metadata_write_leaves_no_temporary_file(tmp_path, monkeypatch):
    folder = tmp_path / "bag"
    with BagWriter(folder) as writer:
        write_odometry(writer, 3)
    before = (folder / "metadata.yaml").read_text()
    real_write_text = Path.write_text

    def disk_full(self, text, *args, **kwargs):
        if self.name.endswith(".tmp"):
            real_write_text(self, text[:10], *args, **kwargs)  # a part, then the disk is full
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write_text(self, text, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", disk_full)
    summary = bag_metadata.BagSummary("bag_0.mcap")
    with pytest.raises(OSError, match="No space left on device"):
        bag_metadata.write_metadata_file(folder, summary)
    assert sorted(p.name for p in folder.iterdir()) == ["bag_0.mcap", "metadata.yaml"]
    assert (folder / "metadata.yaml").read_text() == before


def test_the_recorders_verdict():
    verdict = bag_state.recorder_verdict
    assert verdict(None, None, {"/odom": {"/plant_sim"}}) == bag_state.Verdict("complete")
    assert verdict(None, "completed", {}) == bag_state.Verdict("complete")
    assert verdict(None, "interrupted", {}) == bag_state.Verdict(
        "interrupted", "the run interrupted"
    )
    assert verdict("recording stopped: disk full", "completed", {}).reason == (
        "recording stopped: disk full"
    )
    foreign = {"/desired_trajectory": {"/path_publisher", "/player"}, "/odom": {"/plant_sim"}}
    assert verdict(None, "failed", foreign) == bag_state.Verdict(
        "contaminated",
        "/desired_trajectory published by /path_publisher, /player; interrupted (the run failed)",
    )
    assert bag_state.worst(bag_state.Verdict("cut", "x"), bag_state.Verdict("complete")) == (
        bag_state.Verdict("cut", "x")
    )


def test_the_publisher_ledger_counts_endpoints_named_or_not():
    """A publisher seen before rmw names its node is one publisher, and takes the name later;
    a node seen again (a second poll) is not a second publisher."""
    unknown = bag_state.PublisherLedger.UNKNOWN_NODE
    ledger = bag_state.PublisherLedger()
    ledger.note("/desired_trajectory", [([1, 2], "/", unknown)])
    ledger.note("/desired_trajectory", [([1, 2], "/", "path_publisher")])
    ledger.note("/desired_trajectory", [([1, 2], "/", unknown)])  # named once: stays named
    ledger.note("/odom", [([3], "/sim", "plant_sim")])
    ledger.note("/odom", [([3], "/sim", "plant_sim")])
    assert ledger.nodes() == {
        "/desired_trajectory": {"/path_publisher"},
        "/odom": {"/sim/plant_sim"},
    }
    assert bag_state.foreign_publishers(ledger.nodes()) == ""
    # a run that ended before its publisher was named, and a node that wrote into it
    ledger = bag_state.PublisherLedger()
    ledger.note("/desired_trajectory", [([1, 2], "/", unknown), ([9], "/", "intruder")])
    assert bag_state.foreign_publishers(ledger.nodes()) == (
        "/desired_trajectory published by /intruder, an unnamed node (0102)"
    )


def test_the_run_status_file(tmp_path):
    status = tmp_path / "run_status"
    assert bag_state.read_run_status("") is None
    assert bag_state.read_run_status(str(status)) is None  # absent
    status.write_text("interrupted\n")
    assert bag_state.read_run_status(str(status)) == "interrupted"
    status.write_text("nonsense")
    assert bag_state.read_run_status(str(status)) is None


def test_a_bag_of_another_writer_is_judged_by_its_files(tmp_path):
    folder = tmp_path / "bag"
    with BagWriter(folder) as writer:
        write_odometry(writer, 3)
    info = yaml.safe_load((folder / "metadata.yaml").read_text())
    info["rosbag2_bagfile_information"]["custom_data"] = None
    (folder / "metadata.yaml").write_text(yaml.safe_dump(info))
    assert bag_state.condition(folder) == bag_state.Condition(bag_state.UNKNOWN)
    assert bag_state.condition(folder).usable
    assert not bag_state.condition(folder, ["x: file ends without summary/footer"]).usable


@pytest.mark.parametrize("state", ["cut", "contaminated"])
def test_cut_and_contaminated_bags_are_refused_unless_partial(tmp_path, state):
    folder = tmp_path / "bag"
    with BagWriter(folder) as writer:
        write_odometry(writer, 3)
        writer.close(bag_state.Verdict(state, "why"))
    condition = bag_state.condition(folder)
    with pytest.raises(PartialBagError, match=f"^{folder}: bag verdict: {state} \\(why\\)"):
        bag_state.require_usable(condition, folder, allow_partial=False)
    assert bag_state.require_usable(condition, folder, allow_partial=True) is condition
