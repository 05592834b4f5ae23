"""Nav2's speed_limit on the plan interface, without ROS: the re-timed reference
(reference/retime.py) against the one it re-times (the same path, point for point; every
speed scaled by limit / peak after the ramp; position, velocity and acceleration equal at the
switch, so the wheel torque of the inverse dynamics has no step), and SpeedLimiter on a
PlanInterface (a 50 % limit mid-drive, a limit raised again, plans after it)."""

import math

import numpy as np
import pytest

from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.paper import Hold
from wmr_controller.reference.plan_examples import example_case
from wmr_controller.reference.plan_geometry import polyline_distance
from wmr_controller.reference.retime import (
    RAMP_SLOPE,
    RetimedTrajectory,
    Warp,
    ramp_time,
    remaining_peak_speed,
)
from wmr_controller.runtime.follow_path_speed import RETIMED, SpeedLimiter
from wmr_controller.runtime.path import ReferencePublisher
from wmr_controller.runtime.path_params import path_spec
from wmr_controller.runtime.path_plans import PlanInterface
from wmr_controller.sim.plan_closed_loop import start_pose

MODEL = DiffDriveModel(robot_from_parameter_file())
D = MODEL.d
SPACING = 20_000_000
STRAIGHT = np.column_stack([np.linspace(0.0, 8.0, 9), np.zeros(9), np.zeros(9)])
ZIGZAG = example_case("zigzag")[0]
A_MAX, V_MAX = 0.5, 0.5  # plan.max_acceleration, plan.max_speed defaults


def interface(plan):
    values = path_spec().validate({})
    q0 = start_pose(plan, D)
    pub = ReferencePublisher(Hold(q0), 0, SPACING, 2 * NS)
    plans = PlanInterface(pub, MODEL, values)
    assert plans.plan(plan, 0, RobotState(*q0)).status == "accepted"
    return plans, values


def torques(traj, t):
    m = traj.motion(t, positions=False)
    tl, tr = MODEL.inverse_reduced_dynamics(m.speed, m.omega, m.dspeed, m.alpha)
    return np.column_stack([tl, tr])


# ---- the warp --------------------------------------------------------------------------------
def test_the_warp_derivatives_and_inverse():
    w = Warp(3.0, 1.0, 0.4, 2.0)
    t = np.linspace(-1.0, 5.0, 6001)
    sigma, s1, s2, s3 = w(t)
    h = t[1] - t[0]
    assert np.allclose(np.gradient(sigma, h)[1:-1], s1[1:-1], atol=1e-5)
    assert np.allclose(np.gradient(s1, h)[1:-1], s2[1:-1], atol=1e-3)
    assert np.allclose(np.gradient(s2, h)[2:-2], s3[2:-2], atol=2e-2)
    assert sigma[t <= 0] == pytest.approx(3.0 + t[t <= 0])  # identity before the switch
    assert np.all(s1[t >= 2.0] == pytest.approx(0.4)) and np.abs(s2).max() <= RAMP_SLOPE * 0.6 / 2
    assert np.allclose(w.inverse(sigma), t, atol=1e-9)
    with pytest.raises(ValueError):
        Warp(0.0, 1.0, 1.5, 1.0)


def test_the_ramp_keeps_the_deceleration_within_the_limit():
    assert ramp_time(0.5, 0.5, 0.5, 2.0) == 2.0
    assert ramp_time(-0.9, 2.0, 0.5, 1.0) == pytest.approx(RAMP_SLOPE * 0.9 * 2.0 / 0.5)


# ---- the re-timed reference -------------------------------------------------------------------
@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
@pytest.mark.parametrize("plan", [STRAIGHT, ZIGZAG], ids=["straight", "zigzag"])
def test_a_retimed_reference_is_the_same_path_at_half_the_speed_without_a_step(plan):
    plans, _ = interface(plan)
    base = plans.core.trajectory
    tau = 6.0  # mid-drive
    new = RetimedTrajectory(base, tau, 1.0, 0.5, 2.0)
    t = np.arange(0.0, new.duration, 0.002)
    m, b0 = new.motion(t), base.motion(np.array([tau]))
    for key in ("p", "dp", "d2p", "d3p", "heading", "speed", "dspeed", "omega", "alpha"):
        assert np.allclose(getattr(m, key)[0], getattr(b0, key)[0], atol=1e-12), key
    # the same path: every new point on the base's path from tau
    tb = np.arange(tau, base.duration, 0.002)
    assert polyline_distance(m.p, base.motion(tb).p).max() < 2e-4
    # after the ramp: half the speed the base has at the same point of its path
    after = t >= 2.0
    sigma = new.warp(t[after])[0]
    assert np.allclose(m.speed[after], 0.5 * base.motion(sigma).speed, atol=1e-12)
    assert np.abs(m.speed).max() <= np.abs(b0.speed[0]) + 1e-12
    assert new.end_pose[0] == pytest.approx(base.end_pose[0]) and new.duration > base.duration
    # no torque step: sample to sample (20 ms) no larger than the base's own
    tau_new = torques(new, np.arange(0.0, new.duration, 0.02))
    tau_base = torques(base, np.arange(tau, base.duration, 0.02))
    assert np.abs(np.diff(tau_new, axis=0)).max() <= np.abs(np.diff(tau_base, axis=0)).max() + 1e-9
    assert np.abs(m.dspeed).max() <= A_MAX * (1 + 1e-6)


def test_remaining_peak_speed():
    plans, _ = interface(STRAIGHT)
    traj = plans.core.trajectory
    assert remaining_peak_speed(traj, 5.0) == pytest.approx(V_MAX, rel=1e-6)
    assert remaining_peak_speed(traj, traj.duration + 1.0) == 0.0


# ---- SpeedLimiter on the plan interface -------------------------------------------------------
def test_half_the_limit_mid_drive_halves_the_speed_and_a_raise_speeds_it_up_again():
    plans, values = interface(STRAIGHT)
    pub = plans.publisher
    limiter = SpeedLimiter()
    now = 5 * NS + 3_000_000  # between grid instants, cruising at 0.5 m/s
    grid = now - now % SPACING
    before = pub.window(grid)
    event = limiter.apply(plans, values, True, 50.0, now)
    assert event.status == "accepted" and event.changed and event.info["join"] == RETIMED
    assert limiter.max_speed == 0.25 and plans.core.settings.limits.max_speed == 0.25
    assert pub.origin_ns == grid and not limiter.pending
    after = pub.window(grid)
    for a, b in zip(before[1:], after[1:], strict=True):  # q, dq, d2q at the switch
        assert np.abs(a[0] - b[0]).max() < 1e-9
    _, _, dq, _ = pub.window(grid + 3 * NS)
    assert math.hypot(*dq[0, :2]) == pytest.approx(0.25, rel=1e-6)  # after the 2 s ramp
    # the same limit again: nothing to do
    assert limiter.apply(plans, values, True, 50.0, now + 3 * NS) is None
    # raised while the ramp is under way: done once it is over
    assert limiter.apply(plans, values, False, 0.3, now + NS) is None and limiter.pending
    assert limiter.retry(plans, now + NS + 45 * SPACING) is None  # 1.9 s: still in the ramp
    event = limiter.retry(plans, grid + 2 * NS)
    assert event.info["join"] == RETIMED and not limiter.pending
    t_switch = grid + 2 * NS
    ramp = plans.core.trajectory.warp.ramp
    _, _, dq, _ = pub.window(t_switch + int((ramp + 0.1) * NS))
    assert math.hypot(*dq[0, :2]) == pytest.approx(0.3, rel=1e-6)
    # removed (0: no limit): the plan's own timing again, never faster
    later = t_switch + 3 * NS
    event = limiter.apply(plans, values, True, 0.0, later)
    assert event.status == "accepted" and limiter.max_speed == V_MAX
    traj = plans.core.trajectory
    assert traj.warp.f1 == 1.0 and traj.base is not None
    t = np.arange(0.0, traj.duration, 0.02)
    assert np.abs(traj.motion(t, positions=False).speed).max() == pytest.approx(V_MAX, rel=1e-3)
    assert np.abs(traj.motion(t, positions=False).dspeed).max() <= A_MAX * (1 + 1e-6)


def test_plans_after_a_limit_are_timed_under_it():
    plans, values = interface(STRAIGHT)
    SpeedLimiter().apply(plans, values, False, 0.2, 5 * NS)
    other = STRAIGHT.copy()
    other[:, 1] = 0.05  # another route: a new plan
    q = plans.publisher.trajectory.evaluate(8.0)[0]
    event = plans.plan(other, 8 * NS, RobotState(q[0], q[1], q[2], 0.2, 0.0))
    assert event.status == "accepted", event.reason
    t = np.arange(0.0, plans.core.trajectory.duration, 0.02)
    assert np.abs(plans.core.trajectory.motion(t, positions=False).speed).max() <= 0.2 * 1.001


@pytest.mark.parametrize(("percentage", "limit"), [(True, 120.0), (False, -1.0), (True, math.nan)])
def test_a_limit_that_is_no_limit_is_refused(percentage, limit):
    plans, values = interface(STRAIGHT)
    with pytest.raises(ConfigError, match="speed_limit"):
        SpeedLimiter().apply(plans, values, percentage, limit, NS)
