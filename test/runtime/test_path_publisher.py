"""path_publisher's decisions without ROS (runtime/path_publisher.py, ``PathPublisherCore``):
when a window is due, the start on the robot's first odometry, and how far a lockstep run may
go as far as it is concerned (the lag while no plan has come, the windows' cover)."""

import numpy as np

from wmr_controller.common.constants import NS
from wmr_controller.common.topics import MAX_LAG_SAMPLES
from wmr_controller.reference.flat import Circle
from wmr_controller.runtime.path import ReferencePublisher
from wmr_controller.runtime.path_params import path_spec
from wmr_controller.runtime.path_publisher import DISPLAY, PathPublisherCore, Window

T = 20_000_000  # ns: the sample period, the grid's spacing
HORIZON = 2 * NS
PERIOD = NS // 2  # between windows


def core(lockstep=False, lag_ns=0, wait_for_robot=False, origin_ns=0) -> PathPublisherCore:
    reference = ReferencePublisher(Circle(radius=1.0, speed=0.3), origin_ns, T, HORIZON)
    return PathPublisherCore(reference, PERIOD, lockstep, lag_ns, wait_for_robot)


def test_each_window_is_the_reference_on_its_grid_and_sets_the_next_due():
    c = core()
    (w,) = c.window(7 * T + 5)
    assert isinstance(w, Window) and c.windows_published == 1
    # from the grid instant at or before now, horizon / T + 2 points, on the grid
    expected = 7 * T + np.arange(HORIZON // T + 2) * T
    assert w.grid.tolist() == expected.tolist()
    q, dq, d2q = Circle(radius=1.0, speed=0.3).evaluate(expected / NS)
    assert np.array_equal(w.q, q) and np.array_equal(w.dq, dq) and np.array_equal(w.d2q, d2q)
    assert c.window_due_ns == 7 * T + 5 + PERIOD and c.covered_ns == int(expected[-2])


def test_waiting_for_the_robot_gives_no_window_until_its_first_odometry():
    c = core(wait_for_robot=True, origin_ns=3 * NS)
    assert c.window(3 * NS) == [] and c.windows_published == 0
    display, window = c.odometry(stamp_ns=4 * NS + 7, now_ns=4 * NS + 9)
    assert display == DISPLAY  # the reference restarts at the robot's stamp
    assert c.reference.origin_ns == 4 * NS + 7 and window.grid[0] == 4 * NS + 7
    assert c.odometry(stamp_ns=4 * NS + T, now_ns=4 * NS + T) == []  # started: nothing more
    assert c.window(5 * NS)  # and the timer's windows come


def test_a_first_odometry_at_the_origin_keeps_the_reference():
    c = core(wait_for_robot=True, origin_ns=0)
    (window,) = c.odometry(0, 0)
    assert window.grid[0] == 0


def test_lockstep_windows_are_due_at_robot_times():
    c = core(lockstep=True)
    c.window(0)  # the one at start-up
    assert c.window_due_ns == PERIOD
    due = [k * T for k in range(60) if c.sample(k * T)]
    assert due == [PERIOD, 2 * PERIOD]  # every 0.5 s of robot time, at the /odom of then
    assert core(lockstep=False).sample(PERIOD) == []  # out of lockstep: the timer's


def test_lockstep_allows_the_odometry_handled_plus_the_lag_within_the_cover():
    lag = 100 * T
    c = core(lockstep=True, lag_ns=lag)
    c.window(0)
    assert c.allowed() is None  # nothing before the first /odom, not even t = 0
    c.odometry(0, 0)
    assert c.allowed() == min(c.covered_ns, lag) == c.covered_ns  # the window's edge
    c.odometry(T, T)
    assert c.allowed() == c.covered_ns == HORIZON  # 2 s ahead of t = 0, one point spare
    # a plan ends the lag (its checks may change the reference at any sample), said once
    (warning,) = c.plan_arrived()
    assert "lockstep.lag > 0" in warning and c.plan_arrived() == []
    assert c.allowed() == T
    assert core(lockstep=False, lag_ns=lag).lag_ns == 0 and core().allowed() is None


def test_a_lag_longer_than_the_odometry_history_is_warned_once_at_the_second_odometry():
    c = core(lockstep=True, lag_ns=(MAX_LAG_SAMPLES + 1) * T)
    c.reference.horizon_ns = 3600 * NS
    assert c.odometry(0, 0) == []
    (warning,) = c.odometry(T, T)
    assert warning.startswith(f"lockstep.lag is {MAX_LAG_SAMPLES + 1} samples of 0.02 s")
    assert c.odometry(2 * T, 2 * T) == []
    ok = core(lockstep=True, lag_ns=MAX_LAG_SAMPLES * T)
    ok.reference.horizon_ns = 3600 * NS
    assert ok.odometry(0, 0) == [] and ok.odometry(T, T) == []


def test_a_changed_reference_is_published_at_once_and_ends_the_wait():
    c = core(wait_for_robot=True)
    display, window = c.replaced(T)
    assert display == DISPLAY and not c.waiting_for_robot and window.grid[0] == T


def test_from_values_reads_the_node_parameters():
    v = path_spec().defaults()
    v.update({"lockstep.participate": True, "lockstep.lag": 2.0, "use_sim_time": True})
    c = PathPublisherCore.from_values(Circle(radius=1.0, speed=0.3), 0, path_spec().validate(v))
    assert c.reference.spacing_ns == round(v["sample_period"] * NS) and c.lag_ns == 2 * NS
    assert not c.waiting_for_robot  # on sim time robot time starts with this reference
    v.update({"use_sim_time": False, "publish_period": 0.25})
    c.configure(v)
    assert c.publish_period_ns == NS // 4
