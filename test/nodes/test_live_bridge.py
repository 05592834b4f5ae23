"""foxglove_bridge: a real Foxglove WebSocket client (test/live_client.py, on `websockets`)
subscribes to what the bridge serves and decodes it from the advertised schema text; what it
gets is compared with what the nodes published. Then the safety policy: bind address,
read-only by default, the wheel command topic closed to clients unless the plant runs in
realtime and no /clock is seen."""

import json
import os
import re
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("foxglove")
pytest.importorskip("websockets")

from conftest import fresh_domain_id  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from live_client import LiveClient  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from nodes_harness import executor_with, make_nodes, overrides  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from wmr_controller.common.topics import CONTRACT_TOPICS  # noqa: E402
from wmr_controller.laws.parameters import axis_gains  # noqa: E402
from wmr_controller.nodes.foxglove_bridge_node import FoxgloveBridgeNode  # noqa: E402
from wmr_controller.recording.schemas import build_schema_text  # noqa: E402
from wmr_controller.runtime.live_bridge_params import COMMAND_TOPIC, bridge_spec  # noqa: E402
from wmr_controller.runtime.live_channels import channel_spec, channel_table  # noqa: E402
from wmr_controller.runtime.live_policy import PublishPolicy  # noqa: E402
from wmr_controller.runtime.live_server import LiveBridgeError, LiveServer  # noqa: E402
from wmr_controller.sim.scenario import parse_scenario  # noqa: E402
from wmr_controller.tools.scenario_params import node_parameters  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
EXE = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller" / "foxglove_bridge"
LAYOUT = REPO / "config" / "foxglove_layout.json"
FLOAT_ARRAY = "std_msgs/msg/Float64MultiArray"


def make_bridge(context, **params) -> FoxgloveBridgeNode:
    return FoxgloveBridgeNode(context=context, parameter_overrides=overrides({"port": 0, **params}))


def spinner(executor):
    return lambda: executor.spin_once(timeout_sec=0.005)


def publishers_of(node: Node, topic: str, node_name: str) -> int:
    return sum(i.node_name == node_name for i in node.get_publishers_info_by_topic(topic))


def float_array(values) -> bytes:
    return serialize_message(Float64MultiArray(data=list(values)))


def is_subsequence(short: list, long: list) -> bool:
    it = iter(long)
    return all(item in it for item in short)


# ---- the core: channels and policy ------------------------------------------------------------
def test_channels_carry_the_recorders_schema_text_and_unknown_types_are_named():
    specs, refused = channel_table(
        {**CONTRACT_TOPICS, "/nope": "nope_msgs/msg/Missing"}, latched={"/desired_path"}
    )
    assert {s.topic: s.type_name for s in specs} == CONTRACT_TOPICS
    for spec in specs:
        assert spec.schema_text == build_schema_text(spec.type_name)
        assert spec.latched == (spec.topic == "/desired_path")
    assert list(refused) == ["/nope"] and "nope_msgs" in refused["/nope"]
    assert channel_spec("/odom", "nav_msgs/Odometry").type_name == "nav_msgs/msg/Odometry"


def test_policy_read_only_by_default_and_command_topic_only_in_realtime_without_clock():
    path = "nav_msgs/msg/Path"
    read_only = PublishPolicy()
    assert "read-only" in read_only.advertise_refusal("/plan", "cdr", path)
    assert "read-only" in read_only.publish_refusal("/plan")

    for mode in ("unknown", "fast", "lockstep"):
        policy = PublishPolicy(enabled=True, plant_clock_mode=mode)
        assert policy.advertise_refusal("/plan", "cdr", path) is None
        assert mode in policy.advertise_refusal(COMMAND_TOPIC, "cdr", FLOAT_ARRAY)
        assert mode in policy.publish_refusal(COMMAND_TOPIC, probe=True)

    policy = PublishPolicy(enabled=True, plant_clock_mode="realtime")
    assert policy.advertise_refusal(COMMAND_TOPIC, "cdr", FLOAT_ARRAY) is None
    assert policy.advertise_refusal(COMMAND_TOPIC, "cdr", "std_msgs/Float64MultiArray") is None
    assert "json" in policy.advertise_refusal(COMMAND_TOPIC, "json", FLOAT_ARRAY)
    assert "carries" in policy.advertise_refusal(COMMAND_TOPIC, "cdr", "std_msgs/msg/String")
    assert "carries" in policy.advertise_refusal("/plan", "cdr", FLOAT_ARRAY)
    assert "not open" in policy.advertise_refusal("/odom", "cdr", "nav_msgs/msg/Odometry")
    assert "not a ROS 2" in policy.advertise_refusal("/plan", "cdr", "Path")
    assert policy.note_clock("a /clock message received") is True
    assert policy.note_clock("again") is False  # closed for good
    assert "/clock message" in policy.advertise_refusal(COMMAND_TOPIC, "cdr", FLOAT_ARRAY)
    assert policy.publish_refusal("/plan") is None

    # the probe (a /clock publisher on the graph) is asked where the graph may be queried
    clock_on_graph = [False]
    policy = PublishPolicy(True, plant_clock_mode="realtime", clock_probe=lambda: clock_on_graph[0])
    assert policy.publish_refusal(COMMAND_TOPIC, probe=True) is None
    clock_on_graph[0] = True
    assert policy.publish_refusal(COMMAND_TOPIC, probe=False) is None
    assert "/clock publisher" in policy.publish_refusal(COMMAND_TOPIC, probe=True)
    clock_on_graph[0] = False
    assert policy.publish_refusal(COMMAND_TOPIC, probe=True) is not None  # sticky

    with pytest.raises(ValueError, match="plant_clock_mode"):
        PublishPolicy(plant_clock_mode="sometimes")


def _connects(host: str, port: int) -> bool:
    try:
        socket.create_connection((host, port), timeout=5).close()
        return True
    except ConnectionRefusedError:
        return False


def test_listens_on_localhost_only_unless_an_address_is_given():
    # 127.0.0.2 is loopback too, but not the address a 127.0.0.1 socket is bound to
    server = LiveServer(port=0)
    try:
        assert server.url == f"ws://127.0.0.1:{server.port}"
        assert _connects("127.0.0.1", server.port)
        assert not _connects("127.0.0.2", server.port)
    finally:
        server.stop()
    server = LiveServer(address="0.0.0.0", port=0)
    try:
        assert _connects("127.0.0.2", server.port)
    finally:
        server.stop()


def test_port_in_use_and_bad_address_are_one_line_errors():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(LiveBridgeError) as caught:
            LiveServer(port=port)
        assert str(caught.value) == (
            f"cannot listen on 127.0.0.1:{port}: port {port} is in use (another bridge? set port)"
        )
    with pytest.raises(LiveBridgeError, match="does not resolve"):
        LiveServer(address="no-such-host.invalid", port=0)


def test_the_layout_only_needs_topics_the_bridge_serves_by_default():
    layout = json.loads(LAYOUT.read_text())
    wanted = set()
    for config in layout["configById"].values():
        wanted |= set(config.get("topics", {}))
        wanted |= {p["value"].split(".", 1)[0] for p in config.get("paths", [])}
    served = set(bridge_spec()["topics"].default_value)
    assert wanted and wanted <= served


# ---- forwarding -------------------------------------------------------------------------------
class Tap(Node):
    """Raw subscriptions of its own: the bytes the nodes published, to compare with."""

    def __init__(self, context, topics):
        super().__init__("tap", context=context)
        self.got = {t: [] for t in topics}
        for topic in topics:
            qos = QoSProfile(depth=1000)
            if topic in ("/desired_path", "/desired_trajectory"):
                qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
            cls = {
                "/odom": Odometry,
                "/joint_states": JointState,
                "/tracking_error": JointState,
                COMMAND_TOPIC: Float64MultiArray,
                "/clock": Clock,
                "/desired_path": PathMsg,
            }[topic]
            self.create_subscription(cls, topic, self.got[topic].append, qos, raw=True)


@pytest.mark.timeout(90)
def test_published_messages_arrive_byte_for_byte_and_decode_from_the_schema(ros_context):
    source = Node("source", context=ros_context)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    path = PathMsg()
    path.header.frame_id = "odom"
    path.poses = [PoseStamped() for _ in range(3)]
    for i, pose in enumerate(path.poses):
        pose.pose.position.x = 0.5 * i
    source.create_publisher(PathMsg, "/desired_path", latched).publish(path)  # before the bridge
    odom_pub = source.create_publisher(Odometry, "/odom", 1000)
    joints_pub = source.create_publisher(JointState, "/joint_states", 1000)
    published = {}  # header.stamp.sec -> (x, efforts)

    def publish_next():
        i = len(published)
        odom = Odometry()
        odom.header.stamp.sec, odom.header.frame_id = 100 + i, "odom"
        odom.pose.pose.position.x, odom.twist.twist.angular.z = 0.01 * i, -0.5
        joints = JointState(name=["left_wheel_joint", "right_wheel_joint"])
        joints.header.stamp.sec = 100 + i
        joints.effort = [float(i), -float(i)]
        published[100 + i] = (odom.pose.pose.position.x, [float(i), -float(i)])
        odom_pub.publish(odom)
        joints_pub.publish(joints)

    tap = Tap(ros_context, ["/odom", "/joint_states"])
    bridge = make_bridge(ros_context)
    executor = executor_with(ros_context, [source, tap, bridge])
    spin = spinner(executor)
    start_ns = time.time_ns()
    with LiveClient(bridge.server.url) as client:
        topics = ("/odom", "/joint_states", "/desired_path")
        assert client.wait_for(lambda: all(client.channel_for(t) for t in topics), 20, spin)
        for topic in topics:
            channel = client.channel_for(topic)
            assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
            assert channel["schemaName"] == CONTRACT_TOPICS[topic]
            assert channel["schema"] == build_schema_text(CONTRACT_TOPICS[topic])
        client.subscribe(topics)
        # the latched path came before the client: it is re-sent to a client that subscribes
        assert client.wait_for(lambda: client.messages["/desired_path"], 20, spin)
        decoded = client.decode("/desired_path", client.messages["/desired_path"][0][1])
        assert [p.pose.position.x for p in decoded.poses] == [0.0, 0.5, 1.0]
        assert decoded.header.frame_id == "odom"

        timer = source.create_timer(0.01, publish_next)
        assert client.wait_for(lambda: len(client.messages["/odom"]) >= 40, 30, spin)
        timer.cancel()
        for topic in ("/odom", "/joint_states"):
            client.wait_for(lambda t=topic: len(client.messages[t]) >= len(tap.got[t]), 10, spin)
        end_ns = time.time_ns()
    for topic in ("/odom", "/joint_states"):
        # the very bytes DDS delivered to a subscriber of our own, all of them, in order
        assert [data for _, data in client.messages[topic]] == tap.got[topic], topic
        times = [t for t, _ in client.messages[topic]]  # receive times, wall clock
        assert start_ns <= times[0] and times == sorted(times) and times[-1] <= end_ns
    # decoded from the advertised schema (mcap_ros2, no rclpy): what was published
    assert len(client.messages["/odom"]) == len(published) >= 40
    for (_, odom_data), (_, joints_data) in zip(
        client.messages["/odom"], client.messages["/joint_states"], strict=True
    ):
        odom, joints = (
            client.decode("/odom", odom_data),
            client.decode("/joint_states", joints_data),
        )
        x, efforts = published[odom.header.stamp.sec]
        assert odom.pose.pose.position.x == x and odom.twist.twist.angular.z == -0.5
        assert odom.header.frame_id == "odom" and odom.child_frame_id == ""
        assert joints.header.stamp.sec == odom.header.stamp.sec and list(joints.effort) == efforts
        assert deserialize_message(odom_data, Odometry).pose.pose.position.x == x
    assert bridge.server.stats.forwarded >= 2 * len(published)
    executor.shutdown()
    bridge.destroy_node()


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
@pytest.mark.timeout(120)
def test_closed_loop_live_pose_path_errors_and_torques(ros_context):
    """path_publisher, ct_controller, plant_sim in lockstep: what the client gets is what the
    nodes published (pose, path, errors, commanded and applied torques, clock)."""
    scenario = parse_scenario(
        {
            "controller": {
                "type": "pd_digital",
                "gains": axis_gains(kp=2.0, kv=1.0),
                "sample_period": 0.02,
            },
            "trajectory": {"type": "figure_eight", "size": 2.0, "peak_speed": 0.5},
            "duration": 2.0,
        }
    )
    params = node_parameters(scenario, "lockstep", 2.0)
    params["plant_sim"]["min_odom_subscribers"] = 4  # controller, path, bridge, tap
    topics = ["/odom", "/joint_states", "/tracking_error", COMMAND_TOPIC, "/clock", "/desired_path"]
    tap = Tap(ros_context, topics)
    bridge = make_bridge(ros_context, use_sim_time=True)
    nodes = make_nodes(ros_context, params, names=("path_publisher", "ct_controller"))
    executor = executor_with(ros_context, [tap, bridge, *nodes.values()])
    spin = spinner(executor)
    with LiveClient(bridge.server.url) as client:
        assert client.wait_for(lambda: all(client.channel_for(t) for t in topics), 20, spin)
        client.subscribe(topics)
        assert client.wait_for(lambda: client.messages["/desired_path"], 20, spin)
        # the plant last: its first sample goes out once the client is subscribed
        plant = make_nodes(ros_context, params, names=("plant_sim",))["plant_sim"]
        executor.add_node(plant)
        assert client.wait_for(lambda: plant.finished, 90, spin), "lockstep run did not finish"
        n = plant.samples_published
        client.wait_for(lambda: len(client.messages["/tracking_error"]) >= n - 1, 10, spin)
        client.wait_for(lambda: len(client.messages["/odom"]) >= n, 10, spin)
    assert n >= 100  # 2 s at T = 20 ms
    for topic in topics:
        got = [data for _, data in client.messages[topic]]
        if topic == "/desired_path":  # latched: re-sent on subscribe, so it may come twice
            assert got and set(got) <= set(tap.got[topic])
        else:
            assert got and is_subsequence(got, tap.got[topic]), topic
    # the plant waited for the bridge's /odom subscription: every sample came through
    assert [d for _, d in client.messages["/odom"]] == tap.got["/odom"]
    assert len(client.messages[COMMAND_TOPIC]) >= n - 2
    # decoded from the advertised schema: the same numbers rclpy reads from the tap
    errors = client.messages["/tracking_error"]
    for (_, data), raw in zip(errors, tap.got["/tracking_error"][-len(errors) :], strict=True):
        assert list(client.decode("/tracking_error", data).position) == list(
            deserialize_message(raw, JointState).position
        )
    last_odom = client.decode("/odom", client.messages["/odom"][-1][1])
    assert last_odom.header.stamp.sec * 10**9 + last_odom.header.stamp.nanosec == 2 * 10**9
    torques = [client.decode(COMMAND_TOPIC, d).data for _, d in client.messages[COMMAND_TOPIC]]
    assert all(len(t) == 2 for t in torques) and any(abs(t[0]) > 0 for t in torques)
    # with use_sim_time the receive times are simulated time, as the header stamps
    assert client.messages["/odom"][-1][0] <= 2 * 10**9 + 10**8
    executor.shutdown()
    for node in (bridge, plant, *nodes.values()):
        node.destroy_node()


# ---- safety -----------------------------------------------------------------------------------
@pytest.mark.timeout(60)
def test_read_only_bridge_refuses_client_advertise_publish_parameters_and_services(ros_context):
    bridge = make_bridge(ros_context)
    observer = Node("observer", context=ros_context)
    executor = executor_with(ros_context, [bridge, observer])
    spin = spinner(executor)
    with LiveClient(bridge.server.url) as client:
        assert client.wait_for(lambda: client.server_info is not None, 10, spin)
        assert client.server_info["capabilities"] == []
        client.advertise(1, "/plan", "nav_msgs/msg/Path")
        client.publish(1, serialize_message(PathMsg()))
        client.send_json({"op": "getParameters", "parameterNames": [], "id": "g"})
        client.send_json(
            {"op": "setParameters", "parameters": [{"name": "port", "value": 1}], "id": "s"}
        )
        client.send_json({"op": "subscribeParameterUpdates", "parameterNames": []})
        client.send_json({"op": "fetchAsset", "uri": f"file://{LAYOUT}", "requestId": 3})
        # a service call request (binary opcode 2): service 1, call 1, encoding "cdr"
        client.ws.send(bytes([0x02]) + (1).to_bytes(4, "little") * 2 + b"\x03\x00\x00\x00cdr")
        assert client.wait_for(
            lambda: len(client.errors()) >= 6 and client.service_call_failures, 10, spin
        ), client.statuses
    errors = " | ".join(client.errors())
    for capability in ("clientPublish", "parameters", "parametersSubscribe", "assets"):
        assert f"support {capability} capability" in errors, errors
    assert "does not support services" in client.service_call_failures[0]["message"]
    assert publishers_of(observer, "/plan", "foxglove_bridge") == 0
    assert bridge.server.stats.client_messages_published == 0
    executor.shutdown()
    bridge.destroy_node()


@pytest.mark.timeout(60)
def test_lockstep_declared_command_topic_refused_other_topics_published(ros_context):
    bridge = make_bridge(ros_context, client_publish=True, plant_clock_mode="lockstep")
    observer = Node("observer", context=ros_context)
    commands, plans = [], []
    observer.create_subscription(Float64MultiArray, COMMAND_TOPIC, commands.append, 10)
    observer.create_subscription(PathMsg, "/plan", plans.append, 10)
    executor = executor_with(ros_context, [bridge, observer])
    spin = spinner(executor)
    plan = PathMsg()
    plan.header.frame_id = "odom"
    plan.poses = [PoseStamped(), PoseStamped()]
    plan.poses[1].pose.position.x = 3.0
    with LiveClient(bridge.server.url) as client:
        assert client.wait_for(lambda: client.server_info is not None, 10, spin)
        assert client.server_info["capabilities"] == ["clientPublish"]
        assert client.server_info["supportedEncodings"] == ["cdr"]
        client.advertise(1, COMMAND_TOPIC, FLOAT_ARRAY)
        client.advertise(2, "/plan", "nav_msgs/msg/Path")
        assert client.wait_for(
            lambda: publishers_of(observer, "/plan", "foxglove_bridge"), 10, spin
        )
        assert client.wait_for(lambda: observer.count_subscribers("/plan") >= 1, 10, spin)
        client.publish(1, float_array([5.0, 5.0]))
        client.publish(2, serialize_message(plan))  # after the command: FIFO
        assert client.wait_for(lambda: plans, 10, spin)
    assert [p.pose.position.x for p in plans[0].poses] == [0.0, 3.0]
    assert any("closed to clients: plant_clock_mode is 'lockstep'" in e for e in client.errors())
    assert commands == []
    assert publishers_of(observer, COMMAND_TOPIC, "foxglove_bridge") == 0
    assert bridge.server.stats.client_messages_refused == 1
    executor.shutdown()
    bridge.destroy_node()


@pytest.mark.timeout(60)
def test_a_lockstep_plant_on_the_graph_closes_the_command_topic_declared_realtime(ros_context):
    bridge = make_bridge(ros_context, client_publish=True, plant_clock_mode="realtime")
    observer = Node("observer", context=ros_context)
    commands, plans = [], []
    observer.create_subscription(Float64MultiArray, COMMAND_TOPIC, commands.append, 10)
    observer.create_subscription(PathMsg, "/plan", plans.append, 10)
    executor = executor_with(ros_context, [bridge, observer])
    spin = spinner(executor)
    with LiveClient(bridge.server.url) as client:
        # realtime, no /clock: the command topic is open
        client.advertise(1, COMMAND_TOPIC, FLOAT_ARRAY)
        client.advertise(2, "/plan", "nav_msgs/msg/Path")
        assert client.wait_for(
            lambda: publishers_of(observer, COMMAND_TOPIC, "foxglove_bridge"), 10, spin
        )
        client.publish(1, float_array([1.5, -2.5]))
        assert client.wait_for(lambda: commands, 10, spin)
        assert list(commands[0].data) == [1.5, -2.5]

        # a plant in lockstep appears (it never starts: it waits for 100 subscribers)
        plant = make_nodes(
            ros_context,
            {"plant_sim": {"clock_mode": "lockstep", "min_odom_subscribers": 100}},
            names=("plant_sim",),
        )["plant_sim"]
        executor.add_node(plant)
        assert client.wait_for(lambda: bridge.policy.clock_seen is not None, 10, spin)
        assert client.wait_for(lambda: any("channel closed" in e for e in client.errors()), 5, spin)
        assert client.wait_for(
            lambda: publishers_of(observer, COMMAND_TOPIC, "foxglove_bridge") == 0, 10, spin
        )
        client.publish(1, float_array([9.0, 9.0]))
        client.publish(2, serialize_message(PathMsg()))
        assert client.wait_for(lambda: plans, 10, spin)
    assert len(commands) == 1
    assert bridge.server.stats.client_messages_refused == 1
    assert bridge.server.stats.client_messages_published == 2
    executor.shutdown()
    bridge.destroy_node()
    plant.destroy_node()


@pytest.mark.timeout(60)
def test_invalid_client_cdr_is_refused_with_a_status(ros_context):
    bridge = make_bridge(ros_context, client_publish=True)
    executor = executor_with(ros_context, [bridge])
    spin = spinner(executor)
    with LiveClient(bridge.server.url) as client:
        client.advertise(2, "/plan", "nav_msgs/msg/Path")
        client.publish(2, b"\x00\x01\x00\x00\xff")
        assert client.wait_for(lambda: client.errors(), 10, spin)
    assert "not a valid Path in CDR" in client.errors()[0]
    assert "\n" not in client.errors()[0] and bridge.server.stats.client_messages_published == 0
    executor.shutdown()
    bridge.destroy_node()


# ---- the executable ---------------------------------------------------------------------------
def _run(*args, timeout=60):
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    return subprocess.run(
        [str(EXE), *args], env=env, capture_output=True, text=True, timeout=timeout
    )


def test_help_lists_the_parameters_and_starts_nothing():
    result = _run("--help")
    assert result.returncode == 0 and result.stderr == ""
    for name in ("address", "port", "client_publish", "plant_clock_mode", "command_topic"):
        assert re.search(rf"^  {name} +\w+ = ", result.stdout, re.M), name
    assert "serving" not in result.stdout


def test_executable_port_in_use_and_bad_parameters_exit_with_one_line():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = _run("--ros-args", "-p", f"port:={port}")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1] == (
        f"foxglove_bridge: cannot listen on 127.0.0.1:{port}: port {port} is in use "
        "(another bridge? set port)"
    )
    assert "Traceback" not in result.stderr
    result = _run("--ros-args", "-p", "plant_clock_mode:=sometimes")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines() == [
        "foxglove_bridge: plant_clock_mode: unknown 'sometimes' "
        "(expected one of: unknown, realtime, fast, lockstep)"
    ]


@pytest.mark.timeout(90)
def test_executable_forwards_another_processs_topic_and_stops_cleanly(ros_context):
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_context.test_domain_id))
    proc = subprocess.Popen(
        [str(EXE), "--ros-args", "-p", "port:=0", "-p", "topics:=['/odom', '/extra']"],
        env=env,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
    try:
        url = None
        for line in proc.stderr:
            lines.append(line)
            match = re.search(r"serving (ws://127\.0\.0\.1:\d+) \(read-only\)", line)
            if match:
                url = match.group(1)
                break
        assert url, lines
        reader.start()  # keep draining the log
        source = Node("source", context=ros_context)
        odom_pub = source.create_publisher(Odometry, "/odom", 10)
        extra_pub = source.create_publisher(Float64MultiArray, "/extra", 10)  # not in the contract
        executor = executor_with(ros_context, [source])
        sent = [0]

        def publish():
            sent[0] += 1
            odom = Odometry()
            odom.pose.pose.position.y = float(sent[0])
            odom_pub.publish(odom)
            extra_pub.publish(Float64MultiArray(data=[float(sent[0])]))

        with LiveClient(url) as client:
            spin = spinner(executor)
            # /extra is advertised once the bridge sees its publisher on the graph
            assert client.wait_for(lambda: client.channel_for("/extra"), 30, spin)
            assert client.channel_for("/extra")["schemaName"] == FLOAT_ARRAY
            client.subscribe(["/odom", "/extra"])
            source.create_timer(0.02, publish)
            assert client.wait_for(
                lambda: (
                    len(client.messages["/odom"]) >= 10 and len(client.messages["/extra"]) >= 10
                ),
                30,
                spin,
            )
        ys = [client.decode("/odom", d).pose.pose.position.y for _, d in client.messages["/odom"]]
        extra = [client.decode("/extra", d).data[0] for _, d in client.messages["/extra"]]
        published = set(map(float, range(1, sent[0] + 1)))
        assert ys == sorted(ys) and set(ys) <= published and len(set(ys)) == len(ys)
        assert extra == sorted(extra) and set(extra) <= published
        executor.shutdown()
        proc.terminate()
        assert proc.wait(timeout=20) == 0
        reader.join(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert any(re.search(r"forwarded \d+ messages", line) for line in lines), lines
