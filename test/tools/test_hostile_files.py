"""Hostile files: malformed, truncated, huge or malicious scenario, robot and bag files.

The executables run as subprocesses (``python -m``, the repository on PYTHONPATH) under a
2 GiB address-space limit and a timeout: each bad file must give one readable line on stderr
and a non-zero exit, never a traceback, a hang or a huge allocation. The bag writer and
reader are fuzzed in-process (hypothesis).
"""

import os
import re
import resource
import struct
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml
from conftest import fresh_domain_id
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wmr_controller.common.yaml_io import (
    MAX_YAML_NODES,
    YamlTooLargeError,
    safe_load,
    safe_load_bounded,
)

REPO = Path(__file__).resolve().parents[2]
GOOD_SCENARIO = (REPO / "config" / "paper" / "pd_digital_case1.yaml").read_text()
GIB = 1 << 30
BOMB_ANCHORS = ['  - &a ["x","x","x","x","x","x","x","x","x"]'] + [
    f"  - &{n} [{','.join(['*' + p] * 9)}]" for p, n in zip("abcdefgh", "bcdefghi", strict=True)
]
BOMB = "notes:\n" + "\n".join(BOMB_ANCHORS) + "\n"  # 9^9 = 387 million strings once expanded


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (2 * GIB, 2 * GIB))


def run_module(module, args, cwd, timeout=60, domain=None):
    domain = fresh_domain_id() if domain is None else domain
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_DOMAIN_ID=str(domain))
    return subprocess.run(
        [sys.executable, "-m", module, *map(str, args)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=_limit_memory,
    )


OFFLINE = "wmr_controller.tools."  # the tools run here join no ROS graph


def run_all(jobs):
    """{id: CompletedProcess} of (id, module, args, cwd) jobs, four at a time: each node on a
    domain of its own, the offline tools all on one (a domain each held dozens of the suite's
    range at once)."""
    start, shared = time.monotonic(), fresh_domain_id()

    def run(job):
        key, module, *rest = job
        return key, run_module(module, *rest, domain=shared if module.startswith(OFFLINE) else None)

    with ThreadPoolExecutor(max_workers=4) as pool:
        results = dict(pool.map(run, jobs))
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"\n{len(jobs)} runs in {time.monotonic() - start:.1f} s, peak RSS {peak_mb:.0f} MB")
    return results


def assert_one_error_line(result, prog, *words):
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode != 0, result.stderr
    assert "Traceback" not in result.stderr, result.stderr[-2000:]
    assert len(lines) == 1, result.stderr[-2000:]
    assert lines[0].startswith(f"{prog}: "), lines[0]
    assert all(w in lines[0] for w in words), lines[0]


def sparse_file(path, size, head=b""):
    """A file of ``size`` bytes that takes no disk space beyond ``head``."""
    with open(path, "wb") as stream:
        stream.write(head)
        stream.truncate(size)
    return path


# ---- scenario and robot files: experiment, tune ----------------------------------------------
def scenario_with(**replace) -> str:
    lines = GOOD_SCENARIO.splitlines()
    for key, value in replace.items():
        lines = [f"{key}: {value}" if line.startswith(f"{key}:") else line for line in lines]
    return "\n".join(lines) + "\n"


def robot_file(**values) -> str:
    robot = yaml.safe_load((REPO / "config" / "bearcat_iii.yaml").read_text())
    robot["/**"]["ros__parameters"]["robot"].update(values)
    return yaml.safe_dump(robot)


SCENARIOS = {  # name: (text | bytes | (size, head) for a sparse file, words of the error line)
    "syntax": (GOOD_SCENARIO.replace("x: {p: 2.0", "x: {p: [2.0"), ["not valid YAML", "line"]),
    "truncated": (GOOD_SCENARIO[: len(GOOD_SCENARIO) // 2], ["scenario"]),
    "binary": (bytes(range(256)) * 64, ["not a UTF-8 text file"]),
    "empty": ("", ["expected a mapping"]),
    "a list": ("- 1\n- 2\n", ["expected a mapping"]),
    "billion laughs": (
        "\n".join(line for line in GOOD_SCENARIO.splitlines() if not line.startswith("notes"))
        + "\n"
        + BOMB
        + "description: *i\n",
        ["refused", "aliases"],
    ),
    "recursive alias": ("&a [*a]\n", ["refused"]),
    "deep nesting": ("a: " + "[" * 100_000 + "]" * 100_000 + "\n", ["refused", "deep"]),
    "over 1 MiB": ("#" + " " * (2 << 20) + "\n" + GOOD_SCENARIO, ["refused", "larger than"]),
    "sparse 3 GiB": ((3 * GIB, GOOD_SCENARIO.encode()), ["refused", "larger than"]),
    "duration 1e9 s": (scenario_with(duration="1.0e+9"), ["duration", "<= 1e+07"]),
    "step 1e-300 s": (scenario_with(integration_step="1.0e-300"), ["integration_step", ">= 1e-06"]),
    "duration twice": (GOOD_SCENARIO + "duration: 5.0\n", ["duplicate key 'duration'", "line"]),
    "duration inf": (scenario_with(duration=".inf"), ["duration", "finite"]),
    "duration text": (scenario_with(duration="ten"), ["duration", "number"]),
    "robot bomb": (scenario_with(robot="bomb_robot.yaml"), ["robot", "refused"]),
    "robot empty": (scenario_with(robot="empty_robot.yaml"), ["robot", "ros__parameters"]),
    "robot mass < 0": (scenario_with(robot="negative_robot.yaml"), ["robot.mass"]),
    "robot mass nan": (scenario_with(robot="nan_robot.yaml"), ["robot.mass"]),
    "robot missing": (scenario_with(robot="no_such_robot.yaml"), ["file not found"]),
}
ROBOTS = {
    "bomb_robot.yaml": BOMB + "x: *i\n",
    "empty_robot.yaml": "{}\n",
    "negative_robot.yaml": robot_file(mass=-1.0),
    "nan_robot.yaml": robot_file(mass=float("nan")),
}


def write(path, content):
    if isinstance(content, tuple):
        return sparse_file(path, *content)
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


@pytest.fixture(scope="module")
def scenario_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("scenarios")
    for name, text in ROBOTS.items():
        write(tmp / name, text)
    jobs = []
    for i, (name, (content, _)) in enumerate(SCENARIOS.items()):
        path = write(tmp / f"scenario_{i}.yaml", content)
        out = tmp / f"out_{i}"
        jobs.append(
            (("experiment", name), "wmr_controller.tools.experiment", [path, "--output", out])
        )
        jobs.append(
            (("tune", name), "wmr_controller.tools.tune", [path, "--output", f"{out}.yaml"])
        )
    good = write(tmp / "good.yaml", GOOD_SCENARIO)
    unwritable = ["--duration", "0.05", "--no-plots", "--output", "/proc/no/such/dir"]
    jobs.append(
        (
            ("experiment", "output under /proc"),
            "wmr_controller.tools.experiment",
            [good, *unwritable],
        )
    )
    return run_all([(key, module, args, tmp) for key, module, args in jobs])


@pytest.mark.process("runs the executables on hostile files, as subprocesses")
@pytest.mark.timeout(300)
@pytest.mark.parametrize("prog", ["experiment", "tune"])
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_a_bad_scenario_gives_one_line_and_exit_2(scenario_runs, prog, name):
    result = scenario_runs[(prog, name)]
    assert result.returncode == 2, result.stderr[-2000:]
    assert_one_error_line(result, prog, *SCENARIOS[name][1])


@pytest.mark.process("runs the executables on hostile files, as subprocesses")
def test_an_unwritable_output_gives_one_line(scenario_runs):
    assert_one_error_line(scenario_runs[("experiment", "output under /proc")], "experiment")


# ---- the bounded YAML loader ------------------------------------------------------------------
yaml_data = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=False), st.text()),
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=5), inner, max_size=5)
    ),
    max_leaves=30,
)


@settings(max_examples=200, deadline=None, database=None)
@given(yaml_data, st.booleans())
def test_bounded_loader_reads_what_safe_load_reads(data, shared):
    """Below its limits it is the unbounded loader (the same value, aliases included), and
    that is yaml.safe_load but for YAML 1.2 floats (``0E0``: a string to PyYAML's 1.1)."""
    document = [data, data] if shared else data  # safe_dump writes an anchor for a shared list
    text = yaml.safe_dump(document)
    value = safe_load_bounded(text)
    assert value == safe_load(text)
    if not re.search(r"(?m)(^|[\s\[{,:-])[-+]?[.0-9][0-9.]*[eE]", text):  # no 1.2-only float
        assert value == yaml.safe_load(text)


def test_bounded_loader_counts_expanded_nodes():
    def wide(uses):  # a list of 999 numbers (1000 nodes), used `uses` times more
        return "a: &a [" + "1, " * 998 + "1]\nb: [" + "*a, " * (uses - 1) + "*a]\n"

    # nodes: the mapping, its two keys, the list once plus `uses` times, b's own list
    assert len(safe_load_bounded(wide(98))["b"]) == 98  # 1 + 2 + 1000 * 99 + 1 = 99004
    with pytest.raises(YamlTooLargeError, match="aliases"):
        safe_load_bounded(wide(100))  # 101004 > MAX_YAML_NODES
    assert MAX_YAML_NODES == 100_000


# ---- bag files: bag_report, player, recorder --------------------------------------------------
def good_bag(folder, samples=60, chunk_size=2048):
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from wmr_controller.recording.bag_writer import BagWriter

    with BagWriter(folder, compression="none", chunk_size=chunk_size) as writer:
        for i in range(samples):
            t = (100 + i) * 10**9 // 50
            odom, err = Odometry(), JointState(name=["x", "y", "theta"])
            odom.header.stamp.sec, odom.header.stamp.nanosec = divmod(t, 10**9)
            err.header.stamp = odom.header.stamp
            odom.pose.pose.orientation.w = 1.0
            err.position, err.velocity, err.effort = [0.1, 0.2, 0.3], [0.0] * 3, [1.0] * 3
            writer.write("/odom", "nav_msgs/msg/Odometry", serialize_message(odom), t, t)
            writer.write(
                "/tracking_error", "sensor_msgs/msg/JointState", serialize_message(err), t, t
            )
    return folder


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    pytest.importorskip("rclpy")
    from wmr_controller.recording.bag_writer import BagWriter
    from wmr_controller.recording.mcap_scan import MAGIC

    tmp = tmp_path_factory.mktemp("bags")
    good = good_bag(tmp / "good")
    data = (good / "good_0.mcap").read_bytes()
    paths = {"cut in the middle": write(tmp / "cut.mcap", data[: len(data) // 2])}
    paths["wrong magic"] = write(tmp / "magic.mcap", b"\0" * 8 + data[8:])
    paths["empty file"] = write(tmp / "empty.mcap", b"")
    paths["random bytes"] = write(tmp / "random.mcap", os.urandom(200_000))
    paths["cut in the header"] = write(tmp / "header.mcap", data[:20])
    paths["record of 2^63 bytes"] = write(tmp / "huge.mcap", MAGIC + struct.pack("<BQ", 6, 2**63))
    paths["record of 2.5 GB, sparse"] = sparse_file(
        tmp / "sparse.mcap", 3 * GIB, MAGIC + struct.pack("<BQ", 6, 5 * GIB // 2)
    )
    paths["footer pointing at 3 GB"] = sparse_file(tmp / "footer.mcap", 3 * GIB, data[:9])
    with open(paths["footer pointing at 3 GB"], "r+b") as stream:  # a footer: summary at 9
        stream.seek(3 * GIB - 37)
        stream.write(struct.pack("<BQQQI", 2, 20, 9, 0, 0) + MAGIC)
    for name, metadata in {
        "garbage metadata.yaml": os.urandom(500),
        "billion laughs metadata.yaml": BOMB
        + "rosbag2_bagfile_information: {relative_file_paths: *i}\n",
        "a 5000-char file name": "rosbag2_bagfile_information: {relative_file_paths: ["
        + "x" * 5000
        + "]}\n",
        "file names not a list": "rosbag2_bagfile_information: {relative_file_paths: 5}\n",
        "sparse 3 GiB metadata.yaml": (3 * GIB, b"rosbag2_bagfile_information:\n"),
    }.items():
        folder = tmp / name.replace(" ", "_")
        folder.mkdir()
        write(folder / "metadata.yaml", metadata)
        paths[name] = folder
    with BagWriter(tmp / "garbage_cdr", compression="none") as writer:
        for i in range(20):
            writer.write("/odom", "nav_msgs/msg/Odometry", os.urandom(40 + i), i, i)
            writer.write("/tracking_error", "sensor_msgs/msg/JointState", os.urandom(i), i, i)
    paths["undecodable messages"] = tmp / "garbage_cdr"
    paths["no such path"] = tmp / "nothing_here"
    jobs = []
    for name, path in paths.items():
        jobs.append(
            (
                ("bag_report", name),
                "wmr_controller.tools.bag_report",
                [path, "--output", tmp / "r", "--no-plots"],
            )
        )
        if name == "cut in the middle":  # refused as truncated unless --allow-partial
            args = [path, "--output", tmp / "r", "--no-plots", "--allow-partial"]
            jobs.append((("bag_report partial", name), "wmr_controller.tools.bag_report", args))
        player = ["--ros-args", "-p", f"bag:={path}", "-p", "rate:=0.0"]
        player += ["-p", "wait_for_subscribers:=0"]  # nobody listens: play anyway
        jobs.append((("player", name), "wmr_controller.nodes.player_node", player))
    (tmp / "a_file").write_text("")
    full = tmp / "not_empty"
    full.mkdir()
    (full / "x").write_text("x")
    for name, output in {
        "under /proc": "/proc/no/such/bag",
        "a file as parent": tmp / "a_file" / "bag",
        "a folder in use": full,
    }.items():
        args = ["--ros-args", "-p", f"output:={output}", "-p", "topics:=['/odom']"]
        jobs.append((("recorder", name), "wmr_controller.nodes.recorder_node", args))
    return run_all([(key, module, args, tmp) for key, module, args in jobs])


BAD_BAGS = {
    "wrong magic": "bad magic",
    "empty file": "bad magic",
    "random bytes": "",
    "cut in the header": "",
    "record of 2^63 bytes": "declares",
    "record of 2.5 GB, sparse": "declares",
    "footer pointing at 3 GB": "",
    "garbage metadata.yaml": "no .mcap file",
    "billion laughs metadata.yaml": "no .mcap file",
    "a 5000-char file name": "no .mcap file",
    "file names not a list": "no .mcap file",
    "sparse 3 GiB metadata.yaml": "no .mcap file",
    "undecodable messages": "undecodable",
    "no such path": "no bag at",
}
PLAYER_OK = {"undecodable messages"}  # it holds messages: the player plays their bytes


@pytest.mark.process("runs the executables on hostile files, as subprocesses")
@pytest.mark.timeout(300)
@pytest.mark.parametrize("name", list(BAD_BAGS))
def test_bag_report_on_a_bad_bag_gives_one_line(bags, name):
    assert_one_error_line(bags[("bag_report", name)], "bag_report", BAD_BAGS[name])


@pytest.mark.process("runs the executables on hostile files, as subprocesses")
@pytest.mark.parametrize("name", sorted(set(BAD_BAGS) - PLAYER_OK))
def test_player_on_a_bad_bag_gives_one_line(bags, name):
    assert_one_error_line(bags[("player", name)], "player", BAD_BAGS[name])


@pytest.mark.process("runs the executables on hostile files, as subprocesses")
def test_a_cut_bag_is_reported_and_played_as_far_as_it_goes(bags):
    """bag_report refuses a truncated bag in one line unless --allow-partial (a report on half
    the data must not look whole); then, like the player, it uses what is there."""
    assert_one_error_line(bags[("bag_report", "cut in the middle")], "bag_report", "truncated")
    report, player = (
        bags[("bag_report partial", "cut in the middle")],
        bags[("player", "cut in the middle")],
    )
    assert report.returncode == 0 and player.returncode == 0, report.stderr + player.stderr
    warnings = [line for line in report.stderr.splitlines() if line.strip()]
    assert warnings and all(w.startswith("bag_report: warning: ") for w in warnings)
    assert "declares" in warnings[0]
    assert "recovered" in player.stderr and "Traceback" not in player.stderr


@pytest.mark.process("runs the executables on hostile files, as subprocesses")
@pytest.mark.parametrize("name", ["under /proc", "a file as parent", "a folder in use"])
def test_recorder_on_an_unusable_output_gives_one_line(bags, name):
    assert_one_error_line(bags[("recorder", name)], "recorder", "bag")


# ---- the bag writer and reader, fuzzed ---------------------------------------------------------
TOPICS = {"/odom": "nav_msgs/msg/Odometry", "/chatter": "std_msgs/msg/String"}
FUZZ = settings(
    max_examples=60, deadline=None, database=None, suppress_health_check=list(HealthCheck)
)
message = st.tuples(
    st.sampled_from(sorted(TOPICS)),
    st.binary(max_size=200),
    st.integers(0, 2**63 - 1),
    st.integers(0, 2**63 - 1),
)


@FUZZ
@given(
    st.lists(message, max_size=40),
    st.sampled_from(["none", "zstd", "lz4"]),
    st.sampled_from([64, 1024, 1 << 20]),
)
def test_any_messages_read_back_exactly(tmp_path_factory, messages, compression, chunk_size):
    pytest.importorskip("mcap")
    from wmr_controller.recording.bag_reader import BagReader
    from wmr_controller.recording.bag_writer import BagWriter

    folder = tmp_path_factory.mktemp("roundtrip") / "bag"
    with BagWriter(folder, compression=compression, chunk_size=chunk_size) as writer:
        for topic, data, log_time, publish_time in messages:
            writer.write(topic, TOPICS[topic], data, log_time, publish_time)
    reader = BagReader(folder, on_warning=lambda w: pytest.fail(w))
    got = [(m.topic, m.data, m.log_time_ns, m.publish_time_ns) for m in reader]
    assert got == messages
    assert all(m.type_name == TOPICS[m.topic] for m in BagReader(folder))


@pytest.fixture(scope="module")
def fuzz_source(tmp_path_factory):
    from wmr_controller.recording.bag_writer import BagWriter

    folder = tmp_path_factory.mktemp("source") / "bag"
    sent = [(t, bytes([i]) * (i % 37), i, i + 1) for i, t in enumerate(sorted(TOPICS) * 20)]
    with BagWriter(folder, compression="zstd", chunk_size=256) as writer:
        for topic, data, log_time, publish_time in sent:
            writer.write(topic, TOPICS[topic], data, log_time, publish_time)
    return (folder / "bag_0.mcap").read_bytes(), sent


def _read(path):
    from wmr_controller.recording.bag_reader import BagReader

    return [
        (m.topic, m.data, m.log_time_ns, m.publish_time_ns)
        for m in BagReader(path, on_warning=lambda w: None)
    ]


@FUZZ
@given(st.data())
def test_damage_costs_at_most_what_follows_it(tmp_path_factory, fuzz_source, data):
    """Flipped bytes, a cut, inserted garbage: the reader never raises, and it returns at
    least what a file cut at the first damaged byte gives, which is a prefix of what was
    written."""
    original, sent = fuzz_source
    damaged = bytearray(original)
    edits = data.draw(
        st.lists(
            st.tuples(st.integers(0, len(original) - 1), st.integers(0, 255), st.booleans()),
            min_size=1,
            max_size=4,
        )
    )
    first = len(original)
    for position, byte, insert in edits:
        if insert:
            damaged.insert(position, byte)
        elif damaged[position] != byte:
            damaged[position] = byte
        else:
            continue
        first = min(first, position)
    cut = data.draw(st.one_of(st.none(), st.integers(0, len(damaged))))
    if cut is not None:
        del damaged[cut:]
        first = min(first, cut)
    folder = tmp_path_factory.mktemp("damaged")
    (folder / "damaged.mcap").write_bytes(damaged)
    (folder / "cut.mcap").write_bytes(original[:first])
    got, before_damage = _read(folder / "damaged.mcap"), _read(folder / "cut.mcap")
    assert before_damage == sent[: len(before_damage)]
    # payload and times: a damaged summary may name a channel wrongly, never lose a message
    assert [m[1:] for m in got[: len(before_damage)]] == [m[1:] for m in before_damage]


def test_player_skips_topics_it_cannot_publish(ros_context, tmp_path):
    """A bag naming an invalid topic or a malformed type: those topics are skipped, with a
    reason each; the others play."""
    from mcap.writer import Writer
    from rclpy.parameter import Parameter

    from wmr_controller.nodes.player_node import PlayerNode

    empty_string = b"\x00\x01\x00\x00\x01\x00\x00\x00\x00"  # CDR of std_msgs/String("")
    with open(tmp_path / "names.mcap", "wb") as stream:
        writer = Writer(stream)
        writer.start("ros2", "test")
        for topic, type_name in [
            ("bad topic!", "std_msgs/msg/String"),
            ("/typo", "std_msgs/String/msg/x"),
            ("/fine", "std_msgs/msg/String"),
        ]:
            schema = writer.register_schema(type_name, "ros2msg", b"string data")
            channel = writer.register_channel(topic, "cdr", schema)
            writer.add_message(channel, 1, empty_string, 1)
        writer.finish()
    overrides = [
        Parameter("bag", value=str(tmp_path / "names.mcap")),
        Parameter("wait_for_subscribers", value=0),
    ]
    node = PlayerNode(context=ros_context, parameter_overrides=overrides)
    assert set(node.skipped_topics) == {"bad topic!", "/typo"}
    assert "cannot publish" in node.skipped_topics["bad topic!"]
    assert list(node.publishers_by_topic) == ["/fine"]
    assert node.run().summary()["messages"] == 1
    node.destroy_node()
