"""The plan reference core (wmr_controller/reference): geometry, timing, joins, direction.

Expectations are independent of the code under test: finite differences of the returned
positions, the model's q-form computed torque (M d2q + N projected, not the reduced inverse
dynamics the core uses), brute-force distances, analytic facts (rest, symmetric fillets).
"""

import math

import numpy as np
import pytest

from wmr_controller.common.errors import ConfigError
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference import plan_examples as ex
from wmr_controller.reference.paper import Hold
from wmr_controller.reference.plan_geometry import (
    CurvePath,
    PlanRefusedError,
    drop_near_duplicates,
    plan_poses,
    polyline_distance,
    simplify,
    unit_fillet,
)
from wmr_controller.reference.plan_segments import PlannedTrajectory
from wmr_controller.reference.plan_settings import PlanSettings
from wmr_controller.reference.plan_timing import Limits, path_time_law, turn_time_law
from wmr_controller.reference.plan_torque import wheel_torque_peak
from wmr_controller.reference.planned import PlanReference

MODEL = DiffDriveModel(robot_from_parameter_file())
D = MODEL.d
SETTINGS = PlanSettings()
CASES = ex.example_cases()
L_PLAN = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 3.0, 0.0], [6.0, 4.0, 0.0]])


def robot_at(poses, heading=None, v=0.0, omega=0.0):
    """A RobotState whose axle point is at the plan's first pose."""
    x, y = poses[0, 0], poses[0, 1]
    if heading is None:
        heading = math.atan2(*(poses[1, :2] - poses[0, :2])[::-1])
    return RobotState(x + D * math.cos(heading), y + D * math.sin(heading), heading, v, omega)


def planned(poses, settings=SETTINGS, robot=None):
    ref = PlanReference(MODEL, settings)
    out = ref.plan(poses, 0.0, robot or robot_at(np.asarray(poses, dtype=float)))
    assert out.status == "accepted", out.reason
    return ref, out.trajectory


def derivative(f, t, h=1e-5):
    return (f(t + h) - f(t - h)) / (2 * h)


# ---- geometry ------------------------------------------------------------------------------
def test_unit_fillet_is_symmetric_and_its_ends_lie_on_the_legs():
    phi = np.array([0.05, 0.5, 1.0, math.pi / 2, 2.0, -1.2])
    D_, delta, end = unit_fillet(phi)
    # the vertex is on the entry leg (x axis) at D; the exit point is D from it along phi
    vertex_to_end = end - np.column_stack([D_, np.zeros_like(D_)])
    assert np.allclose(np.hypot(*vertex_to_end.T), D_, rtol=0, atol=1e-12)
    assert np.allclose(np.arctan2(vertex_to_end[:, 1], vertex_to_end[:, 0]), phi, atol=1e-12)
    assert np.all(delta > 0.0) and np.all(np.diff(delta[:5]) > 0.0)


@pytest.mark.parametrize("name", sorted(CASES))
def test_path_stays_in_its_corridor_and_is_exactly_parameterized(name):
    plan = CASES[name][0]
    _, traj = planned(plan)
    polyline = plan[:, :2]
    for seg in traj.segments:
        if seg.kind != "drive":
            continue
        s = np.linspace(0.0, seg.path.length, 4000)
        p, th, kap, kr = seg.path.evaluate(s)
        assert polyline_distance(p, polyline).max() <= 0.9 * SETTINGS.corridor + 1e-9
        h = 1e-4
        sm = np.clip(s, h, seg.path.length - h)
        pp, tp, kp, _ = seg.path.evaluate(sm + h)
        pm, tm, km, _ = seg.path.evaluate(sm - h)
        assert np.allclose(
            (pp - pm) / (2 * h), np.column_stack([np.cos(th), np.sin(th)]), atol=2e-6
        )
        assert np.allclose((tp - tm) / (2 * h), kap, atol=1e-3 * (1 + np.abs(kap).max()))
        assert np.allclose((kp - km) / (2 * h), kr, atol=1e-3 * (1 + np.abs(kr).max()))
    # the goal position exactly (the end of the last drive)
    end = [seg for seg in traj.segments if seg.kind == "drive"][-1].end_pose()[0]
    assert np.hypot(*(end - plan[-1, :2])) < 1e-9


def test_simplify_keeps_every_point_within_tolerance():
    rng = np.random.default_rng(4)
    pts = np.cumsum(rng.normal(0.0, 0.05, size=(3000, 2)), axis=0)
    keep, deviation = simplify(pts, 0.02)
    dist = polyline_distance(pts, pts[keep])
    assert dist.max() <= 0.02 + 1e-12
    assert dist.max() <= deviation + 1e-12 <= 0.02 + 2e-12  # a bound: distance to its chord
    assert keep[0] == 0 and keep[-1] == len(pts) - 1


def test_duplicates_and_near_duplicates_are_dropped_goal_kept():
    poses = np.array([[0, 0, 0], [0, 0, 0], [0.0005, 0, 0], [1, 0, 0], [2, 0, 0], [2.0004, 0, 1]])
    keep = drop_near_duplicates(poses.astype(float), 1e-3)
    assert keep.tolist() == [0, 3, 5]


@pytest.mark.parametrize(
    "poses, words",
    [
        ([[0, 0, 0], [1, float("nan"), 0]], "poses[1]"),
        ([[0, 0, 0], [1e7, 0, 0]], "poses[1]"),
        ([[0, 0]], "shape"),
        (np.zeros((0, 3)), "empty"),
        ("abc", "numbers"),
    ],
)
def test_bad_poses_are_refused_naming_what_is_wrong(poses, words):
    with pytest.raises(PlanRefusedError, match=words.replace("[", r"\[").replace("]", r"\]")):
        plan_poses(poses)
    ref = PlanReference(MODEL)
    ref.set_reference(Hold([0.1, 0.0, 0.0]), 0.0)
    out = ref.plan(poses, 0.0)
    assert out.status == "refused" and words.split("[")[0] in out.reason
    assert "\n" not in out.reason


@pytest.mark.parametrize("name", ["corridor", "blend_time", "torque_fraction"])
def test_settings_are_checked(name):
    with pytest.raises(ConfigError, match=f"plan.{name}"):
        PlanSettings(**{name: -1.0})
    with pytest.raises(ConfigError, match="plan.cusps"):
        PlanSettings(cusps="maybe")
    with pytest.raises(ConfigError, match="plan.max_speed"):
        Limits(max_speed=0.0)


# ---- timing --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(CASES))
def test_time_law_keeps_the_limits_and_is_smooth(name):
    plan = CASES[name][0]
    _, traj = planned(plan)
    L = SETTINGS.limits
    for seg in traj.segments:
        if seg.kind == "drive":
            t = np.linspace(0.0, seg.law.duration, 20001)
            s, v, a, _ = seg.law(t)
            _, _, kap, kr = seg.path.evaluate(s)
            tol = 1 + 1e-6
            assert v.max() <= L.max_speed * tol and v.min() >= 0.0
            assert np.abs(a).max() <= L.max_acceleration * tol
            assert (v * v * np.abs(kap)).max() <= L.max_lateral_acceleration * tol
            assert (np.abs(kap) * v).max() <= L.max_yaw_rate * tol
            assert np.abs(kr * v * v + kap * a).max() <= L.max_yaw_acceleration * tol
            # consistent derivatives, continuous acceleration (bounded jerk 2 a_max / tau)
            dt = t[1] - t[0]
            jerk_bound = 2 * L.max_acceleration / L.smoothing_time
            assert np.abs(np.gradient(s, t) - v)[1:-1].max() < jerk_bound * dt * dt
            assert np.abs(np.diff(a)).max() <= jerk_bound * dt * 1.01
            assert v[0] == pytest.approx(0.0, abs=1e-9) and a[0] == pytest.approx(0.0, abs=1e-9)
            assert v[-1] == 0.0 and s[-1] == pytest.approx(s.max())


def test_turn_in_place_is_rest_to_rest_within_limits():
    L = Limits()
    law = turn_time_law(-2.5, L)
    t = np.linspace(0.0, law.duration, 5001)
    s, v, a, _ = law(t)
    assert s[0] == 0.0 and s[-1] == pytest.approx(2.5, abs=1e-12)
    assert v.max() <= L.max_yaw_rate * (1 + 1e-9) and np.abs(a).max() <= L.max_yaw_acceleration
    assert v[0] == v[-1] == 0.0


def test_reference_is_feasible_consistent_and_within_the_torque_share():
    for name in ("grid_5cm", "zigzag", "reverse_cusp"):
        _, traj = planned(CASES[name][0])
        t = np.linspace(0.01, traj.duration - 0.01, 3001)
        q, dq, d2q = traj.evaluate(t)
        assert np.abs(traj.feasibility_residual(t, D)).max() < 1e-9
        fq = derivative(lambda x, tr=traj: tr.evaluate(x)[0], t)
        fdq = derivative(lambda x, tr=traj: tr.evaluate(x)[1], t)
        fq[:, 2] = np.angle(np.exp(1j * fq[:, 2] * 1e-5)) / 1e-5
        # positions carry ~1e-8 m of rounding on long plans (second differences of the
        # time law's double integral, ~1e6 m s^2 after 200 s): 1e-3 m/s at h = 1e-5 s
        assert np.abs(fq - dq).max() < 1e-3
        assert np.abs(fdq - d2q).max() < 2e-3
        # the q-form computed torque (eq. 1 projected), not the reduced inverse dynamics
        allowed = SETTINGS.torque_fraction * MODEL.max_wheel_torque
        for k in range(0, len(t), 7):
            tau3 = MODEL.generalized_force(q[k], dq[k], d2q[k])
            assert max(map(abs, MODEL.wheel_torques(q[k, 2], tau3))) <= allowed * (1 + 1e-6)
        assert wheel_torque_peak(traj, MODEL) <= allowed


def test_tight_limits_are_met_by_slowing_down_not_by_saturating():
    weak = DiffDriveModel(robot_from_parameter_file().scaled(max_wheel_torque=0.2))
    ref = PlanReference(weak, PlanSettings())
    plan = CASES["zigzag"][0]
    out = ref.plan(plan, 0.0, robot_at(plan))
    assert out.status == "accepted"
    assert wheel_torque_peak(out.trajectory, weak) <= 0.5 * weak.max_wheel_torque
    _, fast = planned(plan)
    assert out.trajectory.duration > fast.duration


# ---- direction -----------------------------------------------------------------------------
def test_reverse_leg_is_driven_backwards_with_a_stop_at_the_cusp():
    plan = CASES["reverse_cusp"][0]
    _, traj = planned(plan)
    drives = [s for s in traj.segments if s.kind == "drive"]
    assert [d.reverse for d in drives] == [False, True]
    t = np.linspace(drives[1].t0, drives[1].t1, 500)
    m = traj.motion(t)
    assert m.speed.max() <= 1e-12 and m.speed.min() < -0.3
    h = np.column_stack([np.cos(m.heading), np.sin(m.heading)])
    assert np.all((h * m.dp).sum(1) <= 1e-12)  # moving against the heading
    cusp = traj.motion(np.array([drives[0].t1]))
    k = int(np.flatnonzero(np.diff(plan[:, 2]) > 0.3)[0])  # the last forward pose
    assert abs(cusp.speed[0]) < 1e-12 and np.hypot(*(cusp.p[0] - plan[k, :2])) < 0.04
    q_end = traj.evaluate(traj.duration)[0]
    assert abs(np.angle(np.exp(1j * (q_end[2] - plan[-1, 2])))) <= SETTINGS.goal_yaw_tolerance


def test_cusps_refused_by_the_setting_with_the_reason():
    plan = CASES["reverse_cusp"][0]
    ref = PlanReference(MODEL, PlanSettings(cusps="refuse"))
    ref.set_reference(Hold([plan[0, 0] + D, plan[0, 1], 0.0]), 0.0)
    before = ref.trajectory
    out = ref.plan(plan, 0.0)
    assert out.status == "refused" and "cusp" in out.reason and ref.trajectory is before


def test_identity_orientations_drive_forwards_and_the_goal_yaw_is_turned_to():
    plan = np.array([[4.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, -2.0, 0.0], [0.0, -3.0, 1.0]])
    _, traj = planned(plan, robot=robot_at(plan, heading=math.pi))
    m = traj.motion(np.linspace(0, traj.duration, 4000))
    assert m.speed.min() >= -1e-12  # westwards and southwards, but forwards
    assert traj.segments[-1].kind == "turn"
    assert traj.evaluate(traj.duration)[0][2] == pytest.approx(
        1.0 + 2 * math.pi * round((traj.evaluate(traj.duration)[0][2] - 1.0) / (2 * math.pi)),
        abs=1e-9,
    )


def test_out_and_back_is_a_turn_in_place_at_the_far_end():
    out_back = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 0.0], [0.5, 0.0]])
    poses = np.column_stack([out_back, [0.0, 0.0, 0.0, math.pi, math.pi]])
    _, traj = planned(poses)
    kinds = [s.kind for s in traj.segments]
    assert kinds == ["drive", "turn", "drive"]
    assert abs(traj.segments[1].angle) == pytest.approx(math.pi, abs=1e-9)
    assert traj.motion(np.array([traj.segments[1].t0])).p[0] == pytest.approx([2.0, 0.0])


def test_single_pose_plans_turn_in_place_or_drive_there():
    ref = PlanReference(MODEL)
    ref.set_reference(Hold([1.0 + D, 2.0, 0.0]), 0.0)
    out = ref.plan([[1.0, 2.0, 1.2]], 0.0)
    assert out.status == "accepted"
    assert [s.kind for s in out.trajectory.segments] == ["turn"]
    q = out.trajectory.evaluate(out.trajectory.duration)[0]
    assert q[2] == pytest.approx(1.2) and q[:2] == pytest.approx(
        [1.0 + D * math.cos(1.2), 2.0 + D * math.sin(1.2)]
    )
    out = ref.plan([[1.5, 2.0, 0.0]], 10.0)  # yaw 0 alone: no goal yaw, just go there
    end = out.trajectory.motion(np.array([out.trajectory.duration])).p[0]
    assert out.status == "accepted" and end == pytest.approx([1.5, 2.0], abs=1e-9)


# ---- joins ---------------------------------------------------------------------------------
def _continuity(old, old_origin, new, now):
    a = old.evaluate(now - old_origin)
    b = new.evaluate(0.0)
    return max(float(np.abs(x - y).max()) for x, y in zip(a, b, strict=True))


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
@pytest.mark.parametrize("name", sorted(CASES))
def test_replans_join_continuously_and_identical_plans_change_nothing(name):
    plan, replanner, _ = CASES[name]
    replan = replanner()
    ref, traj = planned(plan)
    rng = np.random.default_rng(7)
    kinds = set()
    for i, now in enumerate(np.linspace(1.5, 0.8 * traj.duration, 9)):
        old, origin = ref.trajectory, ref.origin
        m = old.motion(np.array([now - origin]))
        q = old.evaluate(now - origin)[0]
        robot = RobotState(q[0], q[1], q[2], float(m.speed[0]), float(m.omega[0]))
        # a re-plan from just beside the reference (a robot 1 cm off it)
        side = np.array([-math.sin(q[2]), math.cos(q[2])]) * 0.01
        new_plan = replan(m.p[0] + side, rng)
        shift = [(-1) ** i * 1e-3 * (i + 2), 0.0, 0.0]  # unlike any plan before
        new_plan = np.vstack([new_plan[:1], new_plan[1:] + shift])
        out = ref.plan(new_plan, now, robot)
        assert out.status in ("accepted", "deferred"), out.reason
        if out.status == "accepted":
            kinds.add(ref.last_join)
            assert _continuity(old, origin, out.trajectory, now) < 1e-9
            new = out.trajectory
            # no jump later either: where the acceleration changes most from one step to
            # the next, a ten times shorter step changes it about ten times less (a jump
            # would not shrink)
            t = np.linspace(0.0, min(new.duration, 3.0 * SETTINGS.blend_time), 3001)
            q2 = new.evaluate(t)[2]
            k = np.abs(np.diff(q2, axis=0)).max(1).argmax()
            h = t[1] - t[0]
            big = np.abs(np.diff(new.evaluate(t[k] + np.array([0.0, h]))[2], axis=0)).max()
            small = np.abs(np.diff(new.evaluate(t[k] + np.array([0.0, h / 10]))[2], axis=0))
            assert small.max() <= 0.3 * big or big < 1e-9, (t[k], small.max(), big)
        if out.status == "accepted":
            q, dq, _ = out.trajectory.evaluate(0.5)
            robot = RobotState(q[0], q[1], q[2], math.hypot(*dq[:2]), dq[2])
            resent = ref.plan(new_plan, now + 0.5, robot)
            assert resent.status == "unchanged" and resent.trajectory is out.trajectory
    assert kinds, "no plan was joined"


def test_a_plan_far_from_the_robot_is_joined_from_the_robot_or_refused():
    plan = L_PLAN
    ref, traj = planned(plan)
    q = traj.evaluate(4.0)[0]
    pushed = RobotState(q[0], q[1] + 0.5, q[2], 0.0, 0.0)  # 0.5 m off the reference
    out = ref.plan(plan, 4.0, pushed)
    assert out.status == "accepted"
    start = out.trajectory.evaluate(0.0)[0]
    assert start[:2] == pytest.approx([pushed.x, pushed.y], abs=1e-9)
    far = RobotState(q[0], q[1] - 3.0, q[2], 0.0, 0.0)
    before = ref.trajectory
    out = ref.plan(plan + [0.0, 0.0, 0.0], 5.0, far)
    assert out.status == "refused" and "max_join_distance" in out.reason
    assert ref.trajectory is before


def test_stop_brakes_to_rest_on_the_current_path():
    ref, traj = planned(L_PLAN)
    now = 5.0
    out = ref.stop(now)
    new = out.trajectory
    assert _continuity(traj, 0.0, new, now) < 1e-9
    t = np.linspace(0.0, new.duration, 2000)
    m = new.motion(t)
    assert abs(m.speed[-1]) < 1e-12 and np.all(m.speed >= -1e-12)
    assert polyline_distance(m.p, L_PLAN[:, :2]).max() <= 0.9 * SETTINGS.corridor + 1e-9
    q_d, dq_d, _ = new.evaluate(new.duration + 5.0)
    assert np.abs(dq_d).max() == 0.0


def test_planned_trajectory_holds_its_end_pose():
    _, traj = planned(L_PLAN)
    assert isinstance(traj, PlannedTrajectory)
    q, dq, d2q = traj.evaluate(np.array([traj.duration, traj.duration + 100.0]))
    assert np.all(q[0] == q[1]) and not dq.any() and np.abs(d2q).max() < 1e-12


def test_path_time_law_from_a_moving_start():
    path = CurvePath.from_polyline(np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 5.0]]), 0.036)
    law = path_time_law(path, Limits(), s_start=1.0, v0=0.4)
    s, v, a, _ = law(np.array([0.0]))
    L = Limits()  # the smoothing's lead: v0 + a tau / 6 at most
    assert abs(v[0] - 0.4) <= L.max_acceleration * L.smoothing_time / 6 + 1e-9
    assert abs(s[0]) < 0.01
    assert law.length == pytest.approx(path.length - 1.0)


# ---- helpers added for speed: each against a plain formulation ----------------------------
def test_greedy_spacing_equals_the_plain_walk():
    from wmr_controller.reference.plan_geometry import _greedy_spacing

    def walk(pts, spacing):
        keep, last = [0], pts[0]
        for j in range(1, len(pts)):
            if math.hypot(*(pts[j] - last)) >= spacing:
                keep.append(j)
                last = pts[j]
        return keep

    rng = np.random.default_rng(11)
    for _ in range(200):
        n = int(rng.integers(2, 80))
        pts = np.cumsum(rng.normal(0.0, rng.choice([3e-4, 1e-3, 5e-3]), (n, 2)), axis=0)
        assert _greedy_spacing(pts, 1e-3).tolist() == walk(pts, 1e-3)


def test_within_distance_never_says_near_when_far():
    from wmr_controller.reference.plan_geometry import within_distance

    rng = np.random.default_rng(12)
    poly = np.cumsum(rng.normal(0.0, 0.3, (300, 2)), axis=0)
    pts = poly[rng.integers(0, 300, 4000)] + rng.normal(0.0, 0.08, (4000, 2))
    radius = 0.036
    near = within_distance(pts, poly, radius)
    exact = polyline_distance(pts, poly)
    assert not np.any(near & (exact > radius))  # never a false "near"
    assert np.all(near[exact <= 0.95 * radius])  # and near when clearly so
    assert near.sum() > 100


def test_curvature_second_is_the_derivative_of_the_curvature_rate():
    path = CurvePath.from_polyline(np.array([[0.0, 0.0], [1.0, 0.0], [1.5, 0.8], [3.0, 1.0]]), 0.03)
    s = np.linspace(0.001, path.length - 0.001, 5001)
    h = 1e-6
    kr_p = path.evaluate(s + h)[3]
    kr_m = path.evaluate(s - h)[3]
    k2 = path.curvature_second(s)
    inside = np.abs(kr_p - kr_m) < 1.0  # not across a fillet's end (kappa'' jumps there)
    assert np.allclose(((kr_p - kr_m) / (2 * h))[inside], k2[inside], atol=1e-3 * np.abs(k2).max())
    p_no, _, k_no, r_no = path.evaluate(s, positions=False)
    p, _, k, r = path.evaluate(s)
    assert p_no is None and np.array_equal(k_no, k) and np.array_equal(r_no, r)


def test_positions_on_lines_exact_and_in_fillets_by_quadrature_agree_with_integration():
    path = CurvePath.from_polyline(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [4.0, 3.0]]), 0.03)
    s = np.linspace(0.0, path.length, 200001)
    p, th, _, _ = path.evaluate(s)
    # trapezoidal integration of the heading: an independent position
    step = np.diff(s)
    c, sn = np.cos(th), np.sin(th)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (c[1:] + c[:-1]) * step)])
    y = np.concatenate([[0.0], np.cumsum(0.5 * (sn[1:] + sn[:-1]) * step)])
    assert np.abs(p - np.column_stack([x, y])).max() < 1e-7


def test_straight_torque_bound_is_the_largest_along_a_line():
    from wmr_controller.reference.plan_torque import straight_torque_bound

    L = SETTINGS.limits
    v, a = np.meshgrid(np.linspace(-L.max_speed, L.max_speed, 41), np.linspace(-1, 1, 41))
    a = a * L.max_acceleration
    tl, tr = MODEL.inverse_reduced_dynamics(v.ravel(), 0.0 * v.ravel(), a.ravel(), 0.0 * v.ravel())
    brute = max(np.abs(tl).max(), np.abs(tr).max())
    assert straight_torque_bound(MODEL, L) == pytest.approx(brute, rel=1e-12)


@pytest.mark.parametrize("name", ["grid_5cm", "zigzag", "noisy_polyline"])
def test_yaw_jerk_stays_within_what_an_in_place_turn_reaches(name):
    from wmr_controller.reference.plan_timing import yaw_jerk_limit

    _, traj = planned(CASES[name][0])
    J = yaw_jerk_limit(SETTINGS.limits)
    for seg in traj.segments:
        if seg.kind != "drive":
            continue
        t = np.arange(seg.t0, seg.t1, 1e-3)
        alpha = traj.motion(t, positions=False).alpha
        jerk = np.diff(alpha) / 1e-3  # of the yaw acceleration, by finite differences
        assert np.abs(jerk).max() <= J * 1.01


# ---- grid steps on a slope -------------------------------------------------------------------
OBLIQUE = np.array([[0.0, 0.0], [2.0, 11.0], [4.5, 11.3], [9.0, 4.0]])  # m: no axis, no 45 deg


@pytest.mark.parametrize("resolution", [0.05, 0.025])
def test_a_rasterized_route_gets_its_own_lines_back(resolution):
    # the stair steps of an oblique route on a fine grid: the fitted chain's vertices are
    # the route's corners (the second formulation: the route the raster came from), and the
    # path keeps the corridor from the plan's polyline
    from wmr_controller.reference.plan_examples import rasterized
    from wmr_controller.reference.plan_geometry import fitted_chain

    plan = rasterized(OBLIQUE, resolution)
    radius = 0.9 * SETTINGS.corridor
    keep, verts, rooms, gap = fitted_chain(plan[:, :2], radius)
    assert len(verts) == len(OBLIQUE)
    assert np.hypot(*(verts - OBLIQUE).T).max() < resolution
    assert gap <= radius and np.all(rooms > 0.0)
    _, traj = planned(plan)
    t = np.arange(0.0, traj.duration, 0.01)
    assert polyline_distance(traj.motion(t).p, plan[:, :2]).max() <= radius
    drives = [seg for seg in traj.segments if seg.kind == "drive"]
    assert len(drives) == 1 and len(drives[0].path.s0) <= 2 * len(OBLIQUE)  # lines, fillets


def test_a_fine_raster_of_a_route_is_driven_about_as_fast_as_a_coarse_one():
    from wmr_controller.reference.plan_examples import rasterized

    fine, coarse = (planned(rasterized(OBLIQUE, r))[1].duration for r in (0.05, 0.5))
    assert fine <= 1.2 * coarse


@pytest.mark.parametrize("resolution", [0.1, 0.2])
def test_a_coarser_raster_keeps_the_corridor_whichever_way_it_is_smoothed(resolution):
    from wmr_controller.reference.plan_examples import rasterized

    plan = rasterized(OBLIQUE, resolution)
    _, traj = planned(plan)
    t = np.arange(0.0, traj.duration, 0.01)
    assert polyline_distance(traj.motion(t).p, plan[:, :2]).max() <= 0.9 * SETTINGS.corridor


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_fitted_lines_leave_plans_without_such_steps_as_they_were(name, monkeypatch):
    import wmr_controller.reference.plan_builder as builder

    _, fitted = planned(CASES[name][0])
    monkeypatch.setattr(builder, "FIT_VERTICES", 10**9)
    _, plain = planned(CASES[name][0])
    t = np.linspace(0.0, plain.duration, 2001)
    assert fitted.duration == plain.duration
    assert np.array_equal(fitted.motion(t).p, plain.motion(t).p)
