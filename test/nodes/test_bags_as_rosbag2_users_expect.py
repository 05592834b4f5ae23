"""Bags and the player as a rosbag2 user expects them, through the processes (issue 32): the
player plays to whoever listens and fails loudly on nothing, the recorder records what the
publishers offered and refuses what it cannot record, a bag being written is protected, a
bag says what happened to it."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from bag_listener import bag_messages  # noqa: E402
from conftest import fresh_domain_id  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap.writer import Writer as McapWriter  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.rosbag2 import Reader as RosbagsReader  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from wmr_controller.common.topics import CONTRACT  # noqa: E402
from wmr_controller.nodes.qos import contract_qos  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "run_closed_loop.sh"
TALKER = Path("/work/shared/rosbag2_test_bags/talker")
for candidate in (
    REPO.parent / "shared/rosbag2_test_bags",
    REPO.parents[1] / "shared/rosbag2_test_bags",
):
    if (candidate / "talker").is_dir():
        TALKER = candidate / "talker"
needs_install = pytest.mark.skipif(
    not (REPO / "install/wmr_controller/lib/wmr_controller/plant_sim").exists(),
    reason="no colcon install: run scripts/setup.sh",
)
WAIT_S = 60.0  # generous: a loaded machine; every wait ends on its condition
TIMES = 20


def env(domain_id, **extra) -> dict:
    return dict(
        os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONPATH=f"{REPO}:{REPO / 'test'}", **extra
    )


def node_process(module, *args, domain_id, environment=None):
    return subprocess.Popen(
        [sys.executable, "-m", module, *map(str, args)], cwd=REPO,
        env=environment or env(domain_id), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip


def finish(process, timeout=3 * WAIT_S):
    out, err = process.communicate(timeout=timeout)
    return process.returncode, out, err


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.strip() and not line.startswith("[")]


def record_run(folder: Path, *args, environment=None) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        ["bash", str(SCRIPT), "--output", str(folder), "--scenario", "pd_digital_case1", *args],
        env=environment or env(fresh_domain_id()), capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    return proc


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lockstep") / "run"
    proc = record_run(folder, "--duration", "2")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return folder


def cpu_hogs():
    return [
        subprocess.Popen([sys.executable, "-c", "while True: pass"])
        for _ in range(os.cpu_count() or 1)
    ]


# ---- the player plays to whoever listens ------------------------------------------------------


def listener_and_player(bag, topic, domain_id, out: Path, listener_first: bool):
    listen = [
        sys.executable,
        str(REPO / "test/bag_listener.py"),
        str(bag),
        str(out),
        str(WAIT_S),
        topic,
    ]
    play = [
        sys.executable,
        "-m",
        "wmr_controller.nodes.player_node",
        "--ros-args",
        "-p",
        f"bag:={bag}",
    ]
    commands = [listen, play] if listener_first else [play, listen]
    started = [
        subprocess.Popen(c, cwd=REPO, env=env(domain_id), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
        for c in commands
    ]  # fmt: skip
    results = [finish(p) for p in started]
    return results[1] if listener_first else results[0]


@needs_install
@pytest.mark.timeout(1800)
@pytest.mark.parametrize("which", ["talker /topic", "our run's /odom"])
def test_a_listener_started_with_the_player_gets_every_message_20_times_in_20_under_load(
    tmp_path, lockstep_run, which
):
    """The player with its default parameters, a listener of one topic started at the same
    moment (in either order), a CPU hog on every core: every message of that topic arrives,
    each once and in order, 20 times in 20. The bag's other topics have nobody listening:
    they are played without waiting for anyone."""
    if which.startswith("talker"):
        if not TALKER.is_dir():
            pytest.skip("rosbag2's test bags (shared/rosbag2_test_bags) are not here")
        bag, topic = TALKER, "/topic"
    else:
        bag, topic = lockstep_run / "bag", "/odom"
    expected = bag_messages(bag)[topic]
    assert len(expected) == (10 if topic == "/topic" else 101)
    assert len(bag_messages(bag)) > 1  # topics nobody listens to are in the bag
    domain = fresh_domain_id()
    hogs = cpu_hogs()
    failures = []
    try:
        for i in range(TIMES):
            out = tmp_path / f"received_{i}.json"
            code, _, err = listener_and_player(bag, topic, domain, out, listener_first=i % 2 == 0)
            received = json.loads(out.read_text()) if out.exists() else {}
            got = [bytes.fromhex(p) for p in received.get(topic, [])]
            if code != 0 or got != expected:
                failures.append(
                    f"run {i}: exit {code}, {len(got)} of {len(expected)}: {err[-800:]}"
                )
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    assert not failures, f"{len(failures)} of {TIMES} failed:\n" + "\n".join(failures)


def write_mcap(path, channels):
    """An MCAP file: (topic, type, encoding, payloads) per channel."""
    with open(path, "wb") as stream:
        writer = McapWriter(stream)
        writer.start("ros2", "test")
        for k, (topic, type_name, encoding, payloads) in enumerate(channels):
            schema = writer.register_schema(type_name, "ros2msg", b"string data")
            channel = writer.register_channel(topic, encoding, schema)
            for j, payload in enumerate(payloads):
                writer.add_message(channel, 1000 * j + k, payload, 1000 * j + k)
        writer.finish()
    return path


EMPTY_STRING = b"\x00\x01\x00\x00\x01\x00\x00\x00\x00"


@pytest.mark.parametrize(
    "channels, said",
    [
        # rosbag2's wrong_rmw_test: serialization format 'wrong_format'
        ([("/topic", "std_msgs/msg/String", "wrong_format", [EMPTY_STRING] * 3),
          ("/rosout", "rcl_interfaces/msg/Log", "wrong_format", [EMPTY_STRING])],
         "message encoding 'wrong_format' cannot be published"),
        ([("/spooky", "ghost_msgs/msg/Spooky", "cdr", [EMPTY_STRING] * 3)],
         "message type ghost_msgs/msg/Spooky is not installed"),
    ],
)  # fmt: skip
def test_the_player_exits_non_zero_with_one_line_when_nothing_is_playable(tmp_path, channels, said):
    bag = write_mcap(tmp_path / "bag.mcap", channels)
    code, _, err = finish(
        node_process("wmr_controller.nodes.player_node", "--ros-args", "-p", f"bag:={bag}",
                     domain_id=fresh_domain_id())
    )  # fmt: skip
    lines = error_lines(err)
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith(f"player: {bag}: nothing to play (") and said in lines[0]


def test_a_requested_topic_that_cannot_be_played_is_refused(tmp_path):
    bag = write_mcap(
        tmp_path / "bag.mcap",
        [("/a", "std_msgs/msg/String", "cdr", [EMPTY_STRING]),
         ("/b", "ghost_msgs/msg/Spooky", "cdr", [EMPTY_STRING])],
    )  # fmt: skip
    code, _, err = finish(
        node_process("wmr_controller.nodes.player_node", bag, "--topics", "/a", "/b", "/c",
                     domain_id=fresh_domain_id())
    )  # fmt: skip
    assert code == 2 and error_lines(err) == [
        f"player: {bag}: topics /b, /c cannot be played: /b: message type ghost_msgs/msg/Spooky "
        "is not installed; /c: not in the bag"
    ], err


@pytest.mark.parametrize(
    "args, line",
    [
        (["BAG", "--loop"],
         "player: --loop: the player plays a bag once (there is no loop parameter): start it "
         "again"),
        (["BAG", "--rate", "fast"], "player: --rate: expected a number, got 'fast'"),
        (["--ros-args", "-p", "bag:=BAG", "-p", "rates:=2.0"],
         "player: rates: not a parameter of player (did you mean rate?); player --help lists them"),
        (["BAG", "--rate", "0.0001"],
         "player: rate: must be 0 (as fast as possible) or >= 0.001, got 0.0001"),
    ],
)  # fmt: skip
def test_ros2_bag_play_flags_work_or_are_refused_naming_the_parameter(tmp_path, args, line):
    bag = write_mcap(tmp_path / "bag.mcap", [("/a", "std_msgs/msg/String", "cdr", [EMPTY_STRING])])
    args = [str(bag) if a == "BAG" else a.replace("BAG", str(bag)) for a in args]
    code, _, err = finish(
        node_process("wmr_controller.nodes.player_node", *args, domain_id=fresh_domain_id())
    )
    assert code == 2 and error_lines(err) == [line], err


def test_the_player_takes_a_positional_bag_and_ros2_bag_play_flags(tmp_path):
    """player BAG --rate 4 --topics /topic: the flags are its parameters (a listener on /topic
    gets all of it, /rosout is not played)."""
    if not TALKER.is_dir():
        pytest.skip("rosbag2's test bags (shared/rosbag2_test_bags) are not here")
    domain = fresh_domain_id()
    out = tmp_path / "received.json"
    listener = subprocess.Popen(
        [sys.executable, str(REPO / "test/bag_listener.py"), str(TALKER), str(out), str(WAIT_S)],
        cwd=REPO, env=env(domain), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    code, _, err = finish(
        node_process("wmr_controller.nodes.player_node", TALKER, "--rate", "4", "--topics",
                     "/topic", domain_id=domain)
    )  # fmt: skip
    finish(listener)
    assert code == 0, err
    received = json.loads(out.read_text())
    assert [bytes.fromhex(p) for p in received["/topic"]] == bag_messages(TALKER)["/topic"]
    assert "/topic: published 10" in err and "/rosout: published" not in err


# ---- the recorder records what the publishers offered -----------------------------------------


def recorder(folder, domain_id, *params, environment=None):
    args = ["--ros-args", "-p", f"output:={folder}"]
    for p in params:
        args += ["-p", p]
    return node_process(
        "wmr_controller.nodes.recorder_node", *args, domain_id=domain_id, environment=environment
    )


def wait_for(condition, what, timeout=WAIT_S):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out: {what}"
        time.sleep(0.05)


def offered(folder, topic):
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    (entry,) = [
        t for t in info["topics_with_message_count"] if t["topic_metadata"]["name"] == topic
    ]
    return entry["topic_metadata"]["offered_qos_profiles"], entry["message_count"], info


def test_several_publishers_several_profiles_and_a_second_node_contaminates(ros_context, tmp_path):
    """/odom from 'plant_sim' (reliable, the contract's) and from 'intruder' (best effort):
    the bag records both offered profiles, with the contract's depth (discovery carries no
    depth), and says it is contaminated, naming both nodes."""
    folder = tmp_path / "bag"
    process = recorder(folder, ros_context.test_domain_id, "topics:=['/odom']")
    plant = rclpy.create_node("plant_sim", context=ros_context)
    intruder = rclpy.create_node("intruder", context=ros_context)
    publishers = [
        plant.create_publisher(Odometry, "/odom", contract_qos("/odom")),
        intruder.create_publisher(
            Odometry, "/odom", QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
        ),
    ]
    try:
        wait_for(lambda: all(p.get_subscription_count() for p in publishers), "recorder")
        for _ in range(20):
            publishers[0].publish(Odometry())
            time.sleep(0.01)
        assert publishers[0].wait_for_all_acked(Duration(seconds=WAIT_S))
        time.sleep(1.0)  # the recorder's graph poll (0.25 s) sees both publishing nodes
        process.send_signal(signal.SIGINT)
        code, _, err = finish(process)
    finally:
        plant.destroy_node()
        intruder.destroy_node()
    assert code == 0, err
    profiles, count, info = offered(folder, "/odom")
    assert count == 20
    assert sorted(p["reliability"] for p in profiles) == ["best_effort", "reliable"]
    assert all(
        p["history"] == "keep_last" and p["depth"] == CONTRACT["/odom"].depth for p in profiles
    )
    assert info["custom_data"]["run_verdict"] == "contaminated"
    assert info["custom_data"]["run_verdict_reason"] == "/odom published by /intruder, /plant_sim"


@needs_install
def test_a_run_bag_holds_what_plant_sim_offers_and_nothing_for_what_nobody_published(
    lockstep_run, tmp_path
):
    odom, _, info = offered(lockstep_run / "bag", "/odom")
    qos = contract_qos("/odom")  # what plant_sim publishes /odom with
    assert odom == [
        dict(odom[0], history="keep_last", depth=qos.depth, reliability="reliable",
             durability="volatile")
    ]  # fmt: skip
    assert len(odom) == 1 and info["custom_data"]["run_verdict"] == "complete"
    topics = {t["topic_metadata"]["name"] for t in info["topics_with_message_count"]}
    assert "/clock" in topics and "/plan" not in topics  # no planner in this loop
    realtime = tmp_path / "realtime"
    proc = record_run(realtime, "--duration", "1.5", "--clock", "realtime")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with RosbagsReader(realtime / "bag") as reader:
        assert "/clock" not in {c.topic for c in reader.connections}  # nobody published it
        assert "/odom" in {c.topic for c in reader.connections}


def test_the_recorder_refuses_to_start_without_the_message_definitions(tmp_path):
    """install/setup.bash alone names our package, not the venv's interface packages."""
    bare = env(fresh_domain_id(), AMENT_PREFIX_PATH=str(REPO / "install" / "wmr_controller"))
    code, _, err = finish(recorder(tmp_path / "bag", 0, environment=bare))
    lines = error_lines(err)
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("recorder: cannot record /desired_trajectory: interface package ")
    assert "not found on AMENT_PREFIX_PATH (source scripts/env.sh" in lines[0]
    assert not (tmp_path / "bag").exists()  # nothing was created


def test_the_recorder_refuses_an_unknown_parameter(tmp_path):
    code, _, err = finish(recorder(tmp_path / "bag", fresh_domain_id(), "compresion:=lz4"))
    assert code == 2 and error_lines(err) == [
        "recorder: compresion: not a parameter of recorder (did you mean compression?); "
        "recorder --help lists them"
    ], err
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"recorder": {"ros__parameters": {"chunk_sise": 4096}}}))
    code, _, err = finish(
        node_process("wmr_controller.nodes.recorder_node", "--ros-args", "--params-file", params,
                     "-p", f"output:={tmp_path / 'bag2'}", domain_id=fresh_domain_id())
    )  # fmt: skip
    assert code == 2 and "chunk_sise: not a parameter of recorder (did you mean chunk_size?)" in err


def publish_probe(ros_context, count, period_s=0.002, topic="/probe"):
    node = rclpy.create_node("probe_source", context=ros_context)
    publisher = node.create_publisher(Odometry, topic, QoSProfile(depth=count))
    wait_for(lambda: publisher.get_subscription_count() > 0, "the recorder's subscription")
    for i in range(count):
        message = Odometry()
        message.pose.pose.position.x = float(i)
        publisher.publish(message)
        time.sleep(period_s)
        yield i
    assert publisher.wait_for_all_acked(Duration(seconds=WAIT_S))
    node.destroy_node()


def test_file_compression_through_the_recorder(ros_context, tmp_path):
    folder = tmp_path / "bag"
    process = recorder(folder, ros_context.test_domain_id, "topics:=['/probe']",
                       "compression_mode:=file")  # fmt: skip
    for _ in publish_probe(ros_context, 300, period_s=0.0):
        pass
    process.send_signal(signal.SIGINT)
    code, _, err = finish(process)
    assert code == 0, err
    assert sorted(p.name for p in folder.iterdir()) == ["bag_0.mcap.zstd", "metadata.yaml"]
    with RosbagsReader(folder) as reader:
        assert reader.compression_mode == "file" and reader.message_count == 300
        assert len(list(reader.messages())) == 300


# ---- a bag being written is protected ---------------------------------------------------------


def test_bag_reindex_refuses_a_bag_being_recorded_and_the_recording_stays_whole(
    ros_context, tmp_path
):
    folder = tmp_path / "bag"
    process = recorder(folder, ros_context.test_domain_id, "topics:=['/probe']",
                       "chunk_size:=4096")  # fmt: skip
    refusals = []
    for i in publish_probe(ros_context, 1500):
        if i in (300, 900):  # mid-recording, as in a second terminal
            result = subprocess.run(
                [sys.executable, "-m", "wmr_controller.tools.bag_reindex", str(folder)],
                cwd=REPO, env=env(0), capture_output=True, text=True, timeout=WAIT_S,
            )  # fmt: skip
            refusals.append(result)
    process.send_signal(signal.SIGINT)
    code, _, err = finish(process)
    assert code == 0, err
    for result in refusals:
        lines = error_lines(result.stderr)
        assert result.returncode == 1 and len(lines) == 1, result.stderr
        assert "is being recorded (process" in lines[0] and "stop the recorder first" in lines[0]
    said = int(err.split("wrote ")[1].split(" messages")[0])
    with open(folder / "bag_0.mcap", "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert said == summary.statistics.message_count == 1500
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 1500 and info["custom_data"]["run_verdict"] == "complete"


# ---- a bag says what happened to it -----------------------------------------------------------


def tools(bag, *extra, domain_id=None):
    """bag_report's and replay_check's (exit code, stderr) on ``bag``."""
    out = {}
    for name, args in (
        ("bag_report", [bag, "--output", bag.parent / "r", "--no-plots", *extra]),
        ("replay_check", [bag, "--domain-id", domain_id or fresh_domain_id(), *extra]),
    ):
        result = subprocess.run(
            [sys.executable, "-m", f"wmr_controller.tools.{name}", *map(str, args)], cwd=REPO,
            env=env(0), capture_output=True, text=True, timeout=240,
        )  # fmt: skip
        out[name] = (result.returncode, result.stdout, result.stderr)
    return out


@needs_install
def test_a_half_truncated_bag_is_refused_naming_the_cut(lockstep_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(lockstep_run, run)
    mcap = run / "bag" / "bag_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    for name, (code, out, err) in tools(run / "bag").items():
        lines = error_lines(err)
        assert code == 2 and len(lines) == 1, (name, err)
        assert lines[0].startswith(f"{name}: {run / 'bag'}: bag verdict: truncated (")
        assert "--allow-partial" in lines[0] and "same torques" not in out
    code, out, err = tools(run / "bag", "--allow-partial")["bag_report"]
    assert code == 0 and "bag verdict: truncated" in out, err


@needs_install
@pytest.mark.timeout(300)
def test_a_bag_a_foreign_publisher_wrote_into_says_so(ros_context, tmp_path):
    """A node that is not the run's publishes /desired_trajectory during a lockstep run (from
    the run's first odometry on): the bag's verdict is contaminated, and bag_report and
    replay_check refuse it naming it."""
    run = tmp_path / "run"
    script = subprocess.Popen(
        ["bash", str(SCRIPT), "--output", str(run), "--scenario", "pd_digital_case1",
         "--duration", "30"],
        env=env(ros_context.test_domain_id), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    node = rclpy.create_node("intruder", context=ros_context)
    odometry = []
    node.create_subscription(Odometry, "/odom", odometry.append, contract_qos("/odom"))
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + WAIT_S
        while not odometry and script.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert odometry, "the run never published /odom"
        publisher = node.create_publisher(
            JointTrajectory, "/desired_trajectory", contract_qos("/desired_trajectory")
        )
        while script.poll() is None:
            publisher.publish(JointTrajectory(joint_names=["x", "y", "theta"]))
            time.sleep(0.1)
        out, err = script.communicate(timeout=WAIT_S)
    finally:
        executor.shutdown()
        node.destroy_node()
        if script.poll() is None:
            script.kill()
    info = yaml.safe_load((run / "bag" / "metadata.yaml").read_text())
    custom = info["rosbag2_bagfile_information"]["custom_data"]
    assert custom["run_verdict"] == "contaminated", out + err
    # the run's own publisher by name, or as an unnamed node when the run ended before rmw
    # named it (the plant refuses the intruder at t = 0)
    assert custom["run_verdict_reason"].startswith("/desired_trajectory published by /intruder, ")
    assert script.returncode != 0
    for name, (code, _, stderr) in tools(run / "bag").items():
        lines = error_lines(stderr)
        assert code == 2 and len(lines) == 1, (name, stderr)
        assert "bag verdict: contaminated (/desired_trajectory published by /intruder" in lines[0]
