"""Reference windows as CDR (wire/reference_cdr.py) against the message-object formulation
(nodes/reference_msgs.py) through rclpy's serialization: the same window, the same reference,
the same refusals."""

import numpy as np
import pytest

pytest.importorskip("rclpy")

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from wmr_controller.common.errors import ConfigError  # noqa: E402
from wmr_controller.common.topics import MAX_WINDOW_POINTS
from wmr_controller.nodes.reference_msgs import sampled_from_msg, window_msg  # noqa: E402
from wmr_controller.reference.registry import make_trajectory  # noqa: E402
from wmr_controller.runtime.path import ReferencePublisher  # noqa: E402
from wmr_controller.wire.reference_cdr import sampled_from_cdr, window_cdr  # noqa: E402


def a_window(start_ns=1_234_560_000_000, points=102):
    traj = make_trajectory({"type": "figure_eight", "size": 2.0, "peak_speed": 0.5}, 0.1)
    ref = ReferencePublisher(traj, 7_000_000, 20_000_000, (points - 2) * 20_000_000)
    return ref.window(start_ns)


def test_window_cdr_is_window_msg_on_the_wire():
    grid, q, dq, d2q = a_window()
    ours = deserialize_message(window_cdr(grid, q, dq, d2q, "map"), JointTrajectory)
    theirs = window_msg(grid, q, dq, d2q, "map")
    assert ours == theirs  # rosidl messages compare every field


def test_sampled_from_cdr_is_sampled_from_msg():
    grid, q, dq, d2q = a_window()
    msg = window_msg(grid, q, dq, d2q)
    stamp, traj = sampled_from_cdr(serialize_message(msg))
    stamp_ref, ref = sampled_from_msg(msg)
    assert stamp == stamp_ref == int(grid[0])
    assert np.array_equal(traj.times, ref.times)
    for a, b in zip(traj.points, ref.points, strict=True):
        assert np.array_equal(a, b)
    t = np.linspace(traj.start_time, traj.end_time + 0.1, 57)
    for u in t:
        assert traj.sample(float(u)) == ref.sample(float(u))  # bit for bit


def _bad_messages():
    grid, q, dq, d2q = a_window(points=5)

    def msg():
        return window_msg(grid, q, dq, d2q)

    names = msg()
    names.joint_names = ["x", "y"]
    empty = msg()
    empty.points = []
    short = msg()
    short.points[3].velocities = [1.0, 2.0]
    nan = msg()
    nan.points[2].accelerations = [0.0, float("nan"), 0.0]
    huge = msg()
    huge.points[4].positions = [0.0, 0.0, 2e9]
    both = msg()  # the first problem is the one named
    both.points[1].positions = [float("inf"), 0.0, 0.0]
    both.points[0].accelerations = [1.0]
    backwards = msg()
    backwards.points[2].time_from_start = backwards.points[1].time_from_start
    big_grid, bq, bdq, bd2q = a_window(points=MAX_WINDOW_POINTS + 1)
    too_many = window_msg(big_grid, bq, bdq, bd2q)
    return [names, empty, short, nan, huge, both, backwards, too_many]


@pytest.mark.parametrize("index", range(8))
def test_the_same_refusals_with_the_same_text(index):
    msg = _bad_messages()[index]
    with pytest.raises(ConfigError) as theirs:
        sampled_from_msg(msg)
    with pytest.raises(ConfigError) as ours:
        sampled_from_cdr(serialize_message(msg))
    assert str(ours.value) == str(theirs.value)


def test_bytes_that_are_no_trajectory_are_a_config_error():
    with pytest.raises(ConfigError, match="not a trajectory_msgs/JointTrajectory"):
        sampled_from_cdr(b"\x00\x01\x00\x00" + bytes(3))
