"""Node behaviour in-process: the /plan interface, parameter validation, watchdogs, refusal."""

import math
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Odometry, Path  # noqa: E402
from nodes_harness import executor_with, make_nodes, spin_until  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402

from wmr_controller.common.topics import parse_command_label  # noqa: E402
from wmr_controller.laws.parameters import axis_gains  # noqa: E402
from wmr_controller.nodes.messages import ns_to_stamp, stamp_to_ns, yaw_to_quaternion  # noqa: E402
from wmr_controller.nodes.qos import matched_both_ways  # noqa: E402
from wmr_controller.sim.scenario import parse_scenario  # noqa: E402
from wmr_controller.tools.scenario_params import node_parameters  # noqa: E402

HOLD = {
    "trajectory": {"type": "hold", "pose": [0.0, 0.0, 0.0]},
    "controller": {
        "type": "pd_digital",
        "gains": axis_gains(kp=4.0, kv=4.0),
        "sample_period": 0.02,
    },
    "duration": 16.0,
    "initial_state": {"x": 0.0, "y": 0.0, "theta": 0.0},
}


def lockstep_params(**plant):
    params = node_parameters(parse_scenario(HOLD), "lockstep")
    params["plant_sim"].update(plant)
    return params


@pytest.mark.timeout(120)
def test_plan_in_gives_a_trajectory_the_controller_follows(ros_context):
    params = lockstep_params(min_odom_subscribers=3)  # + the listener
    nodes = make_nodes(ros_context, params)
    nodes["ct_controller"].set_parameters([Parameter("robot.cg_offset", value=0.1)])
    planner = Node("planner", context=ros_context)
    plan_pub = planner.create_publisher(Path, "/plan", 10)
    executor = executor_with(ros_context, [*nodes.values(), planner])
    assert spin_until(
        executor, lambda: matched_both_ways(plan_pub, nodes["path_publisher"].subscriptions), 10.0
    )
    # what a planner publishes: the robot's axle path from where it stands (CG 0.1 m ahead)
    d = nodes["path_publisher"].cg_offset
    waypoints = [(-d, 0.0), (1.0, 0.0), (2.0, 1.0), (2.0, 2.5)]
    plan = Path()
    plan.header.frame_id = "odom"
    for x, y in waypoints:
        ps = PoseStamped()
        ps.pose.position.x, ps.pose.position.y = x, y
        ps.pose.orientation = yaw_to_quaternion(0.0)
        plan.poses.append(ps)
    plan_pub.publish(plan)
    assert spin_until(executor, lambda: nodes["path_publisher"].windows_published >= 2, 5.0)
    odom, errors = [], []
    listener = Node("listener", context=ros_context)
    listener.create_subscription(
        Odometry,
        "/odom",
        lambda m: odom.append((m.pose.pose.position.x, m.pose.pose.position.y)),
        100,
    )
    listener.create_subscription(
        JointState, "/tracking_error", lambda m: errors.append(list(m.position)), 100
    )
    executor.add_node(listener)  # the plant starts once this second /odom subscriber is here
    plant = nodes["plant_sim"]
    assert spin_until(executor, lambda: plant.finished, 90.0)
    traj = nodes["path_publisher"].trajectory
    end = traj.evaluate(traj.duration)[0]
    # the run covers the whole plan and 2 s at rest at its end
    assert traj.duration < HOLD["duration"] - 2.0
    final = np.array(odom[-1])
    assert np.hypot(*(final - end[:2])) < 0.02
    assert final[1] > 2.0  # it really went up the plan, not just stayed
    worst = np.max(np.abs(np.array(errors)[:, :2]))
    assert worst < 0.05, f"tracking error {worst} m on a feasible plan from rest"
    executor.shutdown()


def test_parameters_are_validated_on_set(ros_context):
    nodes = make_nodes(ros_context, lockstep_params(), names=("ct_controller", "plant_sim"))
    ctrl, plant = nodes["ct_controller"], nodes["plant_sim"]
    bad = [
        # each reason names the parameter and the rule it broke (the node's spec words it)
        ("gains.x.p", -1.0, "gains.x.p: must be >= 0, got -1.0"),
        ("gains.y.d", math.nan, "gains.y.d: must be finite, got nan"),
        ("input_timeout", 0.0, "input_timeout: must be >= 0.001"),
        ("controller_type", "lqr", "controller_type: unknown 'lqr'"),
        ("gains.theta.i", "high", "gains.theta.i: expected a number, got 'high'"),
        ("sample_period", 0.01, "read-only parameter: sample_period"),
    ]
    for name, value, reason in bad:
        before = ctrl.get_parameter(name).value
        result = ctrl.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful, name
        assert reason.lower() in result.reason.lower(), (name, result.reason)
        assert ctrl.get_parameter(name).value == before
    result = plant.set_parameters([Parameter("command_timeout", value=-1.0)])[0]
    assert not result.successful
    # accepted gains reach the law used at the next sample
    assert ctrl.set_parameters([Parameter("gains.y.p", value=7.0)])[0].successful
    assert ctrl.core.law.gains.kp == (4.0, 7.0, 4.0)
    assert ctrl.set_parameters([Parameter("controller_type", value="pid_ct")])[0].successful
    assert ctrl.core.law.name == "pid_ct"


def test_bad_parameter_file_value_is_refused_at_start(ros_context):
    params = lockstep_params()
    params["ct_controller"]["gains.x.p"] = -2.0
    with pytest.raises(Exception, match=r"gains\.x\.p"):
        make_nodes(ros_context, params, names=("ct_controller",))


@pytest.mark.timeout(60)
def test_watchdog_zeroes_torque_without_odometry_and_recovers(ros_context):
    params = node_parameters(
        parse_scenario(
            {
                **HOLD,
                "controller": {
                    "type": "pid_ct",
                    "gains": axis_gains(kp=4.0, kv=4.0, ki=1.0),
                    "sample_period": 0.02,
                },
            }
        ),
        "realtime",
    )
    params["ct_controller"]["input_timeout"] = 0.1
    nodes = make_nodes(ros_context, params, names=("path_publisher", "ct_controller"))
    fake = Node("fake_plant", context=ros_context)
    odom_pub = fake.create_publisher(Odometry, "/odom", 10)
    commands = []
    fake.create_subscription(
        Float64MultiArray,
        "/wheel_effort_controller/commands",
        lambda m: commands.append((time.monotonic(), tuple(m.data))),
        100,
    )
    executor = executor_with(ros_context, [*nodes.values(), fake])
    state = {"on": True}

    def publish():
        if state["on"]:
            msg = Odometry()
            msg.header.stamp = fake.get_clock().now().to_msg()
            msg.pose.pose.position.x = -0.1  # behind the hold pose: a nonzero command
            msg.pose.pose.orientation = yaw_to_quaternion(0.0)
            odom_pub.publish(msg)

    fake.create_timer(0.02, publish)
    spin_until(executor, lambda: False, 1.0)
    ctrl = nodes["ct_controller"]
    assert commands and commands[-1][1] != (0.0, 0.0)
    assert ctrl.core.law.integral[0] != 0.0
    state["on"] = False
    stopped, ticks = time.monotonic(), len(ctrl.stats.intervals)

    def zero_since(t0):
        return next((t for t, c in commands if t > t0 and c == (0.0, 0.0)), None)

    assert spin_until(executor, lambda: zero_since(stopped) is not None, 10.0)
    spin_until(executor, lambda: False, 0.2)
    zero_at = zero_since(stopped)
    # input_timeout, then the next tick; one process: a stall of it shows in the tick gaps
    gap = max([0.02, *ctrl.stats.intervals[ticks:]])
    assert zero_at - stopped < 0.1 + 2 * gap + 0.05
    assert all(c == (0.0, 0.0) for t, c in commands if t > zero_at)
    assert ctrl.warnings.counts["input"] > 0
    state["on"] = True
    resumed = time.monotonic()
    moving = lambda: any(t > resumed + 0.05 and c != (0.0, 0.0) for t, c in commands)  # noqa: E731
    assert spin_until(executor, moving, 10.0)
    # the integrator restarted from zero: about 0.1 m * a quarter second, not the old sum
    assert 0.0 < ctrl.core.law.integral[0] < 0.1 * 0.35
    executor.shutdown()


def realtime_plant_and_fake_controller(ros_context, command_timeout: float):
    """A realtime plant alone with a node that publishes commands and takes /odom (robot time
    starts for it): (plant, that node, its command publisher)."""
    params = lockstep_params()["plant_sim"]
    params.update(clock_mode="realtime", command_timeout=command_timeout, duration=0.0)
    params["lockstep.participants"] = []
    params["min_odom_subscribers"] = 1  # the fake controller only
    plant = make_nodes(ros_context, {"plant_sim": params}, names=("plant_sim",))["plant_sim"]
    ctl = Node("fake_controller", context=ros_context)
    pub = ctl.create_publisher(Float64MultiArray, "/wheel_effort_controller/commands", 10)
    ctl.create_subscription(Odometry, "/odom", lambda m: None, 10)
    return plant, ctl, pub


@pytest.mark.timeout(60)
def test_plant_refuses_malformed_commands_and_times_out(ros_context):
    plant, ctl, pub = realtime_plant_and_fake_controller(ros_context, 0.2)
    efforts = []
    ctl.create_subscription(
        JointState,
        "/joint_states",
        lambda m: efforts.append((time.monotonic(), tuple(m.effort))),
        100,
    )
    executor = executor_with(ros_context, [plant, ctl])
    assert spin_until(executor, lambda: matched_both_ways(pub, plant.subscriptions), 10.0)
    for data in ([1.0], [math.nan, 1.0], [1.0, 2.0, 3.0], []):
        pub.publish(Float64MultiArray(data=data))
    assert spin_until(executor, lambda: plant.sim.refused == 4, 5.0)
    assert plant.warnings.counts["bad_command"] == 4
    assert all(e == (0.0, 0.0) for _, e in efforts)
    assert spin_until(executor, lambda: plant.started, 10.0)  # robot time runs
    pub.publish(Float64MultiArray(data=[10.0, 1e6]))  # saturated at max_wheel_torque
    sent = time.monotonic()
    assert spin_until(executor, lambda: any(t > sent and e[0] == 10.0 for t, e in efforts), 2.0)
    lim = plant.sim.model.max_wheel_torque
    assert (10.0, lim) in [e for _, e in efforts]
    spin_until(executor, lambda: False, 0.5)
    late = [e for t, e in efforts if t > sent + 0.2 + 0.05]
    assert late and all(e == (0.0, 0.0) for e in late)
    executor.shutdown()


def labelled(label: str, data) -> Float64MultiArray:
    msg = Float64MultiArray(data=data)
    msg.layout.dim = [MultiArrayDimension(label=label, size=len(data), stride=len(data))]
    return msg


@pytest.mark.timeout(60)
def test_realtime_plant_refuses_late_and_repeated_stamped_commands(ros_context):
    """A command labelled <node>@<t ns> (ct_controller's) older than command_timeout on arrival,
    or not newer than that node's last, is refused, counted and warned; the command held and
    its hold are unchanged. With command_stamps false the late one is taken."""
    plant, ctl, pub = realtime_plant_and_fake_controller(ros_context, 10.0)  # margin for load
    executor = executor_with(ros_context, [plant, ctl])
    assert spin_until(executor, lambda: matched_both_ways(pub, plant.subscriptions), 10.0)
    assert spin_until(executor, lambda: plant.started, 10.0)
    sent = plant.get_clock().now().nanoseconds
    taken = lambda n: lambda: plant.sim.accepted == n  # noqa: E731
    pub.publish(labelled(f"ct_controller@{sent}", [1.0, 1.0]))
    assert spin_until(executor, taken(1), 5.0)
    held_since = plant.sim.command_ns
    # its age when taken, on the one clock: from its stamp to the plant's clock at its arrival
    assert plant.command_age.values_s == [(held_since - sent) / 1e9] and held_since >= sent
    for stamp in (sent - 60 * 10**9, sent):  # a minute old; the first one's stamp again
        pub.publish(labelled(f"ct_controller@{stamp}", [5.0, 5.0]))
    assert spin_until(executor, lambda: plant.sim.stale.get("ct_controller") == 2, 5.0)
    assert plant.warnings.counts["stale_command"] == 2 and plant.sim.accepted == 1
    assert plant.sim.command == (1.0, 1.0) and plant.sim.command_ns == held_since
    plant.set_parameters([Parameter("command_stamps", value=False)])
    pub.publish(labelled(f"ct_controller@{sent - 60 * 10**9}", [3.0, 3.0]))
    assert spin_until(executor, taken(2), 5.0)
    assert plant.sim.command == (3.0, 3.0) and plant.sim.stale == {"ct_controller": 2}
    executor.shutdown()


def test_stamp_conversion_round_trip():
    for ns in (0, 1, 999_999_999, 1_000_000_000, 123_456_789_012):
        s = ns_to_stamp(ns)
        assert s.sec * 1_000_000_000 + s.nanosec == ns


@pytest.mark.timeout(60)
def test_fast_clock_mode_drives_sim_time_and_the_controller_timer(ros_context):
    scenario = parse_scenario(
        {
            **HOLD,
            "trajectory": {"type": "figure_eight", "size": 2.0, "peak_speed": 0.5},
            "initial_state": "reference",
            "duration": 4.0,
        }
    )
    params = node_parameters(scenario, "fast", 4.0)
    params["plant_sim"]["real_time_factor"] = 10.0
    nodes = make_nodes(ros_context, params)
    listener = Node("listener", context=ros_context)
    labels = []  # the sample instant each command is for (its label)
    listener.create_subscription(
        Float64MultiArray,
        "/wheel_effort_controller/commands",
        lambda m: labels.append(parse_command_label(m.layout.dim[0].label)[1]),
        1000,
    )
    executor = executor_with(ros_context, [*nodes.values(), listener])
    plant, ctrl = nodes["plant_sim"], nodes["ct_controller"]
    start = time.monotonic()
    assert spin_until(executor, lambda: plant.finished, 30.0)
    wall = time.monotonic() - start
    assert wall < 4.0 / 2  # faster than real time (nominally 0.4 s at factor 10)
    # the controller's timer ran on /clock: about one sample per 20 ms of sim time
    assert 150 <= ctrl.core.samples <= 205
    assert ctrl.get_clock().now().nanoseconds >= 3_900_000_000
    worst = max(m["max_abs"] for m in ctrl.core.metrics.as_dict().values())
    assert worst < 0.05  # on a feasible reference from a consistent start
    # each instant sampled once: no two commands for one instant (the plant would refuse the
    # second), though the timer on /clock may fire twice on one reading
    assert len(labels) > 100 and labels == sorted(set(labels))
    # the clock stands still now (no more /clock): a timer firing again samples nothing new
    published, repeats = ctrl.commands_published, ctrl.timer_repeats
    ctrl._on_timer()
    ctrl._on_timer()
    new = ctrl.commands_published - published
    assert new <= 1 and new + ctrl.timer_repeats - repeats == 2
    assert ctrl.core.answered_ns == ctrl.get_clock().now().nanoseconds
    executor.shutdown()


@pytest.mark.timeout(60)
def test_controller_predicts_to_when_its_command_acts_and_says_so(ros_context):
    """Realtime: with the prediction the error is for t_k + actuation_latency (stamped so) and
    the robot is predicted under the commands sent; both parameters act at runtime."""
    params = node_parameters(parse_scenario(HOLD), "realtime")
    nodes = make_nodes(ros_context, params, names=("path_publisher", "ct_controller"))
    ctrl = nodes["ct_controller"]
    fake = Node("fake_plant", context=ros_context)
    odom_pub = fake.create_publisher(Odometry, "/odom", 10)
    labels, samples = set(), []  # t_k of each command (its label); (stamp, e_x) of each error
    fake.create_subscription(
        Float64MultiArray,
        "/wheel_effort_controller/commands",
        lambda m: labels.add(parse_command_label(m.layout.dim[0].label)[1]),
        100,
    )
    fake.create_subscription(
        JointState,
        "/tracking_error",
        lambda m: samples.append((stamp_to_ns(m.header.stamp), m.position[0])),
        100,
    )

    def publish():  # a robot standing 0.1 m behind the hold pose, whatever it is commanded
        msg = Odometry()
        msg.header.stamp = fake.get_clock().now().to_msg()
        msg.pose.pose.position.x = -0.1
        msg.pose.pose.orientation = yaw_to_quaternion(0.0)
        odom_pub.publish(msg)

    fake.create_timer(0.02, publish)
    executor = executor_with(ros_context, [*nodes.values(), fake], kind="single")
    latency = 0.03
    ctrl.set_parameters([Parameter("prediction.actuation_latency", value=latency)])
    assert spin_until(executor, lambda: len(samples) > 20, 20.0)
    on = samples[5:21]
    # the error is for the instant the command acts (its command may arrive after it)
    answered = lambda: all(stamp - int(latency * 1e9) in labels for stamp, _ in on)  # noqa: E731
    assert spin_until(executor, answered, 10.0), on[:3]
    # the prediction moved the robot forward (the law pushes it towards the pose):
    # |e_x| < 0.1 m, the odometry's own error
    assert all(0.0 < e < 0.1 for _, e in on), on[:3]
    assert ctrl.core.predictor.predictions >= len(on)
    ctrl.set_parameters([Parameter("prediction.enabled", value=False)])
    spin_until(executor, lambda: False, 0.1)
    samples.clear()
    assert spin_until(executor, lambda: len(samples) > 10, 20.0)
    off = samples[3:11]  # past any error of a predicted sample still on its way
    assert spin_until(executor, lambda: all(stamp in labels for stamp, _ in off), 10.0), off[:3]
    assert all(e == 0.1 for _, e in off), off[:3]
    executor.shutdown()
