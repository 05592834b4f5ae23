"""Hostile messages: every subscription callback fed arbitrary values (hypothesis).

The nodes are built once per test, their callbacks called directly, the clock set by hand
(use_sim_time, ROS time override), the publishers replaced by recorders. Each example is a
sequence of messages; the properties: no callback raises; a message is refused, with one
counted warning of the documented kind, exactly when the documented rules say so; warnings
are throttled; the next sample's torque is finite and within max_wheel_torque.
"""

import math
import struct
import time

import pytest

pytest.importorskip("rclpy")

from builtin_interfaces.msg import Duration, Time  # noqa: E402
from geometry_msgs.msg import PoseStamped, Quaternion  # noqa: E402
from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from nav_msgs.msg import Odometry, Path  # noqa: E402
from nodes_harness import overrides  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rclpy.time import Time as RosTime  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from wmr_controller.laws.registry import LAW_TYPES  # noqa: E402
from wmr_controller.nodes.controller_node import ControllerNode  # noqa: E402
from wmr_controller.nodes.path_publisher_node import PathPublisherNode  # noqa: E402
from wmr_controller.nodes.recorder_node import RecorderNode  # noqa: E402
from wmr_controller.nodes.reference_msgs import sampled_from_msg  # noqa: E402
from wmr_controller.recording.bag_reader import BagReader  # noqa: E402
from wmr_controller.runtime.controller_params import build_law  # noqa: E402
from wmr_sim.plant_node import PlantNode  # noqa: E402

NS = 1_000_000_000
LIMIT = 1e9  # the documented bound on every input magnitude (SI units)
INT32, UINT32 = (-(2**31), 2**31 - 1), (0, 2**32 - 1)
RUN = settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None
)

# ---- strategies -------------------------------------------------------------------------------
EXTREMES = [0.0, -0.0, 1e9, -1e9, 1e9 * (1 + 2**-52), 1e300, -1e308, 1e-300, 5e-324]
EXTREMES += [math.nan, math.inf, -math.inf]
hostile = st.one_of(st.floats(-10.0, 10.0), st.sampled_from(EXTREMES), st.floats(allow_nan=True))
plausible = st.one_of(st.floats(-10.0, 10.0), st.sampled_from([1e9, -1e9, 1e-300, 0.0]))
value = st.one_of(plausible, hostile)
triple = st.one_of(
    st.lists(value, min_size=3, max_size=3),
    st.lists(value, min_size=3, max_size=3),
    st.lists(value, max_size=5),  # missing or extra values
)


@st.composite
def stamps(draw, recent_ns=(-int(0.3e9), int(0.2e9))):
    """(sec, nanosec): near the clock (offset from it, resolved later), or anything."""
    if draw(st.booleans()):
        return ("offset", draw(st.integers(*recent_ns)))
    return ("raw", draw(st.integers(*INT32)), draw(st.integers(*UINT32)))


def stamp_msg(spec, now_ns):
    if spec[0] == "raw":
        return Time(sec=spec[1], nanosec=spec[2])
    sec, nanosec = divmod(max(0, now_ns + spec[1]), NS)
    return Time(sec=min(sec, INT32[1]), nanosec=nanosec)


@st.composite
def quaternions(draw):
    kind = draw(st.sampled_from(["planar", "unit", "scaled", "raw"]))
    if kind == "raw":
        return draw(st.lists(hostile, min_size=4, max_size=4))
    yaw = draw(st.one_of(st.floats(-4.0, 4.0), st.sampled_from([1e300, -1e9, 5e-324])))
    x, y, z, w = 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    if kind == "unit":  # roll/pitch too: still a unit quaternion
        x, y = draw(st.floats(-0.5, 0.5)), draw(st.floats(-0.5, 0.5))
        n = math.sqrt(x * x + y * y + z * z + w * w)
        x, y, z, w = x / n, y / n, z / n, w / n
    if kind == "scaled":
        k = draw(st.sampled_from([1e-300, 1e300, 0.0, 1.001, 0.9999, -1.0, math.nan]))
        x, y, z, w = x * k, y * k, z * k, w * k
    return [x, y, z, w]


@st.composite
def odometry(draw):
    return (
        "odom",
        draw(stamps()),
        draw(st.lists(value, min_size=2, max_size=2)),
        draw(quaternions()),
        draw(st.lists(value, min_size=3, max_size=3)),  # twist linear.x, linear.y, angular.z
    )


@st.composite
def trajectory(draw):
    names = draw(
        st.one_of(
            st.just(["x", "y", "theta"]),
            st.sampled_from([[], ["x", "y"], ["theta", "y", "x"], ["x", "y", "theta", "z"]]),
        )
    )
    n = draw(st.integers(0, 5))
    if draw(st.booleans()):  # a grid, increasing
        spacing = draw(st.sampled_from([1, 20_000_000, NS, 10**6 * NS]))
        offsets = [k * spacing for k in range(n)]
    else:  # anything: repeated, decreasing, huge
        offsets = draw(st.lists(st.integers(-(2**62), 2**62), min_size=n, max_size=n))
    points = [
        (divmod(o, NS), draw(triple), draw(triple), draw(triple))
        for o in offsets
        if INT32[0] <= o // NS <= INT32[1]
    ]
    return ("ref", draw(stamps((-int(0.05e9), 0))), names, points)


@st.composite
def good_odometry(draw):
    """Odometry the controller accepts: near the clock, unit quaternion, |values| <= 1e9."""
    yaw = draw(st.floats(-4.0, 4.0))
    return (
        "odom",
        ("offset", draw(st.integers(-int(0.3e9), int(0.2e9)))),
        draw(st.lists(plausible, min_size=2, max_size=2)),
        [0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)],
        draw(st.lists(plausible, min_size=3, max_size=3)),
    )


@st.composite
def good_trajectory(draw):
    """A window the controller accepts, covering the clock's instant."""
    n = draw(st.integers(2, 5))
    spacing = draw(st.sampled_from([20_000_000, NS]))
    three = st.lists(plausible, min_size=3, max_size=3)
    points = [(divmod(k * spacing, NS), draw(three), draw(three), draw(three)) for k in range(n)]
    return (
        "ref",
        ("offset", -draw(st.integers(0, (n - 1) * spacing))),
        ["x", "y", "theta"],
        points,
    )


def odometry_msg(event, now_ns):
    _, stamp, (x, y), q, (vx, vy, wz) = event
    msg = Odometry()
    msg.header.stamp = stamp_msg(stamp, now_ns)
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation = Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.angular.z = vx, vy, wz
    return msg


def trajectory_msg(event, now_ns):
    _, stamp, names, points = event
    msg = JointTrajectory(joint_names=names)
    msg.header.stamp = stamp_msg(stamp, now_ns)
    for (sec, nanosec), q, dq, d2q in points:
        msg.points.append(
            JointTrajectoryPoint(
                positions=q,
                velocities=dq,
                accelerations=d2q,
                time_from_start=Duration(sec=sec, nanosec=nanosec),
            )
        )
    return msg


def ns_of(stamp) -> int:
    return stamp.sec * NS + stamp.nanosec


# ---- the documented refusal rules, stated independently of the node code ----------------------
def odometry_refusal(msg, last_ns, now_ns, timeout_ns, lockstep=False):
    o = msg.pose.pose.orientation
    norm2 = o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w
    if not (abs(norm2 - 1.0) <= 1e-3):
        return "bad_odometry"
    p, t = msg.pose.pose.position, msg.twist.twist
    if not all(abs(v) <= LIMIT for v in (p.x, p.y, t.linear.x, t.linear.y, t.angular.z)):
        return "bad_odometry"
    reference_ns = max(now_ns, last_ns) if lockstep and last_ns is not None else now_ns
    stamp = ns_of(msg.header.stamp)
    if stamp - reference_ns > timeout_ns:
        return "odometry_future"
    if last_ns is not None and stamp < last_ns:
        return "odometry_backwards"
    return None


def trajectory_refused(msg) -> bool:
    if list(msg.joint_names) != ["x", "y", "theta"] or not msg.points:
        return True
    times = []
    for p in msg.points:
        for values in (p.positions, p.velocities, p.accelerations):
            if len(values) != 3 or not all(abs(v) <= LIMIT for v in values):
                return True
        times.append(ns_of(p.time_from_start) / NS)  # the node compares float seconds
    return any(b <= a for a, b in zip(times, times[1:], strict=False))


class Recorded:
    """Stands in for a publisher or a logger: keeps what it is given (what a node publishes
    as CDR bytes, deserialized as ``msg_type``)."""

    def __init__(self, msg_type=None):
        self.messages, self.lines, self.msg_type = [], [], msg_type

    def publish(self, msg):
        if isinstance(msg, bytes):
            msg = deserialize_message(msg, self.msg_type)
        self.messages.append(msg)

    def warning(self, text):
        self.lines.append(text)

    def get_subscription_count(self):
        return 1  # it takes every message: a subscriber


def wire(msg) -> bytes:
    """A message as the nodes' raw subscriptions get it."""
    return serialize_message(msg)


def set_clock(node, now_ns):
    node.get_clock().set_ros_time_override(RosTime(nanoseconds=now_ns))


def assert_throttled(warnings, lines, kinds, elapsed_s):
    """At most one log line per kind per throttle period, each giving the running count."""
    for kind in kinds:
        mine = [line for line in lines if f"[{kind}: " in line]
        assert len(mine) <= 1 + elapsed_s / warnings.period, (kind, len(mine))
    assert all(line.endswith("so far]") for line in lines)


# ---- controller -------------------------------------------------------------------------------
REFUSALS = ("bad_odometry", "odometry_future", "odometry_backwards", "bad_reference")


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
@pytest.mark.timeout(120)
@pytest.mark.parametrize("kind", list(LAW_TYPES))
def test_controller_refuses_bad_input_and_keeps_torque_bounded(ros_context, kind):
    gains = {f"gains.{a}.{t}": 1e6 for a in ("x", "y", "theta") for t in "pdi"}  # the maxima
    node = ControllerNode(
        context=ros_context,
        parameter_overrides=overrides(
            {"controller_type": kind, "use_sim_time": True, "input_timeout": 0.5, **gains}
        ),
    )
    node.cmd_pub, node.err_pub = Recorded(Float64MultiArray), Recorded(JointState)
    node.warnings.logger = Recorded()
    limit = node.core.law.model.max_wheel_torque
    timeout_ns = node.core.input_timeout_ns
    expected = dict.fromkeys(REFUSALS, 0)
    ran_law, seen = [], {"examples": 0, "messages": 0, "max_torque": 0.0}

    @settings(RUN, max_examples=200)
    @given(
        now_ns=st.one_of(st.integers(0, INT32[1] * NS), st.sampled_from([0, INT32[1] * NS])),
        good=st.tuples(good_trajectory(), good_odometry()),
        events=st.lists(
            st.one_of(
                odometry(),
                trajectory(),
                st.tuples(st.just("tick"), st.integers(-NS // 10, NS // 10)),
            ),
            max_size=6,
        ),
    )
    def run(now_ns, good, events):
        events = [*good, *events]
        seen["examples"] += 1
        seen["messages"] += sum(e[0] != "tick" for e in events)
        node.core.odometry = node.core.reference = None
        node.core.set_law(build_law(node.params.values))
        for event in events:
            if event[0] == "tick":
                now_ns = max(0, now_ns + event[1])
                set_clock(node, now_ns)
                continue
            set_clock(node, now_ns)
            if event[0] == "odom":
                msg = odometry_msg(event, now_ns)
                last = node.core.odometry
                why = odometry_refusal(msg, last and last.stamp_ns, now_ns, timeout_ns)
                node._on_odom(wire(msg))
                accepted = node.core.odometry is not last
            else:
                msg = trajectory_msg(event, now_ns)
                why = "bad_reference" if trajectory_refused(msg) else None
                last = node.core.reference
                node._on_reference(wire(msg))
                accepted = node.core.reference is not last
            assert accepted == (why is None), (why, msg)
            if why:
                expected[why] += 1
            assert {k: node.warnings.counts[k] for k in REFUSALS} == expected
        set_clock(node, now_ns)
        before = len(node.err_pub.messages)
        node._sample(now_ns)
        tau = node.cmd_pub.messages[-1].data
        assert len(tau) == 2 and all(abs(v) <= limit for v in tau), list(tau)  # NaN fails
        seen["max_torque"] = max(seen["max_torque"], *map(abs, tau))
        if len(node.err_pub.messages) > before:  # the law ran: its outputs are finite
            ran_law.append(1)
            err = node.err_pub.messages[-1]
            assert all(math.isfinite(v) for v in (*err.position, *err.velocity, *err.effort))

    t0 = time.monotonic()
    run()
    assert_throttled(node.warnings, node.warnings.logger.lines, REFUSALS, time.monotonic() - t0)
    assert sum(expected.values()) > 20  # the strategies did produce refusals...
    assert len(ran_law) >= 5  # ...and samples where the law ran on what was accepted
    print(f"\n{kind}: {seen}, law ran {len(ran_law)}, refused {expected}, limit {limit}")
    node.destroy_node()


def test_controller_handles_huge_finite_values_in_the_law(ros_context):
    """The largest accepted inputs, gains at their maxima: torque saturated, never inf/NaN."""
    for kind in LAW_TYPES:
        node = ControllerNode(
            context=ros_context,
            parameter_overrides=overrides(
                {"controller_type": kind, "use_sim_time": True}
                | {f"gains.{a}.{t}": 1e6 for a in ("x", "y", "theta") for t in "pdi"}
            ),
        )
        node.cmd_pub, node.err_pub = Recorded(Float64MultiArray), Recorded(JointState)
        limit = node.core.law.model.max_wheel_torque
        now = 10 * NS
        set_clock(node, now)
        for sign in (1.0, -1.0):
            ref = ("ref", ("offset", 0), ["x", "y", "theta"], [])
            ref[3].extend(((k, 0), [sign * LIMIT] * 3, [LIMIT] * 3, [-LIMIT] * 3) for k in (0, 1))
            node._on_reference(wire(trajectory_msg(ref, now)))
            odom = ("odom", ("offset", 0), [-sign * LIMIT] * 2, [0.0, 0.0, 0.0, 1.0], [LIMIT] * 3)
            node.core.odometry = None
            node._on_odom(wire(odometry_msg(odom, now)))
            assert node.core.odometry is not None and node.core.reference is not None
            node.core.answered_ns = None
            node._sample(now)
            tau = node.cmd_pub.messages[-1].data
            assert max(abs(v) for v in tau) == pytest.approx(limit), (kind, list(tau))
            now += NS // 50
            set_clock(node, now)
        node.destroy_node()


def test_a_future_stamp_does_not_lock_out_later_odometry(ros_context):
    """A message stamped in 2038 is refused; the correct ones after it are used."""
    for trigger in ("timer", "odom"):
        node = ControllerNode(
            context=ros_context,
            parameter_overrides=overrides({"use_sim_time": True, "trigger": trigger}),
        )
        node.cmd_pub, node.err_pub = Recorded(Float64MultiArray), Recorded(JointState)
        set_clock(node, 5 * NS)
        good = ("odom", ("offset", 0), [0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0])
        node._on_odom(wire(odometry_msg(good, 5 * NS)))
        node._on_odom(wire(odometry_msg(("odom", ("raw", INT32[1], 0), *good[2:]), 5 * NS)))
        assert node.warnings.counts["odometry_future"] == 1
        node._on_odom(wire(odometry_msg(good, 5 * NS + 20_000_000)))
        assert node.core.odometry.stamp_ns == 5 * NS + 20_000_000
        node.destroy_node()


# ---- plant ------------------------------------------------------------------------------------
@pytest.mark.timeout(120)
def test_plant_refuses_bad_commands_and_applies_bounded_torque(ros_context):
    plant = PlantNode(
        context=ros_context,
        parameter_overrides=overrides({"clock_mode": "realtime", "use_sim_time": True}),
    )
    plant.odom_pub, plant.joint_pub = Recorded(Odometry), Recorded(JointState)
    plant.warnings.logger = Recorded()
    limit = plant.sim.model.max_wheel_torque
    state = {"now": plant.sim.time_ns, "refused": 0}

    @RUN
    @given(
        st.lists(
            st.one_of(
                st.lists(value, max_size=4).map(lambda d: ("cmd", d)),
                st.integers(0, NS // 10).map(lambda dt: ("tick", dt)),
            ),
            max_size=10,
        )
    )
    def run(events):
        for kind, arg in events:
            if kind == "tick":
                state["now"] += arg
                continue
            set_clock(plant, state["now"])
            refused = len(arg) != 2 or not all(math.isfinite(v) for v in arg)
            held = plant.sim.command
            plant._on_command(wire(Float64MultiArray(data=arg)))
            state["refused"] += refused
            assert plant.warnings.counts["bad_command"] == state["refused"]
            assert (plant.sim.command == held) if refused else plant.sim.command == tuple(arg)
            applied = plant.sim.applied_command(state["now"])
            assert all(abs(v) <= limit for v in applied), applied
        set_clock(plant, state["now"])
        plant._tick()
        joints = plant.joint_pub.messages[-1]
        assert all(abs(v) <= limit for v in joints.effort), list(joints.effort)
        s = plant.sim.plant.state
        assert all(math.isfinite(v) for v in (s.x, s.y, s.theta, s.v, s.omega))

    t0 = time.monotonic()
    run()
    print(f"\nplant: {state['refused']} commands refused")
    assert state["refused"] > 20
    assert_throttled(
        plant.warnings, plant.warnings.logger.lines, ["bad_command"], time.monotonic() - t0
    )
    plant.destroy_node()


# ---- path publisher ---------------------------------------------------------------------------
PLAN_LIMIT = 1e6  # m: plan coordinates beyond this are refused (reference/plan_geometry)
unit_yaw = st.floats(-10.0, 10.0).map(lambda yaw: (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))
orientation = st.one_of(
    *[unit_yaw] * 3,
    *[st.just((0.0, 0.0, 0.0, 1.0))] * 3,  # Nav2's NavFn: the identity
    st.tuples(value, value, value, value),  # mostly not a unit quaternion
)


def _unit(q) -> bool:
    n = sum(c * c for c in q)
    return math.isfinite(n) and abs(n - 1.0) <= 1e-3


@pytest.mark.timeout(300)
def test_path_publisher_refuses_bad_plans_and_publishes_only_usable_windows(ros_context):
    node = PathPublisherNode(
        context=ros_context,
        parameter_overrides=overrides(
            {"trajectory.type": "hold", "use_sim_time": True, "plan.on_refusal": "hold"}
        ),
    )
    node.traj_pub, node.path_pub = Recorded(JointTrajectory), Recorded(Path)
    node.warnings.logger, node.status_pub = Recorded(), Recorded()
    node._on_timer()  # the republish timer
    counts = {"refused": 0, "plans": 0}
    coordinate = st.one_of(
        *[st.floats(-1.0, 1.0)] * 4,
        st.floats(-50.0, 50.0),
        st.sampled_from([1e7, -1e7, 1e300]),
        hostile,
    )
    pose = st.tuples(coordinate, coordinate, orientation)
    near = st.floats(-1.0, 1.0)
    place = st.one_of(*[st.floats(-5.0, 5.0)] * 3, value)  # odometry: mostly plausible
    plausible_pose = st.tuples(near, near, st.one_of(unit_yaw, st.just((0.0, 0.0, 0.0, 1.0))))

    identity = (0.0, 0.0, 0.0, 1.0)

    @settings(RUN, max_examples=40)
    @example([("plan", []), ("plan", [])])  # a cancel, and one while it stops: the stop goes on
    @example(  # two plans that must be taken, whatever else hypothesis tries
        [
            ("near", [(0.0, 0.0, identity), (0.5, 0.0, identity), (1.0, 0.3, identity)]),
            ("tick", NS),
            ("near", [(0.3, 0.0, identity), (0.8, -0.2, identity)]),
        ]
    )
    @given(
        st.lists(
            st.one_of(
                st.lists(pose, max_size=8).map(lambda p: ("plan", p)),
                st.lists(plausible_pose, min_size=1, max_size=5).map(lambda p: ("near", p)),
                st.tuples(place, place, orientation, value, value).map(lambda o: ("odom", o)),
                st.integers(0, 10 * NS).map(lambda dt: ("tick", dt)),
            ),
            max_size=4,
        )
    )
    def run(events):
        now = node.get_clock().now().nanoseconds
        for kind, arg in events:
            if kind == "tick":
                now += arg
                set_clock(node, now)
                node._on_timer()  # the republish timer
            elif kind == "odom":
                msg = Odometry()
                msg.header.stamp = stamp_msg(("offset", 0), now)
                x, y, q, v, w = arg
                msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
                msg.pose.pose.orientation = Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])
                msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, w
                bad = node.warnings.counts["bad_odometry"]
                node._on_odom(wire(msg))
                usable = _unit(q) and all(
                    math.isfinite(c) and abs(c) <= LIMIT for c in (x, y, v, w)
                )
                assert node.warnings.counts["bad_odometry"] == bad + (not usable)
            else:
                if kind == "near":  # a plausible plan, about where the robot is
                    r = node.robot
                    near_origin = r is None or max(abs(r.x), abs(r.y)) > 1e3
                    ox, oy = (0.0, 0.0) if near_origin else (r.x, r.y)
                    arg = [(x + ox, y + oy, q) for x, y, q in arg]
                msg = Path()
                for x, y, q in arg:
                    ps = PoseStamped()
                    ps.pose.position.x, ps.pose.position.y = x, y
                    ps.pose.orientation = Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])
                    msg.poses.append(ps)
                must_refuse = not all(
                    math.isfinite(c) and abs(c) <= PLAN_LIMIT and _unit(q)
                    for x, y, q in arg
                    for c in (x, y)
                )
                before, published = node.trajectory, len(node.traj_pub.messages)
                answers, stopping = len(node.status_pub.messages), node.plans.core.stopped
                node._on_plan(msg)
                counts["plans"] += 1
                status = node.status_pub.messages[answers].values[0].value  # answered at once
                refused = status == "refused"
                assert refused or not must_refuse, (arg, status)
                assert (status == "canceled") == (not arg), (arg, status)  # empty: a cancel
                counts["refused"] += refused
            # every refusal is warned and answered "refused" on /plan_status: the answers to
            # /plan, and a deferred plan that its retry (at a window) then refuses
            refusals = sum(m.values[0].value == "refused" for m in node.status_pub.messages)
            assert node.warnings.counts["bad_plan"] == refusals
            if kind in ("plan", "near"):
                kept = status == "canceled" and stopping  # a stop under way goes on
                if status in ("refused", "unchanged", "deferred") or kept:  # as it was
                    assert node.trajectory is before
                else:
                    assert len(node.traj_pub.messages) == published + 1
            sampled_from_msg(node.traj_pub.messages[-1])  # the controller accepts it

    t0 = time.monotonic()
    run()
    print(f"\npath_publisher: {counts['refused']} of {counts['plans']} plans refused")
    assert counts["refused"] > 10 and counts["plans"] - counts["refused"] >= 2
    assert_throttled(node.warnings, node.warnings.logger.lines, ["bad_plan"], time.monotonic() - t0)
    node.destroy_node()


def test_path_publisher_refuses_a_plan_with_too_many_poses(ros_context):
    node = PathPublisherNode(
        context=ros_context,
        parameter_overrides=overrides(
            {"trajectory.type": "hold", "plan.max_poses": 10_000, "plan.on_refusal": "hold"}
        ),
    )
    node.traj_pub, node.path_pub = Recorded(JointTrajectory), Recorded(Path)
    node.status_pub = Recorded()
    msg = Path()
    for i in range(10_001):
        ps = PoseStamped()
        ps.pose.position.x = 0.01 * i - node.cg_offset  # from the axle point of the hold
        msg.poses.append(ps)
    before = node.trajectory
    node._on_plan(msg)
    assert node.trajectory is before and node.warnings.counts["bad_plan"] == 1
    assert "plan.max_poses" in node.status_pub.messages[-1].message
    del msg.poses[5_000:]
    node._on_plan(msg)  # the same plan, shorter: accepted, its display path capped
    assert node.trajectory is not before
    assert len(node.path_pub.messages[-1].poses) <= 2_001
    node.destroy_node()


# ---- recorder: raw bytes in, the same bytes in the bag ----------------------------------------
def header_stamp(data: bytes):
    """An independent reading of the CDR header stamp (4-byte encapsulation, int32, uint32);
    bytes that do not start as CDR does (0, then the kind) have none."""
    if len(data) < 12 or data[0] != 0:
        return None
    sec, nanosec = struct.unpack("<iI" if data[1] & 1 else ">iI", data[4:12])
    return sec * NS + nanosec


@pytest.mark.timeout(120)
def test_recorder_stores_any_bytes_exactly(ros_context, tmp_path):
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=overrides({"output": str(tmp_path / "bag"), "topics": ["/odom"]}),
    )
    callback = recorder.recorded_subscriptions["/odom"].callback
    sent = []

    @settings(RUN, max_examples=60)
    @given(st.lists(st.binary(max_size=300), max_size=20))
    def run(payloads):
        for data in payloads:
            callback(data)
        sent.extend(payloads)

    run()
    print(f"\nrecorder: {len(sent)} payloads, {sum(map(len, sent))} bytes")
    recorder.close()
    assert recorder.failure is None
    messages = list(BagReader(tmp_path / "bag"))
    assert [m.data for m in messages] == sent
    for m in messages:
        stamp = header_stamp(m.data)
        assert m.publish_time_ns == (stamp if stamp and stamp > 0 else m.log_time_ns)
    recorder.destroy_node()
