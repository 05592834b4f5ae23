"""The hand-written CDR of wire/cdr.py against rclpy's own serialization, both directions:
what we write rclpy reads back field for field, and what rclpy writes we read the same."""

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from builtin_interfaces.msg import Duration  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState, TimeReference  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from wmr_controller.nodes.messages import ns_to_stamp, stamp_to_ns  # noqa: E402
from wmr_controller.wire import cdr  # noqa: E402

NS = 10**9
floats = st.floats(allow_nan=False, width=64)
any_floats = st.floats(width=64)  # NaN and infinities too: the wire carries them
stamps = st.integers(0, 2**31 * NS - 1)
names = st.text(st.characters(codec="utf-8", exclude_characters="\x00"), max_size=12)


def same_float(a, b) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def same_floats(a, b) -> bool:
    return len(a) == len(b) and all(same_float(x, y) for x, y in zip(a, b, strict=True))


@settings(max_examples=60, deadline=None)
@given(stamps, names, names, st.lists(any_floats, min_size=13, max_size=13))
def test_odometry_written_is_read_back_by_rclpy_and_rclpys_is_read_by_us(s, frame, child, v):
    data = cdr.OdometryWriter(frame, child).encode(s, v[0:3], v[3:7], v[7:10], v[10:13])
    msg = deserialize_message(data, Odometry)
    assert stamp_to_ns(msg.header.stamp) == s
    assert (msg.header.frame_id, msg.child_frame_id) == (frame, child)
    p, o, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    got = [p.x, p.y, p.z, o.x, o.y, o.z, o.w, *_xyz(tw.linear), *_xyz(tw.angular)]
    assert same_floats(got, v)
    assert not any(msg.pose.covariance) and not any(msg.twist.covariance)
    # and rclpy's bytes of the same message read the same with our reader (its padding is
    # not zeroed, which the reader must not care about)
    stamp, position, orientation, linear, angular = cdr.read_odometry(serialize_message(msg))
    assert stamp == s
    assert same_floats([*position, *orientation, *linear, *angular], v)


def _xyz(vec):
    return [vec.x, vec.y, vec.z]


def test_odometry_with_covariances_is_read_past_them():
    msg = Odometry()
    msg.header.frame_id = "a"
    msg.child_frame_id = "odd_length"
    msg.pose.covariance = np.arange(36.0)
    msg.twist.covariance = -np.arange(36.0)
    msg.twist.twist.angular.z = 3.5
    msg.pose.pose.orientation.w = 1.0
    _, _, orientation, linear, angular = cdr.read_odometry(serialize_message(msg))
    assert orientation == (0.0, 0.0, 0.0, 1.0) and angular == (0.0, 0.0, 3.5)


@settings(max_examples=60, deadline=None)
@given(names, st.lists(any_floats, max_size=5))
def test_command_both_ways(label, values):
    msg = deserialize_message(cdr.command_cdr(label, values), Float64MultiArray)
    assert msg.layout.dim[0].label == label and len(msg.layout.dim) == 1
    assert msg.layout.dim[0].size == msg.layout.dim[0].stride == len(values)
    assert same_floats(list(msg.data), values)
    assert cdr.read_command(serialize_message(msg))[0] == label
    assert same_floats(cdr.read_command(serialize_message(msg))[1], values)


def test_command_without_or_with_several_dimensions():
    plain = Float64MultiArray(data=[1.0, 2.0])
    assert cdr.read_command(serialize_message(plain)) == ("", (1.0, 2.0))
    two = Float64MultiArray(data=[3.0])
    two.layout.dim = [MultiArrayDimension(label="first@1"), MultiArrayDimension(label="x")]
    two.layout.data_offset = 7
    assert cdr.read_command(serialize_message(two)) == ("first@1", (3.0,))


@settings(max_examples=40, deadline=None)
@given(stamps, names, st.lists(names, max_size=3), st.data())
def test_joint_state_is_read_back_by_rclpy(s, frame, joint_names, data):
    n = len(joint_names)
    position, velocity, effort = (
        data.draw(st.lists(any_floats, min_size=k, max_size=k)) for k in (n, n, max(0, n - 1))
    )
    msg = deserialize_message(
        cdr.joint_state_cdr(s, frame, joint_names, position, velocity, effort), JointState
    )
    assert stamp_to_ns(msg.header.stamp) == s and msg.header.frame_id == frame
    assert list(msg.name) == joint_names
    for got, want in ((msg.position, position), (msg.velocity, velocity), (msg.effort, effort)):
        assert same_floats(list(got), want)
    # and rclpy's own bytes of it read by us
    stamp, frame_back, names_back, *arrays = cdr.read_joint_state(serialize_message(msg))
    assert (stamp, frame_back, names_back) == (s, frame, joint_names)
    for got, want in zip(arrays, (position, velocity, effort), strict=True):
        assert same_floats(list(got), want)


@settings(max_examples=40, deadline=None)
@given(stamps, names, stamps, names)
def test_time_reference_both_ways(s, frame, ref, source):
    msg = deserialize_message(cdr.time_reference_cdr(s, frame, ref, source), TimeReference)
    assert (stamp_to_ns(msg.header.stamp), msg.header.frame_id) == (s, frame)
    assert (stamp_to_ns(msg.time_ref), msg.source) == (ref, source)
    assert cdr.read_time_reference(serialize_message(msg)) == (s, frame, ref, source)


@given(stamps)
def test_clock_both_ways(s):
    assert stamp_to_ns(deserialize_message(cdr.clock_cdr(s), Clock).clock) == s
    assert cdr.read_clock(serialize_message(Clock(clock=ns_to_stamp(s)))) == s


def _rclpy_trajectory(stamp, frame, joint_names, offsets, q, dq, d2q, effort=()):
    msg = JointTrajectory(joint_names=joint_names)
    msg.header.stamp, msg.header.frame_id = ns_to_stamp(stamp), frame
    for j, offset in enumerate(offsets):
        p = JointTrajectoryPoint()
        p.positions, p.velocities, p.accelerations = list(q[j]), list(dq[j]), list(d2q[j])
        p.effort = list(effort)
        sec, nanosec = divmod(offset, NS)
        p.time_from_start = Duration(sec=sec, nanosec=nanosec)
        msg.points.append(p)
    return msg


@settings(max_examples=60, deadline=None)
@given(stamps, names, st.integers(0, 4), st.integers(0, 30), st.data())
def test_trajectory_both_ways(s, frame, joints, n, data):
    """Any number of joints and points (the block layout of the later points included)."""
    joint_names = [f"j{k}" for k in range(joints)]
    values = st.lists(st.lists(floats, min_size=joints, max_size=joints), min_size=n, max_size=n)
    q, dq, d2q = (np.array(data.draw(values), dtype=float).reshape(n, joints) for _ in range(3))
    offsets = sorted(data.draw(st.lists(st.integers(0, 2**31 * NS - 1), min_size=n, max_size=n)))
    msg = deserialize_message(
        cdr.trajectory_cdr(s, frame, joint_names, offsets, q, dq, d2q), JointTrajectory
    )
    assert stamp_to_ns(msg.header.stamp) == s and msg.header.frame_id == frame
    assert list(msg.joint_names) == joint_names and len(msg.points) == n
    for j, p in enumerate(msg.points):
        assert list(p.positions) == q[j].tolist() and list(p.velocities) == dq[j].tolist()
        assert list(p.accelerations) == d2q[j].tolist() and len(p.effort) == 0
        assert p.time_from_start.sec * NS + p.time_from_start.nanosec == offsets[j]
    read = cdr.read_trajectory(
        serialize_message(_rclpy_trajectory(s, frame, joint_names, offsets, q, dq, d2q)), 100
    )
    assert (read.stamp_ns, read.frame_id, read.joint_names) == (s, frame, joint_names)
    assert list(read.offsets_ns) == offsets
    assert read.count == n  # before points is built (from the block, if read as one)
    assert [tuple(map(list, p)) for p in read.points] == [
        (q[j].tolist(), dq[j].tolist(), d2q[j].tolist()) for j in range(n)
    ]


def test_trajectory_with_ragged_points_and_effort_is_read_as_sent():
    msg = _rclpy_trajectory(
        5,
        "odom",
        ["x", "y", "theta"],
        [0, 1],
        [[1.0], [2.0, 3.0]],
        [[], [4.0]],
        [[5.0, 6.0, 7.0, 8.0], []],
        effort=(9.0,),
    )
    read = cdr.read_trajectory(serialize_message(msg), 10)
    assert read.count == 2
    assert read.points == [((1.0,), (), (5.0, 6.0, 7.0, 8.0)), ((2.0, 3.0), (4.0,), ())]


@pytest.mark.parametrize(
    "data",
    [b"", b"\x00\x01\x00", b"\x00\x01\x00\x00\x01", b"\x07\x07\x00\x00" + bytes(40)],
)
def test_garbage_is_a_cdr_error_not_a_crash(data):
    for read in (
        cdr.read_odometry,
        cdr.read_command,
        cdr.read_time_reference,
        cdr.read_joint_state,
    ):
        with pytest.raises(cdr.CdrError):
            read(data)
    with pytest.raises(cdr.CdrError):
        cdr.read_trajectory(data, 10)


def test_a_truncated_message_is_a_cdr_error_at_every_length():
    odom = cdr.OdometryWriter("odom", "base_link").encode(1, (0,) * 3, (0,) * 4, (0,) * 3, (0,) * 3)
    window = cdr.trajectory_cdr(0, "odom", ["x"], [0, 1, 2], *[np.ones((3, 1))] * 3)
    command = cdr.command_cdr("ct_controller@5", [1.0, 2.0])
    joints = cdr.joint_state_cdr(1, "odom", ["x", "y"], [1.0, 2.0], [3.0, 4.0], [5.0, 6.0])
    for data, read in (
        (odom, cdr.read_odometry),
        (command, cdr.read_command),
        (joints, cdr.read_joint_state),
        (window, lambda d: cdr.read_trajectory(d, 10)),
    ):
        read(data)
        for k in range(4, len(data)):
            with pytest.raises(cdr.CdrError):
                read(data[:k])


def test_a_huge_count_is_refused_before_anything_is_allocated():
    data = bytearray(cdr.command_cdr("a", [1.0]))
    data[-16:-12] = (2**31).to_bytes(4, "little")  # the data count (then padding, a double)
    with pytest.raises(cdr.CdrError, match="longer than the message"):
        cdr.read_command(bytes(data))


def test_big_endian_payloads_are_read():
    """A Clock, a command and an Odometry in big-endian CDR (encapsulation 00 00), by hand."""
    be = b"\x00\x00\x00\x00"
    clock = be + struct.pack(">iI", 7, 9)
    assert cdr.read_clock(clock) == 7 * NS + 9
    # dim count, label "ab", size, stride, data_offset, data count, pad to 8, one double
    body = struct.pack(">II3sx", 1, 3, b"ab\x00") + struct.pack(">IIIIxxxxd", 1, 1, 0, 1, 1.5)
    assert cdr.read_command(be + body) == ("ab", (1.5,))
    # an Odometry: stamp, frame "o", child "b", pad to 8, pose, covariance, twist, covariance
    values = [float(k) for k in range(13)]
    covariance = struct.pack(">36d", *range(36))
    odom = struct.pack(">iII2sxxI2s", 3, 4, 2, b"o\x00", 2, b"b\x00") + bytes(2)
    odom += struct.pack(">7d", *values[:7]) + covariance + struct.pack(">6d", *values[7:])
    stamp, position, orientation, linear, angular = cdr.read_odometry(be + odom + covariance)
    assert stamp == 3 * NS + 4 and [*position, *orientation, *linear, *angular] == values


def test_one_joint_state_writer_for_messages_of_any_lengths():
    writer = cdr.JointStateWriter("base", ["left_wheel", "r"])
    for counts in ((2, 2, 2), (0, 1, 3), (2, 2, 2), (0, 0, 0)):
        values = [[float(k + 10 * j) for k in range(n)] for j, n in enumerate(counts)]
        msg = deserialize_message(writer.encode(7, *values), JointState)
        assert [list(msg.position), list(msg.velocity), list(msg.effort)] == values
        assert list(msg.name) == ["left_wheel", "r"] and msg.header.frame_id == "base"
