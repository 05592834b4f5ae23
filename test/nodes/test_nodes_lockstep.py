"""The three nodes closed-loop in lockstep reproduce the offline simulator, sample for sample."""

import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry, Path  # noqa: E402
from nodes_harness import NODE_CLASSES, executor_with, make_nodes, overrides, spin_until  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from wmr_controller.laws.parameters import axis_gains  # noqa: E402
from wmr_controller.nodes.messages import quaternion_to_yaw, stamp_to_ns  # noqa: E402
from wmr_controller.sim.closed_loop import run_scenario  # noqa: E402
from wmr_controller.sim.scenario import parse_scenario  # noqa: E402
from wmr_controller.tools.scenario_params import node_parameters  # noqa: E402

SCENARIOS = {
    "pd_digital_sinusoid": {
        "controller": {
            "type": "pd_digital",
            "gains": axis_gains(kp=2.0, kv=1.0),
            "sample_period": 0.02,
        },
        "trajectory": {"type": "sinusoid", "c": 0.5},
        "initial_state": {"x": 0.0, "y": 0.4, "theta": 0.1},
    },
    "backstepping_infeasible_sinusoid": {
        "controller": {"type": "backstepping_ct", "k_y": 25.0, "sample_period": 0.02},
        "trajectory": {"type": "sinusoid", "c": 0.5},
        "initial_state": {"x": 0.0, "y": 0.5, "theta": 0.0},
    },
    "point_ct_figure_eight": {
        "controller": {
            "type": "point_ct",
            "gains": axis_gains(kp=9.0, kv=6.0),
            "lookahead": 0.3,
            "sample_period": 0.02,
        },
        "trajectory": {"type": "figure_eight", "size": 2.0, "peak_speed": 0.5},
        "initial_state": {"x": 0.1, "y": -0.1, "theta": 0.2, "v": 0.3},
    },
    "pid_figure_eight": {
        "controller": {
            "type": "pid_ct",
            "gains": axis_gains(kp=[4.0, 4.0, 6.0], kv=3.0, ki=0.5),
            "sample_period": 0.02,
        },
        "trajectory": {"type": "figure_eight", "size": 2.0, "peak_speed": 0.5},
        "initial_state": {"x": 0.1, "y": -0.1, "theta": 0.2, "v": 0.3},
    },
}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_lockstep_equals_offline_simulator(ros_context, name):
    duration = 3.0
    scenario = parse_scenario({**SCENARIOS[name], "duration": duration, "integration_step": 0.001})
    params = node_parameters(scenario, "lockstep", duration)
    params["plant_sim"]["min_odom_subscribers"] += 1  # the listener below sees every sample
    nodes = make_nodes(ros_context, params)
    listener = Node("listener", context=ros_context)
    odom, commands = [], []

    def on_odom(msg):
        p = msg.pose.pose.position
        odom.append(
            (stamp_to_ns(msg.header.stamp), p.x, p.y, quaternion_to_yaw(msg.pose.pose.orientation))
        )

    listener.create_subscription(Odometry, "/odom", on_odom, 100)
    listener.create_subscription(
        Float64MultiArray,
        "/wheel_effort_controller/commands",
        lambda m: commands.append(tuple(m.data)),
        100,
    )
    executor = executor_with(ros_context, [*nodes.values(), listener])
    plant = nodes["plant_sim"]
    started = time.monotonic_ns()
    assert spin_until(executor, lambda: plant.finished, 90.0), "lockstep run did not finish"
    wall_ns = time.monotonic_ns() - started
    spin_until(executor, lambda: len(odom) >= plant.samples_published, 2.0)

    samples = round(duration / 0.02)
    # the plant's round trip figure: one per answered sample, each a command taken after the
    # odometry it answers was published, and within the run
    assert len(plant.round_trip.values_s) == plant.samples_published
    assert 0 < min(plant.round_trip.values_s) and max(plant.round_trip.values_s) * 1e9 < wall_ns
    stamps = [s for s, *_ in odom]
    # every sample once, in order: t_k = k T exactly, no sample missed or doubled
    assert stamps == [k * 20_000_000 for k in range(samples + 1)]
    assert len(commands) == samples
    assert nodes["ct_controller"].core.zero_samples == 0
    # the node says so when the reference is one the robot cannot follow (the paper's sinusoid)
    infeasible = SCENARIOS[name]["trajectory"]["type"] == "sinusoid"
    if SCENARIOS[name]["controller"]["type"] == "backstepping_ct":
        assert nodes["ct_controller"].core._told_infeasible == infeasible

    offline = run_scenario(scenario, duration)
    rows = offline.q[::20]  # the offline log is per integration step (1 ms)
    ros = np.array([[x, y, th] for _, x, y, th in odom])
    assert np.max(np.abs(ros[:, :2] - rows[:, :2])) <= 1e-9
    dth = np.angle(np.exp(1j * (ros[:, 2] - rows[:, 2])))
    assert np.max(np.abs(dth)) <= 1e-9
    np.testing.assert_allclose(np.array(commands), offline.tau_wheels[:-1:20], atol=1e-8)
    executor.shutdown()


@pytest.mark.timeout(120)
def test_a_loop_remapped_to_other_topics_is_the_same_loop():
    """/odom and the commands remapped for every node (a robot's own names, as on a multi-robot
    graph): the nodes' readiness looks at the topics as remapped (rclpy's count_publishers
    does not remap: the controller waited for a plant on /odom for ever), and the run is the
    offline simulation, bit for bit, on /r1/odom."""
    import rclpy  # noqa: PLC0415
    from conftest import fresh_domain_id  # noqa: PLC0415

    duration = 1.0
    scenario = parse_scenario(
        {**SCENARIOS["pid_figure_eight"], "duration": duration, "integration_step": 0.001}
    )
    params = node_parameters(scenario, "lockstep", duration)
    params["plant_sim"]["min_odom_subscribers"] += 1  # the listener below
    remaps = ["/odom:=/r1/odom", "/wheel_effort_controller/commands:=/r1/commands"]
    context = rclpy.context.Context()
    rclpy.init(
        context=context,
        domain_id=fresh_domain_id(),
        args=["--ros-args", *[arg for r in remaps for arg in ("-r", r)]],
    )
    try:
        nodes = make_nodes(context, params)
        listener = Node("listener", context=context)
        odom = []
        listener.create_subscription(Odometry, "/r1/odom", odom.append, 1000)
        executor = executor_with(context, [*nodes.values(), listener])
        plant = nodes["plant_sim"]
        assert plant.odom_pub.topic_name == "/r1/odom"
        assert spin_until(executor, lambda: plant.finished, 60.0), "the remapped run never ended"
        spin_until(executor, lambda: len(odom) >= plant.samples_published, 2.0)
        executor.shutdown()
        assert plant.failure is None, plant.failure
        offline = run_scenario(scenario, duration)
        ros = np.array([[m.pose.pose.position.x, m.twist.twist.linear.x] for m in odom])
        assert len(odom) == round(duration / 0.02) + 1
        assert np.array_equal(ros, offline.state[::20][:, [0, 3]])
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.timeout(60)
@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_plant_that_never_gets_ready_names_what_it_waited_for(ros_context, mode):
    """No controller, nobody on /odom: after start_timeout the plant ends (exit code 3) and
    says what was missing, the participants and the topic conditions, in its clock mode."""
    duration = 1.0
    params = node_parameters(
        parse_scenario({**SCENARIOS["pid_figure_eight"], "duration": duration}), mode, duration
    )
    params["plant_sim"].update({"lockstep.start_timeout": 0.5, "lockstep.participants": ["nav"]})
    plant = make_nodes(ros_context, params, names=("plant_sim",))["plant_sim"]
    executor = executor_with(ros_context, [plant])
    assert spin_until(executor, lambda: plant.finished, 30.0)
    executor.shutdown()
    need = params["plant_sim"]["min_odom_subscribers"]
    assert plant.exit_code == 3
    assert plant.failure == (
        f"{mode}: never got ready: nav, {need} matched subscribers on /odom (0 so far), "
        "a publisher of /wheel_effort_controller/commands (start_timeout)"
    )


@pytest.mark.timeout(120)
def test_a_foreign_command_publisher_is_refused_counted_and_changes_nothing(ros_context):
    """Another node publishing [0, 0] on the wheel command topic all along a lockstep run:
    the plant takes only the controller's labelled answers, counts the others per source, and
    the run is the offline simulation still, bit for bit."""
    duration = 2.0
    scenario = parse_scenario(
        {**SCENARIOS["pid_figure_eight"], "duration": duration, "integration_step": 0.001}
    )
    params = node_parameters(scenario, "lockstep", duration)
    params["plant_sim"]["min_odom_subscribers"] = 2
    nodes = make_nodes(ros_context, params)
    intruder = Node("teleop", context=ros_context)
    pub = intruder.create_publisher(Float64MultiArray, "/wheel_effort_controller/commands", 10)
    intruder.create_timer(0.002, lambda: pub.publish(Float64MultiArray(data=[0.0, 0.0])))
    listener = Node("listener", context=ros_context)
    odom = []
    listener.create_subscription(Odometry, "/odom", odom.append, 1000)
    executor = executor_with(ros_context, [*nodes.values(), intruder, listener])
    plant = nodes["plant_sim"]
    assert spin_until(executor, lambda: plant.finished, 90.0), "lockstep run did not finish"
    spin_until(executor, lambda: len(odom) >= plant.samples_published, 2.0)
    executor.shutdown()
    assert plant.failure is None
    refused = plant.handshake.refused
    assert refused.get("an unlabelled publisher", 0) > 0, refused
    assert plant.warnings.counts["foreign_command"] == sum(refused.values())
    assert plant.warnings.counts["foreign_publishers"] > 0  # the graph names it too
    offline = run_scenario(scenario, duration)
    rows = offline.state[::20]
    ros = np.array([[m.pose.pose.position.x, m.twist.twist.linear.x] for m in odom])
    assert np.array_equal(ros, rows[:, [0, 3]])  # bit for bit


def _long_run_beside(ros_context, intruder):
    """The plant of a lockstep run beside the node ``intruder(params)`` builds, once it ended.
    The plant looks at the graph every GRAPH_PERIOD (1 s) of wall time: a run must last
    longer than that (30 s of robot time at ~300 us a sample in one process did not always)."""
    duration = 600.0
    params = node_parameters(
        parse_scenario({**SCENARIOS["pid_figure_eight"], "duration": duration}),
        "lockstep",
        duration,
    )
    nodes = make_nodes(ros_context, params)
    executor = executor_with(ros_context, [*nodes.values(), intruder(params)])
    plant = nodes["plant_sim"]
    assert spin_until(executor, lambda: plant.finished, 60.0)
    executor.shutdown()
    return plant


@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    ("rival_name", "named"),
    [
        ("other_plant", "other_plant"),  # a rival by name
        # another run's plant is most likely a plant_sim too: beside this plant's own /odom
        # publisher it is a rival by count, not by name
        ("plant_sim", "another plant_sim"),
    ],
)
def test_a_second_odometry_publisher_ends_a_lockstep_run_naming_it(ros_context, rival_name, named):
    """Another run's plant on the same ROS_DOMAIN_ID would corrupt this one: the plant ends the
    run (exit code 3) naming the rival and the topic, once the graph knows the rival's name."""

    def rival(_params):
        node = Node(rival_name, context=ros_context)
        node.create_publisher(Odometry, "/odom", 10)
        return node

    plant = _long_run_beside(ros_context, rival)
    assert plant.exit_code == 3, plant.failure
    assert plant.failure == (
        f"lockstep: {named} also publishes /odom: another run on this ROS_DOMAIN_ID would "
        "corrupt this one"
    )


@pytest.mark.timeout(120)
def test_two_controllers_on_one_lockstep_loop_is_a_configuration_error(ros_context):
    plant = _long_run_beside(
        ros_context,
        lambda params: NODE_CLASSES["ct_controller"](
            context=ros_context, parameter_overrides=overrides(params["ct_controller"])
        ),
    )
    assert plant.exit_code == 3 and "2 nodes named ct_controller" in plant.failure, plant.failure


@pytest.mark.timeout(120)
def test_participants_take_their_clock_from_the_samples_and_the_bag_loses_nothing(
    ros_context, tmp_path
):
    """A recorded lockstep run in one process: no participant has rclpy's own /clock
    subscription (the recorder only its recording one), each participant's clock ends at the
    robot time of the last sample it handled, the controller's ROS-time timer still ran, and
    the bag holds every /odom and /clock although robot time may run ahead of the recorder
    (lockstep.recorder_lag), each /clock logged at its own robot time."""
    from wmr_controller.nodes.recorder_node import RecorderNode  # noqa: PLC0415
    from wmr_controller.recording.bag_reader import BagReader  # noqa: PLC0415

    duration = 2.0
    scenario = parse_scenario(
        {**SCENARIOS["pid_figure_eight"], "duration": duration, "integration_step": 0.001}
    )
    params = node_parameters(scenario, "lockstep", duration, recording=True)
    params["recorder"]["output"] = str(tmp_path / "bag")
    params["plant_sim"]["lockstep.recorder_lag"] = 7
    nodes = make_nodes(ros_context, params)
    nodes["recorder"] = RecorderNode(
        context=ros_context, parameter_overrides=overrides(params["recorder"])
    )
    ticks = []
    controller = nodes["ct_controller"]
    controller.create_timer(0.1, lambda: ticks.append(controller.get_clock().now().nanoseconds))
    executor = executor_with(ros_context, list(nodes.values()))
    plant = nodes["plant_sim"]
    assert spin_until(executor, lambda: plant.finished, 90.0), "lockstep run did not finish"
    assert plant.failure is None
    last_ns = (plant.samples_published - 1) * 20_000_000
    assert last_ns == round(duration * 1e9)
    # the recorder was finished through the last sample before the plant ended
    assert plant.handshake.allowed["recorder"] == last_ns
    subscribers = [i.node_name for i in plant.get_subscriptions_info_by_topic("/clock")]
    assert subscribers == ["recorder"], subscribers
    for name in ("ct_controller", "path_publisher", "recorder"):
        assert nodes[name].get_clock().now().nanoseconds == last_ns, name
    for name in ("ct_controller", "path_publisher"):  # the clock as the nodes read it
        assert nodes[name].lockstep.now_ns() == last_ns, name
    # a 0.1 s timer on the controller's ROS clock ran on robot time: it read robot times (not
    # the wall clock, not a clock stuck at 0), in order, never ahead of the last sample. How
    # often it ran is the executor's business: the EventsExecutor's timer thread runs the calls
    # a ROS-time timer missed when it gets to them (19 to 21 calls in a 2 s run seen, the time
    # read in them may repeat)
    assert ticks, "the ROS-time timer never ran"
    assert ticks == sorted(ticks) and ticks[0] >= 100_000_000
    assert ticks[-1] <= last_ns
    # robot time waits for the recorder's /clock only: the last sample's command, error and
    # joint states may still be on their way to it (the node drains them before it closes)
    per_topic = {
        "/joint_states": plant.samples_published,
        "/wheel_effort_controller/commands": controller.commands_published,
        "/tracking_error": controller.core.samples - controller.core.zero_samples,
    }
    topics = nodes["recorder"].bag.summary.topics
    written = lambda t: topics[t].message_count if t in topics else 0  # noqa: E731
    spin_until(executor, lambda: all(written(t) >= n for t, n in per_topic.items()), 30.0)
    nodes["recorder"].close()
    executor.shutdown()
    messages = list(BagReader(tmp_path / "bag", on_warning=lambda text: None))
    odom = [m for m in messages if m.topic == "/odom"]
    clock = [m for m in messages if m.topic == "/clock"]
    expected = [k * 20_000_000 for k in range(plant.samples_published)]
    assert [m.log_time_ns for m in clock] == expected
    assert len(odom) == plant.samples_published
    # and every message of the others: the plant's and the controller's writers had matched
    # the recorder before t = 0 (their lockstep.readers), one /joint_states a sample, one
    # command a sample, one /tracking_error a sample that ran the law
    for topic, n in per_topic.items():
        assert sum(m.topic == topic for m in messages) == n, topic


@pytest.mark.timeout(60)
def test_participants_are_ready_only_once_their_readers_read_what_they_publish(ros_context):
    """With lockstep.readers naming the recorder, the controller and the path publisher say
    ready only once a node of that name subscribes to their topics and their writers have
    matched it: a writer sends to matched readers only, so the bag would lose the first
    samples' commands and errors otherwise. Robot time waits for them meanwhile."""
    scenario = parse_scenario({**SCENARIOS["pid_figure_eight"], "duration": 1.0})
    params = node_parameters(scenario, "lockstep", 1.0, recording=True)
    params["plant_sim"]["lockstep.participants"] = ["ct_controller", "path_publisher"]
    params["plant_sim"]["min_odom_subscribers"] = 2
    assert params["ct_controller"]["lockstep.readers"] == ["recorder"]
    nodes = make_nodes(ros_context, params)
    plant = nodes["plant_sim"]
    executor = executor_with(ros_context, list(nodes.values()))
    spin_until(executor, lambda: False, 1.5)  # no recorder: nobody says ready
    assert plant.handshake.ready == set() and not plant.started
    recorder = Node("recorder", context=ros_context)
    for topic, kind in (
        ("/wheel_effort_controller/commands", Float64MultiArray),
        ("/tracking_error", JointState),
        ("/desired_trajectory", JointTrajectory),
    ):
        recorder.create_subscription(kind, topic, lambda m: None, 10)
    executor.add_node(recorder)
    assert spin_until(executor, lambda: plant.finished, 30.0)
    assert plant.handshake.ready == {"ct_controller", "path_publisher"} and plant.failure is None
    executor.shutdown()


@pytest.mark.timeout(60)
@pytest.mark.parametrize("clock_mode", ["realtime", "fast"])
def test_a_recorded_realtime_or_fast_run_starts_once_the_recorder_reads_every_writer(
    ros_context, clock_mode
):
    """Realtime and fast: with the recorder among the participants, its being on the graph
    with the plant's writers matched to it is not enough. The controller and the path
    publisher say ready once it reads what they write, so the bag holds their messages from
    the first sample (the start used to wait only for each node to be on the graph)."""
    scenario = parse_scenario({**SCENARIOS["pid_figure_eight"], "duration": 1.0})
    params = node_parameters(scenario, clock_mode, 1.0, recording=True)
    assert "recorder" in params["plant_sim"]["lockstep.participants"]
    nodes = make_nodes(ros_context, params)
    plant, controller = nodes["plant_sim"], nodes["ct_controller"]
    recorder = Node("recorder", context=ros_context)  # stands in for it
    recorder.create_subscription(Odometry, "/odom", lambda m: None, 10)  # the plant's only
    executor = executor_with(ros_context, [*nodes.values(), recorder])
    spin_until(executor, lambda: False, 1.5)
    assert plant.handshake.ready == {"recorder"} and not plant.started
    errors = []
    for topic, kind, keep in (
        ("/wheel_effort_controller/commands", Float64MultiArray, None),
        ("/tracking_error", JointState, errors),
        ("/desired_trajectory", JointTrajectory, None),
    ):
        callback = (lambda m: None) if keep is None else keep.append
        recorder.create_subscription(kind, topic, callback, 10)
    assert spin_until(executor, lambda: plant.finished, 30.0)
    assert plant.failure is None
    assert plant.handshake.ready == {"ct_controller", "path_publisher", "recorder"}
    executor.remove_node(controller)  # it would sample on: what it published stays fixed
    published = controller.core.samples - controller.core.zero_samples
    assert published > 0
    spin_until(executor, lambda: len(errors) >= published, 10.0)
    executor.shutdown()
    assert len(errors) == published  # its first error too


@pytest.mark.timeout(60)
def test_a_lockstep_sample_without_its_reference_waits_and_says_why(ros_context):
    """In lockstep the controller's input watch runs as each sample is handled (no timer on
    the sample clock): an odometry sample with no reference window is not answered, and the
    controller says what it waits for."""
    scenario = parse_scenario({**SCENARIOS["pid_figure_eight"], "duration": 2.0})
    params = node_parameters(scenario, "lockstep", 2.0)
    controller = NODE_CLASSES["ct_controller"](
        context=ros_context, parameter_overrides=overrides(params["ct_controller"])
    )
    plant = Node("plant_sim", context=ros_context)  # stands in for it: one sample, no window
    odom_pub = plant.create_publisher(Odometry, "/odom", 10)
    msg = Odometry()
    msg.header.stamp.nanosec = 20_000_000
    msg.pose.pose.orientation.w = 1.0
    plant.create_timer(0.05, lambda: odom_pub.publish(msg))
    executor = executor_with(ros_context, [controller, plant])
    assert spin_until(executor, lambda: controller.warnings.counts["input"] > 0, 30.0)
    executor.shutdown()
    assert controller.core.odometry.stamp_ns == 20_000_000
    assert controller.commands_published == 0 and controller.core.answered_ns is None
    assert controller.lockstep.now_ns() == 20_000_000


@pytest.mark.timeout(60)
@pytest.mark.parametrize("lag_s", [0.0, 0.1])
def test_the_path_publisher_allows_robot_time_only_through_the_odometry_it_handled(
    ros_context, lag_s
):
    """Its windows cover 2 s ahead, but robot time may pass a sample only once the path
    publisher has handled that sample's /odom, plus ``lockstep.lag`` while no plan has come
    (its checks change nothing then): it says "ready" allowing nothing (-1), and before its
    first /odom no acknowledgement allows t >= 0 (the window it publishes at start-up used to
    allow its whole 2 s: a starved path publisher then missed the first samples, and its
    windows came at other robot times than offline). A plan ends the lag, said once."""
    from rosgraph_msgs.msg import Clock  # noqa: PLC0415
    from sensor_msgs.msg import TimeReference  # noqa: PLC0415
    from trajectory_msgs.msg import JointTrajectory  # noqa: PLC0415

    from wmr_controller.common import topics  # noqa: PLC0415
    from wmr_controller.nodes.plan_msgs import path_from_poses  # noqa: PLC0415
    from wmr_controller.nodes.qos import contract_qos, matched_both_ways  # noqa: PLC0415
    from wmr_controller.runtime.lockstep import ALLOW, READY  # noqa: PLC0415

    scenario = parse_scenario({**SCENARIOS["pid_figure_eight"], "duration": 2.0})
    params = node_parameters(scenario, "lockstep", 2.0)
    params["path_publisher"]["lockstep.lag"] = lag_s
    path = NODE_CLASSES["path_publisher"](
        context=ros_context, parameter_overrides=overrides(params["path_publisher"])
    )
    # what it said at start-up, before anyone could have matched its acknowledgements
    assert path.lockstep.allowed_ns < 0, path.lockstep.allowed_ns
    plant = Node("plant_sim", context=ros_context)  # stands in for it: /clock, /odom, the acks
    plant.create_publisher(Clock, topics.CLOCK, 10)
    odom_pub = plant.create_publisher(Odometry, topics.ODOM, contract_qos(topics.ODOM))
    plan_pub = plant.create_publisher(Path, topics.PLAN, contract_qos(topics.PLAN))
    windows, acks = [], []
    qos = contract_qos(topics.DESIRED_TRAJECTORY)
    plant.create_subscription(JointTrajectory, topics.DESIRED_TRAJECTORY, windows.append, qos)
    plant.create_subscription(
        TimeReference,
        topics.LOCKSTEP_ACK,
        lambda m: acks.append((m.header.frame_id, stamp_to_ns(m.header.stamp))),
        contract_qos(topics.LOCKSTEP_ACK),
    )
    executor = executor_with(ros_context, [path, plant])
    assert spin_until(executor, lambda: any(kind == READY for kind, _ in acks), 30.0)
    assert spin_until(executor, lambda: bool(windows), 10.0), "no window at start-up"
    readers = [sub for sub in path.subscriptions if sub.topic_name == topics.ODOM]
    assert spin_until(executor, lambda: matched_both_ways(odom_pub, readers), 10.0)
    spin_until(executor, lambda: False, 0.3)  # whatever else it would say before a sample
    assert all(t < 0 for _, t in acks), acks
    window = windows[-1]  # its last point but one: the last sample it covers
    covered_ns = stamp_to_ns(window.header.stamp) + stamp_to_ns(window.points[-2].time_from_start)
    lag_ns = round(lag_s * 1e9)
    msg = Odometry()
    msg.pose.pose.orientation.w = 1.0
    for k in (0, 1, 2):
        msg.header.stamp.nanosec = k * 20_000_000
        odom_pub.publish(msg)
        expected = min(covered_ns, k * 20_000_000 + lag_ns)
        assert spin_until(executor, lambda e=expected: (ALLOW, e) in acks, 10.0), acks
    assert max(t for _, t in acks) == min(covered_ns, 40_000_000 + lag_ns), acks
    assert path.lockstep.allowed_ns == min(covered_ns, 40_000_000 + lag_ns)
    # a plan (a straight line ahead of the robot); from then on: only the /odom handled
    plan_readers = [sub for sub in path.subscriptions if sub.topic_name == topics.PLAN]
    assert spin_until(executor, lambda: matched_both_ways(plan_pub, plan_readers), 10.0)
    plan_pub.publish(path_from_poses([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]], 0))
    assert spin_until(executor, lambda: bool(path.plan_events), 10.0)
    msg.header.stamp.nanosec = 60_000_000
    odom_pub.publish(msg)
    assert spin_until(executor, lambda: path.odom_ns == 60_000_000, 10.0)
    spin_until(executor, lambda: path.lockstep.allowed_ns in [t for _, t in acks[-1:]], 2.0)
    executor.shutdown()
    assert path.lockstep.allowed_ns == 60_000_000  # min(its windows' cover, the /odom handled)
    assert acks[-1] == (ALLOW, 60_000_000), acks


def _path_publisher_log(ros_context, capfd, params: dict) -> str:
    """What a path publisher on ``params`` logs over three /odom 20 ms apart."""
    from wmr_controller.common import topics  # noqa: PLC0415
    from wmr_controller.nodes.qos import contract_qos, matched_both_ways  # noqa: PLC0415

    path = NODE_CLASSES["path_publisher"](
        context=ros_context, parameter_overrides=overrides(params)
    )
    plant = Node("plant_sim", context=ros_context)
    odom_pub = plant.create_publisher(Odometry, topics.ODOM, contract_qos(topics.ODOM))
    executor = executor_with(ros_context, [path, plant])
    readers = [sub for sub in path.subscriptions if sub.topic_name == topics.ODOM]
    assert spin_until(executor, lambda: matched_both_ways(odom_pub, readers), 10.0)
    msg = Odometry()
    msg.pose.pose.orientation.w = 1.0
    for k in (0, 1, 2):
        msg.header.stamp.nanosec = k * 20_000_000
        odom_pub.publish(msg)
        assert spin_until(executor, lambda k=k: path.odom_ns == k * 20_000_000, 10.0)
    executor.shutdown()
    path.destroy_node()
    plant.destroy_node()
    return capfd.readouterr().err


def test_a_lag_longer_than_the_odometry_history_is_said(ros_context, capfd):
    """lockstep.lag beyond what the path publisher's /odom history keeps (in samples: the
    period is read from the first two /odom) could drop an /odom a window is due at: one
    warning; a lag within it says nothing."""
    scenario = parse_scenario({**SCENARIOS["pid_figure_eight"], "duration": 2.0})
    params = node_parameters(scenario, "lockstep", 2.0)["path_publisher"]
    # 50 and 1500 samples of 20 ms, with windows of 40 s
    within = _path_publisher_log(
        ros_context, capfd, {**params, "lockstep.lag": 1.0, "horizon": 40.0}
    )
    beyond = _path_publisher_log(
        ros_context, capfd, {**params, "lockstep.lag": 30.0, "horizon": 40.0}
    )
    assert "a window may come late" not in within, within
    assert beyond.count("a window may come late") == 1, beyond
    assert "1500 samples of 0.02 s" in beyond, beyond
