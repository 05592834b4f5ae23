"""Plans that change every second, through the processes in lockstep (path_publisher,
ct_controller and plant_sim as installed executables), sent by a planner written from
docs/nodes.md ("Lockstep handshake") alone: ``DocPlanner`` below uses none of this package's
node code, only the messages, fields, order and QoS the doc states.

* the planner takes part: robot time waits for it at every sample, each plan switches at the
  sample it was sent at, and the run is the offline plan loop's (sim/plan_closed_loop) to
  1e-6 m (over its first seconds: rounding at the switches), what test/sim/test_plan_streams.py
  measures on the full runs;
* on the robot itself: on each newest plan from the instant its answer says it takes effect
  (cross-track <= 5 cm backstepping_ct, 10 cm pd_digital), that instant within the stated
  bound (take_bound), never backwards, away from an obstacle that appears at t = 20 s (both
  laws, both streams) by the new plans' clearance minus the corridor;
* an empty plan at 0.5 m/s: at rest within v^2 / (2 a) plus one sample;
* a node publishing /plan without taking part is named in path_publisher's warning.
Each run is a few tens of seconds of robot time: lockstep is deterministic, so a short run
proves what a long one would.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Odometry, Path  # noqa: E402
from process_harness import Processes, domain_env, start_loop  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import TimeReference  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from wmr_controller.laws.parameters import axis_gains, law_of_section  # noqa: E402
from wmr_controller.laws.registry import make_law  # noqa: E402
from wmr_controller.model.dynamics import DiffDriveModel  # noqa: E402
from wmr_controller.model.robot_file import robot_from_parameter_file  # noqa: E402
from wmr_controller.reference.plan_examples import World  # noqa: E402
from wmr_controller.reference.plan_geometry import polyline_distance  # noqa: E402
from wmr_controller.reference.plan_settings import PlanSettings  # noqa: E402
from wmr_controller.reference.plan_streams import (  # noqa: E402
    ObstacleAppears,
    RandomRoutePlanner,
    ShiftingGridPlanner,
)
from wmr_controller.reference.planned import take_bound  # noqa: E402
from wmr_controller.sim.plan_closed_loop import goal_yaw_of, run_plan, start_pose  # noqa: E402
from wmr_controller.sim.scenario import parse_scenario  # noqa: E402
from wmr_controller.tools.scenario_params import node_parameters, params_file_text  # noqa: E402

MODEL = DiffDriveModel(robot_from_parameter_file())
D = MODEL.d
NS = 1_000_000_000
T_NS = 20_000_000
GOAL = (18.5, 18.5)
SETTINGS = PlanSettings()  # path_publisher's plan.* defaults
TAKE_BOUND = take_bound(SETTINGS)  # s: every accepted plan takes effect within it
EQUAL_FOR = 10.0  # s of a stream run compared sample by sample with the offline plan loop
LAWS = {  # controller mapping, cross-track bound (m)
    "backstepping_ct": ({"type": "backstepping_ct", "sample_period": 0.02}, 0.05),
    "pd_digital": (
        {"type": "pd_digital", "gains": axis_gains(kp=4.0, kv=4.0), "sample_period": 0.02},
        0.10,
    ),
}


def reliable(depth):
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def stamp(t_ns: int) -> Time:
    sec, nanosec = divmod(int(t_ns), NS)
    return Time(sec=sec, nanosec=nanosec)


def ns_of(t: Time) -> int:
    return t.sec * NS + t.nanosec


class DocPlanner(Node):
    """A planner that takes part in the lockstep handshake as docs/nodes.md states it: ready
    (time_ref -1 ns: t = 0 waits for its first plan) every 0.1 s before the first sample once
    it sees the plant's /odom and path_publisher reading /plan; then at each sample its
    "allow", after path_publisher answered the plan it sent at that sample, if any.
    ``plans(t_s, robot_axle)``: the poses to send at robot time t_s, or None."""

    def __init__(self, context, plans, name="doc_planner", take_part=True):
        super().__init__(
            name, context=context, parameter_overrides=[Parameter("use_sim_time", value=True)]
        )
        self.plans, self.take_part = plans, take_part
        if take_part:  # one that does not take part has no acknowledgement to send
            self.ack = self.create_publisher(TimeReference, "/lockstep/ack", reliable(100))
        self.plan_pub = self.create_publisher(Path, "/plan", reliable(10))
        self.create_subscription(Odometry, "/odom", self._on_odom, reliable(10))
        self.create_subscription(DiagnosticStatus, "/plan_status", self._on_status, reliable(100))
        self.create_subscription(
            Float64MultiArray,
            "/wheel_effort_controller/commands",
            lambda m: self.torques.append(tuple(m.data)),
            reliable(1000),
        )
        self.create_timer(0.1, self._before_start, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.odom, self.torques, self.sent, self.answers = [], [], {}, {}
        self.awaiting = None

    def _send(self, kind: str, t_ns: int) -> None:
        if self.take_part:
            msg = TimeReference(source=self.get_name(), time_ref=stamp(t_ns))
            msg.header.stamp, msg.header.frame_id = stamp(t_ns), kind
            self.ack.publish(msg)

    def _before_start(self):
        matched = self.count_publishers("/odom") >= 1 and self.plan_pub.get_subscription_count()
        if not self.odom and matched:
            self._send("ready", -1)

    def _on_odom(self, msg: Odometry):
        t_ns = ns_of(msg.header.stamp)
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = math.atan2(2.0 * (o.w * o.z + o.x * o.y), 1.0 - 2.0 * (o.y * o.y + o.z * o.z))
        self.odom.append((t_ns, p.x, p.y, yaw, msg.twist.twist.linear.x))
        axle = np.array([p.x - D * math.cos(yaw), p.y - D * math.sin(yaw)])
        poses = self.plans(t_ns / NS, axle)
        if poses is None:
            self._send("allow", t_ns)
            return
        path = Path()
        path.header.stamp, path.header.frame_id = stamp(t_ns), "odom"
        for x, y, th in np.asarray(poses, dtype=float).reshape(-1, 3).tolist():
            ps = PoseStamped()
            ps.header = path.header
            ps.pose.position.x, ps.pose.position.y = x, y
            ps.pose.orientation.z, ps.pose.orientation.w = math.sin(th / 2), math.cos(th / 2)
            path.poses.append(ps)
        self.sent[t_ns] = np.asarray(poses, dtype=float)
        self.awaiting = t_ns
        self.plan_pub.publish(path)
        if not self.take_part:
            return

    def _on_status(self, msg: DiagnosticStatus):
        values = {kv.key: kv.value for kv in msg.values}
        answered = int(values.get("stamp", "0"))
        self.answers[answered] = (values.get("status"), float(values.get("take", "0")))
        if answered == self.awaiting:
            self.awaiting = None
            self._send("allow", answered)


def every_second(first, stream):
    """plans(t, axle): ``first`` at t = 0, then ``stream(axle)`` at each whole second."""

    def plans(t, axle):
        if t == 0.0:
            return first
        if abs(t - round(t)) < 1e-9:
            return stream(axle)
        return None

    return plans


def lockstep_run(ros_context, tmp_path, law, plans, start, duration, extra=None):
    """The loop as processes on the test's domain, the planner(s) in this process, until the
    plant ends at ``duration``; the DocPlanner (with odometry, torques, plans, answers)."""
    scenario = parse_scenario(
        {
            "controller": LAWS[law][0],
            "trajectory": {"type": "hold", "pose": list(start)},
            "initial_state": {"x": start[0], "y": start[1], "theta": start[2]},
            "duration": duration,
            "integration_step": 0.002,
        }
    )
    params = node_parameters(scenario, "lockstep", duration, planner="doc_planner")
    params["plant_sim"]["min_odom_subscribers"] += len(extra or ())
    path = tmp_path / "params.yaml"
    path.write_text(params_file_text(params))
    procs = Processes(tmp_path, domain_env(ros_context.test_domain_id))
    planner = DocPlanner(ros_context, plans)
    nodes = [planner, *(extra or ())]
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    for node in nodes:
        executor.add_node(node)
    try:
        start_loop(procs, path)
        deadline = time.monotonic() + 240.0
        while procs.running["plant_sim"].poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        code = procs.running["plant_sim"].poll()
        assert code == 0, f"plant_sim ended with {code}:\n{procs.log('plant_sim')[-2000:]}"
        for _ in range(20):  # what is still on its way
            executor.spin_once(timeout_sec=0.01)
        planner.logs = {name: procs.log(name) for name in procs.logs}
    finally:
        procs.stop_all()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
    stamps = np.array([o[0] for o in planner.odom])
    assert np.array_equal(stamps, np.arange(len(stamps)) * T_NS), "a sample missed or doubled"
    assert len(stamps) == round(duration * NS / T_NS) + 1
    return planner


def axle_path(planner):
    o = np.array([x[1:] for x in planner.odom])
    # the axle point, and the body speed (linear.x: the CG's and the axle point's)
    return o[:, :2] - D * np.column_stack([np.cos(o[:, 2]), np.sin(o[:, 2])]), o[:, 3]


STREAMS = {
    "route": lambda: RandomRoutePlanner(World(), GOAL, seed=10),
    "grid": lambda: ShiftingGridPlanner(World(), 0.5, GOAL, seed=10),
}


@pytest.mark.timeout(600)
@pytest.mark.parametrize("stream, law", [("route", "backstepping_ct"), ("grid", "pd_digital")])
def test_a_planner_from_the_docs_takes_part_and_every_plan_takes_effect(
    ros_context, tmp_path, stream, law
):
    first = STREAMS[stream]()((1.5, 1.5))
    duration = 40.0

    def source():
        s = STREAMS[stream]()
        s((1.5, 1.5))  # the first call made ``first``
        return ObstacleAppears(s, first)  # on the route at t = 20 s

    lock = source()
    planner = lockstep_run(
        ros_context, tmp_path, law, every_second(first, lock), start_pose(first, D), duration
    )
    axle, speed = axle_path(planner)
    t = np.arange(len(axle)) * T_NS / NS
    # every plan answered at its own sample (the planner allowed it after the answer)
    assert sorted(planner.sent) == sorted(planner.answers)
    assert len(planner.sent) == int(duration) + 1
    # the nodes drive what the offline plan loop drives with the same stream: to rounding at
    # each switch (the controller may answer its sample with the window of the reference
    # before or after, which agree there to ~1e-15 m), so over the first seconds, before a
    # decision of a later join could take another branch on that rounding
    offline = run_plan(
        MODEL, make_law(law_of_section(LAWS[law][0]), MODEL), first, source(), "replan",
        goal_yaw=goal_yaw_of(first), max_time=duration,
    )  # fmt: skip
    n = int(round(EQUAL_FOR * NS / T_NS))
    assert np.abs(axle[:n] - offline.axle[::10][:n]).max() < 1e-6
    # on each newest plan from its take on, until the next; never backwards
    accepted = sorted(
        (s / NS, planner.sent[s], take)
        for s, (status, take) in planner.answers.items()
        if status == "accepted"
    )
    assert len(accepted) > 10
    # each plan of the stream starts at the robot: accepted at whatever speed it drives
    assert [a for a in planner.answers.values() if a[0] in ("refused", "deferred")] == []
    checked = 0
    for (t0, poses, take), nxt in zip(accepted, [*accepted[1:], None], strict=True):
        assert take <= TAKE_BOUND, (t0, take)  # the stated bound (docs/navigation.md)
        on = (t >= t0 + take) & (t < (duration if nxt is None else nxt[0]))
        if on.any():
            checked += 1
            assert polyline_distance(axle[on], poses[:, :2]).max() <= LAWS[law][1], (t0, take)
    assert checked > 0.5 * len(accepted)
    assert speed.min() > -0.01  # never backwards: no plan has a reverse segment
    assert lock.box is not None
    box = World((lock.box,))
    after = [(t0, poses) for t0, poses, _ in accepted if t0 >= 20.0]
    seg = np.linspace(0.0, 1.0, 11)[:, None, None]
    need = min(
        box.clearance((p[:-1, :2] + seg * np.diff(p[:, :2], axis=0)).reshape(-1, 2)).min()
        for _, p in after
    )
    assert box.clearance(axle[t >= after[0][0]]).min() >= need - SETTINGS.corridor


@pytest.mark.timeout(300)
def test_an_empty_plan_stops_the_robot_within_the_braking_distance(ros_context, tmp_path):
    line = np.column_stack([np.linspace(1.5, 1.5, 2), [1.5, 17.0], [math.pi / 2] * 2])

    def plans(t, axle):
        if t == 0.0:
            return line
        if abs(t - 8.0) < 1e-9:
            return np.zeros((0, 3))  # a cancel at full speed
        return None

    planner = lockstep_run(
        ros_context, tmp_path, "backstepping_ct", plans, start_pose(line, D), 12.0
    )
    axle, _ = axle_path(planner)
    k = int(round(8.0 * NS / T_NS))
    v0 = planner.odom[k][4]
    assert v0 == pytest.approx(0.5, abs=0.01)
    assert planner.answers[8 * NS][0] == "canceled"
    travel = float(np.hypot(*(axle[-1] - axle[k])))
    assert travel <= v0 * v0 / (2 * 0.5) + v0 * T_NS / NS  # v^2 / 2a plus one sample
    assert abs(planner.odom[-1][4]) < 1e-3


@pytest.mark.timeout(300)
def test_a_planner_outside_the_handshake_is_named_in_a_warning(ros_context, tmp_path):
    line = np.column_stack([[1.5, 1.5], [1.5, 5.0], [math.pi / 2] * 2])
    quiet = DocPlanner(
        ros_context, lambda t, axle: line if t == 0.0 else None, "rogue_planner", False
    )
    planner = lockstep_run(
        ros_context,
        tmp_path,
        "backstepping_ct",
        lambda t, axle: line if t == 0.0 else None,
        start_pose(line, D),
        3.0,
        extra=[quiet],
    )
    assert "rogue_planner publishes /plan without taking part" in planner.logs["path_publisher"]
