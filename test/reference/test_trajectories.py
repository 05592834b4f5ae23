"""Desired trajectories: analytic derivatives, feasibility, limits, interpolation, config errors."""

import math
import time

import numpy as np
import pytest

from wmr_controller.common.errors import ConfigError
from wmr_controller.reference import waypoints
from wmr_controller.reference.base import Trajectory
from wmr_controller.reference.excitation import Excitation
from wmr_controller.reference.flat import Circle, FigureEight, StraightLine
from wmr_controller.reference.paper import Hold, Linear, Quadratic, Sinusoid
from wmr_controller.reference.registry import TRAJECTORY_TYPES, make_trajectory
from wmr_controller.reference.sampled import SampledTrajectory
from wmr_controller.reference.waypoint_trajectory import WaypointTrajectory

OFFSETS = (0.0, 0.3, -0.15)
L_PATH = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]
ZIGZAG = [[0.0, 0.0], [1.0, 0.5], [2.0, -0.2], [3.5, 0.3], [4.0, 1.5], [3.0, 2.5]]


def feasible(d):
    """One of each kinematically feasible family, for CG offset d."""
    return {
        "line": StraightLine(0.5, heading=2.5, start=(1.0, -2.0), cg_offset=d),
        "circle": Circle(2.0, 0.5, center=(1.0, 1.0), cg_offset=d),
        "figure_eight": FigureEight(2.0, 0.5, cg_offset=d),
        "excitation": Excitation(1.5, 0.6, 0.6, 7.3, cg_offset=d),
        "waypoints_L": WaypointTrajectory(L_PATH, 0.5, 0.5, cg_offset=d),
        "waypoints_zigzag": WaypointTrajectory(ZIGZAG, 0.8, 0.3, cg_offset=d),
    }


def sampled_example():
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.uniform(0.2, 1.0, 8))
    return SampledTrajectory(times, *(rng.normal(size=(8, 3)) for _ in range(3)))


def all_trajectories():
    cases = {f"{name}_d{d}": traj for d in OFFSETS for name, traj in feasible(d).items()}
    cases.update(
        sinusoid=Sinusoid(0.01),
        quadratic=Quadratic(0.005, 0.008, 0.001),
        linear=Linear(0.3, -0.2, 0.1),
        hold=Hold([1.0, 2.0, 0.5]),
        sampled=sampled_example(),
    )
    return cases


CASES = all_trajectories()


def sample_times(traj, n=200, seed=0):
    """Random times over the natural length (or 20 s) and a bit beyond, from t = 0.01 on.

    A SampledTrajectory holds its last values (q constant, dq not zero) after its end: sample
    it strictly between its first and last points.
    """
    rng = np.random.default_rng(seed)
    if isinstance(traj, SampledTrajectory):
        return rng.uniform(traj.start_time + 1e-3, traj.end_time - 1e-3, n)
    return 0.01 + rng.uniform(0.0, 1.1 * (traj.duration or 20.0), n)


@pytest.mark.parametrize("name", sorted(CASES))
def test_derivatives_match_central_differences(name):
    traj = CASES[name]
    t = sample_times(traj)
    h = 1e-5
    q_p, dq_p, _ = traj.evaluate(t + h)
    q_m, dq_m, _ = traj.evaluate(t - h)
    _, dq, d2q = traj.evaluate(t)
    # central differences err by O(h^2 |f'''|) + O(eps |f| / h); scale by the magnitudes
    tol = 1e-6 * (1.0 + np.abs(dq).max())
    np.testing.assert_allclose((q_p - q_m) / (2 * h), dq, rtol=0, atol=tol)
    tol = 1e-6 * (1.0 + np.abs(d2q).max())
    np.testing.assert_allclose((dq_p - dq_m) / (2 * h), d2q, rtol=0, atol=tol)


@pytest.mark.parametrize("name", sorted(CASES))
def test_shapes_for_scalar_and_array_times(name):
    traj = CASES[name]
    assert isinstance(traj, Trajectory)
    t = sample_times(traj, n=7)
    arrays = traj.evaluate(t)
    for k, a in enumerate(arrays):
        assert a.shape == (7, 3)
        for i in (0, 4):
            scalar = traj.evaluate(float(t[i]))[k]
            assert scalar.shape == (3,)
            np.testing.assert_allclose(scalar, a[i], rtol=0, atol=1e-12)
    assert traj.evaluate(list(t[:2]))[0].shape == (2, 3)
    assert np.shape(traj.feasibility_residual(float(t[0]), 0.3)) == ()
    assert traj.feasibility_residual(t, 0.3).shape == (7,)


@pytest.mark.parametrize("d", OFFSETS)
@pytest.mark.parametrize(
    "name", ["line", "circle", "figure_eight", "excitation", "waypoints_L", "waypoints_zigzag"]
)
def test_feasible_families_demand_no_lateral_axle_speed(name, d):
    traj = feasible(d)[name]
    t = np.linspace(0.0, 1.1 * (traj.duration or 20.0), 3001)
    assert np.abs(traj.feasibility_residual(t, d)).max() < 1e-9
    # ... but only for the offset they were built for: the mismatch is (d - d') dtheta
    _, dq, _ = traj.evaluate(t)
    np.testing.assert_allclose(traj.feasibility_residual(t, d + 0.1), -0.1 * dq[:, 2], atol=1e-9)


def test_paper_sinusoid_is_infeasible():
    t = np.linspace(0.0, 2 * math.pi, 1001)
    for d in (0.0, 0.3):
        # -sin(th) c cos t - cos(th) c sin t - d c cos t with th = c sin t ~ 0: about -c sin t
        assert np.abs(Sinusoid(0.01).feasibility_residual(t, d)).max() > 0.5 * 0.01


def axle(traj, t, d):
    """Axle point position and velocity recovered from q_d: p = xy - d h, dp = dxy - d dth n."""
    q, dq, _ = traj.evaluate(t)
    h = np.stack([np.cos(q[:, 2]), np.sin(q[:, 2])], 1)
    n = np.stack([-h[:, 1], h[:, 0]], 1)
    return q[:, :2] - d * h, dq[:, :2] - d * dq[:, 2:3] * n


@pytest.mark.parametrize("d", OFFSETS)
def test_axle_motion_agrees_with_q(d):
    for traj in feasible(d).values():
        t = np.linspace(0.0, traj.duration or 20.0, 301)
        p, dp = axle(traj, t, d)
        p2, dp2, d2p2 = traj.axle_motion(t)
        np.testing.assert_allclose(p2, p, atol=1e-12)
        np.testing.assert_allclose(dp2, dp, atol=1e-12)
        assert traj.axle_motion(1.0)[2].shape == (2,)


@pytest.mark.parametrize("d", OFFSETS)
def test_figure_eight_is_a_gerono_lemniscate_with_the_given_peak_speed(d):
    a, peak = 1.5, 0.7
    traj = FigureEight(a, peak, cg_offset=d)
    t = np.linspace(0.0, traj.duration, 20001)
    p, dp = axle(traj, t, d)
    x, y = p[:, 0], p[:, 1]
    np.testing.assert_allclose(x**4, a**2 * (x**2 - y**2), atol=1e-12)
    assert np.linalg.norm(dp, axis=1).max() == pytest.approx(peak, rel=1e-9)
    np.testing.assert_allclose(np.abs(x).max(), a, rtol=1e-6)
    q0, q1 = traj.evaluate(0.0)[0], traj.evaluate(traj.duration)[0]
    np.testing.assert_allclose(q1, q0, atol=1e-9)  # one period, heading back continuous
    assert np.abs(np.diff(traj.evaluate(t)[0][:, 2])).max() < 0.01  # no 2 pi jumps


@pytest.mark.parametrize("d", OFFSETS)
def test_circle_axle_path_keeps_its_radius(d):
    R, v, c = 2.0, 0.5, np.array([1.0, -1.0])
    traj = Circle(R, v, center=c, cg_offset=d)
    assert traj.duration == pytest.approx(2 * math.pi * R / v)
    t = np.linspace(0.0, 2.5 * traj.duration, 5001)
    p, dp = axle(traj, t, d)
    np.testing.assert_allclose(np.linalg.norm(p - c, axis=1), R, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(dp, axis=1), v, rtol=1e-12)
    np.testing.assert_allclose(p[0], c + [0.0, -R], atol=1e-12)
    q, dq, _ = traj.evaluate(t)
    assert q[0, 2] == 0.0 and np.all(dq[:, 2] > 0)  # starts heading along +x, turns CCW
    np.testing.assert_allclose(q[:, 2], v * t / R, rtol=1e-12)  # continuous past 2 pi


def test_straight_line():
    traj = StraightLine(0.4, heading=-2.0, start=(1.0, 2.0), cg_offset=0.3)
    q, dq, d2q = traj.evaluate(np.array([0.0, 5.0]))
    e = np.array([math.cos(-2.0), math.sin(-2.0)])
    np.testing.assert_allclose(q[:, :2], [[1, 2] + 0.3 * e, [1, 2] + (2.0 + 0.3) * e])
    np.testing.assert_allclose(q[:, 2], -2.0)
    np.testing.assert_allclose(dq, [[*(0.4 * e), 0.0]] * 2)
    assert not d2q.any() and traj.duration is None


def test_hold_is_at_rest():
    q, dq, d2q = Hold((1.0, 2.0, 3.0)).evaluate(np.linspace(-1, 1, 5))
    np.testing.assert_array_equal(q, [[1.0, 2.0, 3.0]] * 5)
    assert not dq.any() and not d2q.any()


# ---- waypoints --------------------------------------------------------------------------------
def smooth_waypoints(n, seed=0):
    """n points along a wavy curve, unevenly spaced (a planner-like path)."""
    s = np.sort(np.random.default_rng(seed).uniform(0.0, 12.0, n))
    s[0], s[-1] = 0.0, 12.0
    return np.stack([s, np.sin(0.8 * s) + 0.2 * s], 1)


@pytest.mark.parametrize(
    "points, vmax, amax",
    [(L_PATH, 0.5, 0.5), (ZIGZAG, 0.8, 0.3), (ZIGZAG, 0.2, 2.0), ([[0, 0], [0.1, 0.05]], 1.0, 1.0)],
)
@pytest.mark.parametrize("d", [0.0, 0.3])
def test_waypoints_respect_limits_and_start_and_end_at_rest(points, vmax, amax, d):
    traj = WaypointTrajectory(points, vmax, amax, cg_offset=d)
    T = traj.duration
    t = np.linspace(-1.0, T + 1.0, 40001)
    p, dp, d2p = traj.axle_motion(t)
    speed, accel = np.linalg.norm(dp, axis=1), np.linalg.norm(d2p, axis=1)
    assert speed.max() <= vmax * (1 + 1e-9)
    assert accel.max() <= amax * (1 + 1e-9)
    assert max(speed.max() / vmax, accel.max() / amax) > 0.9  # not needlessly slow
    # rest with zero acceleration at both ends and holding beyond them
    q, dq, d2q = traj.evaluate(np.array([-1.0, 0.0, T, T + 5.0]))
    assert np.abs(dq).max() < 1e-12 and np.abs(d2q).max() < 1e-12
    np.testing.assert_array_equal(q[0], q[1])
    np.testing.assert_array_equal(q[2], q[3])
    pts = np.asarray(points, dtype=float)
    np.testing.assert_allclose(p[[0, -1]], pts[[0, -1]], atol=1e-12)
    # through every waypoint: within the sample spacing of the dense axle path
    gap = np.linalg.norm(np.diff(p, axis=0), axis=1).max()
    dist = np.linalg.norm(p[:, None, :] - pts[None], axis=2).min(axis=0)
    assert dist.max() <= gap


@pytest.mark.parametrize("points", [L_PATH, ZIGZAG, smooth_waypoints(12, seed=4)])
def test_waypoint_path_is_c3_with_straight_ends(points):
    spline = WaypointTrajectory(points, 0.5, 0.5).spline
    u = spline.knots
    eps = 1e-9 * spline.length
    left, right = spline(u[1:-1] - eps), spline(u[1:-1] + eps)
    for k in range(4):  # P, P', P'', P''' continuous at the inner knots
        scale = 1.0 + np.abs(left[k]).max()
        np.testing.assert_allclose(left[k], right[k], rtol=0, atol=1e-6 * scale)
    # P'''' too (C^4): P''' is quadratic on each segment, so the one-sided stencils
    # (5 f_1 - 8 f_2 + 3 f_3) / 2h with f_j = P'''(u -+ j h) give P'''' at u from either side
    h = 1e-3 * np.diff(u).min()
    f = [spline(u[1:] - j * h)[3] for j in (1, 2, 3)]
    g = [spline(u[:-1] + j * h)[3] for j in (1, 2, 3)]
    left4 = (5 * f[0] - 8 * f[1] + 3 * f[2]) / (2 * h)  # at u[1:]
    right4 = -(5 * g[0] - 8 * g[1] + 3 * g[2]) / (2 * h)  # at u[:-1]
    tol = 1e-6 * (1.0 + np.abs(left4).max())
    np.testing.assert_allclose(left4[:-1], right4[1:], rtol=0, atol=tol)
    np.testing.assert_allclose([left4[-1], right4[0]], 0.0, atol=tol)  # P'''' = 0 at the ends
    np.testing.assert_allclose(spline(u)[0], points, atol=1e-9)
    np.testing.assert_allclose(spline(u[[0, -1]])[2], 0.0, atol=1e-9)  # zero end curvature


def test_waypoint_reference_is_smooth_in_time():
    traj = WaypointTrajectory(ZIGZAG, 0.8, 0.3, cg_offset=0.3)
    t = np.linspace(0.0, traj.duration, 200001)
    _, _, d2q = traj.evaluate(t)
    # a continuous d2q changes by about jerk * dt (~1e-5 here) per sample; a jump would show
    assert np.abs(np.diff(d2q, axis=0)).max() < 1e-3


def test_waypoint_limits_hold_between_the_design_samples(monkeypatch):
    # Designed to exactly 100 % of the limits on its sample, the true peaks (between samples)
    # exceed them slightly: the midpoint re-check must stretch the timing further.
    monkeypatch.setattr(waypoints, "SAFETY", 1.0)
    traj = WaypointTrajectory(ZIGZAG, 0.8, 0.3)
    _, dp, d2p = traj.axle_motion(np.linspace(0.0, traj.duration, 100001))
    assert np.linalg.norm(dp, axis=1).max() <= 0.8 * (1 + 1e-9)
    assert np.linalg.norm(d2p, axis=1).max() <= 0.3 * (1 + 1e-9)


def test_waypoint_heading_is_continuous_and_consistent():
    loop = [[0, 0], [2, 0], [2, 2], [0, 2], [0, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]]
    traj = WaypointTrajectory(loop, 0.5, 0.5)
    t = np.linspace(0.0, traj.duration, 20001)
    theta = traj.evaluate(t)[0][:, 2]
    assert np.abs(np.diff(theta)).max() < 0.05
    assert theta[-1] > 2 * math.pi  # winds more than a full turn, no wrap to (-pi, pi]
    for i in (0, 12345, 20000):
        assert traj.evaluate(t[i])[0][2] == pytest.approx(theta[i], abs=1e-12)


def test_waypoints_construct_fast():
    points = smooth_waypoints(50).tolist()
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        WaypointTrajectory(points, 0.5, 0.5, cg_offset=0.3)
        best = min(best, time.perf_counter() - start)
    assert best < 0.05


def test_waypoint_reversal_is_refused():
    with pytest.raises(ConfigError, match=r"^trajectory\.points: .*reverses near point 1"):
        WaypointTrajectory([[0, 0], [1, 0], [0, 0]], 0.5, 0.5)


# ---- sampled --------------------------------------------------------------------------------
def test_sampled_reproduces_knots_and_holds_last_point():
    traj = sampled_example()
    q, dq, d2q = traj.points
    out = traj.evaluate(traj.times)
    for a, b in zip(out, (q, dq, d2q), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    later = traj.evaluate(traj.times[-1] + np.array([1e-6, 1.0, 100.0]))
    for a, b in zip(later, (q, dq, d2q), strict=True):
        np.testing.assert_array_equal(a, np.tile(b[-1], (3, 1)))
    assert traj.duration == pytest.approx(traj.times[-1] - traj.times[0])


def test_sampled_reproduces_a_quintic_polynomial_between_knots():
    rng = np.random.default_rng(7)
    coeffs = rng.normal(size=(6, 3))  # q(t) = sum_k coeffs[k] t^k per axis
    poly = [np.polynomial.Polynomial(coeffs[:, j]) for j in range(3)]

    def exact(t, order):
        return np.stack([p.deriv(order)(t) if order else p(t) for p in poly], 1)

    times = np.array([-0.3, 0.1, 0.25, 0.9, 1.4])
    traj = SampledTrajectory(times, *(exact(times, k) for k in range(3)))
    t = rng.uniform(times[0], times[-1], 500)
    for k, value in enumerate(traj.evaluate(t)):
        np.testing.assert_allclose(value, exact(t, k), rtol=1e-10, atol=1e-10)


def test_sampled_before_first_point():
    traj = sampled_example()
    t0 = traj.times[0]
    first = traj.evaluate(t0 - 0.5e-9)
    for a, b in zip(first, traj.points, strict=True):
        np.testing.assert_array_equal(a, b[0])
    with pytest.raises(ValueError, match=r"^reference: t=.* before the first point"):
        traj.evaluate(np.array([t0 + 1.0, t0 - 1e-3]))


def test_sampled_single_point_is_held():
    traj = SampledTrajectory([2.0], [[1, 2, 3]], [[0.1, 0, 0]], [[0, 0, 0]])
    q, dq, _ = traj.evaluate(np.array([2.0, 7.0]))
    np.testing.assert_array_equal(q, [[1, 2, 3]] * 2)
    np.testing.assert_array_equal(dq, [[0.1, 0, 0]] * 2)


def test_sampled_sample_agrees_with_evaluate_at_the_first_point_tolerance():
    # the controller's scalar path: a one-point reference taken just before its point is
    # that point, as evaluate() says (it once indexed a segment the point does not have)
    single = SampledTrajectory([1e-9], [[1, 2, 3]], [[0.1, 0, 0]], [[0, 0, 0]])
    several = sampled_example()
    for traj in (single, several):
        t0 = traj.times[0]
        for t in (t0 - 0.5e-9, t0, 0.5 * (t0 + traj.times[-1]), traj.times[-1] + 1.0, 0.0):
            if t < t0 - 1e-9:
                continue
            scalar = traj.sample(float(t))
            vector = traj.evaluate(np.array([t]))
            for a, b in zip(scalar, vector, strict=True):
                np.testing.assert_allclose(a, b[0], rtol=0, atol=1e-12)


GOOD = np.zeros((3, 3))


@pytest.mark.parametrize(
    "args, field",
    [
        (([0.0, 1.0, 1.0], GOOD, GOOD, GOOD), "reference.times"),
        (([0.0, 2.0, 1.0], GOOD, GOOD, GOOD), "reference.times"),
        (([0.0, math.nan, 1.0], GOOD, GOOD, GOOD), "reference.times"),
        (([], np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3))), "reference.times"),
        (([[0.0, 1.0, 2.0]], GOOD, GOOD, GOOD), "reference.times"),
        (([0.0, 1.0, 2.0], np.zeros((3, 2)), GOOD, GOOD), "reference.positions"),
        (([0.0, 1.0, 2.0], GOOD, [[0, 0, 0]] * 2, GOOD), "reference.velocities"),
        (([0.0, 1.0, 2.0], GOOD, GOOD, np.full((3, 3), np.inf)), "reference.accelerations"),
        (([0.0, 1.0, 2.0], [["a", 0, 0]] * 3, GOOD, GOOD), "reference.positions"),
    ],
)
def test_sampled_bad_input(args, field):
    with pytest.raises(ConfigError, match=rf"^{field}: "):
        SampledTrajectory(*args)


# ---- make_trajectory --------------------------------------------------------------------------
SPECS = {
    "sinusoid": ({"c": 0.01}, Sinusoid(0.01)),
    "quadratic": ({"c1": 0.005, "c2": 0.008, "c3": 0.001}, Quadratic(0.005, 0.008, 0.001)),
    "linear": ({"c1": 0.1, "c2": 0.2, "c3": 0.3}, Linear(0.1, 0.2, 0.3)),
    "line": ({"speed": 0.5, "heading": 1.0}, StraightLine(0.5, 1.0, cg_offset=0.3)),
    "circle": ({"radius": 2.0, "speed": 0.5}, Circle(2.0, 0.5, cg_offset=0.3)),
    "figure_eight": ({"size": 2.0, "peak_speed": 0.5}, FigureEight(2.0, 0.5, cg_offset=0.3)),
    "excitation": (
        {"size": 1.5, "peak_speed": 0.6, "modulation": 0.5},
        Excitation(1.5, 0.6, 0.5, cg_offset=0.3),
    ),
    "waypoints": (
        {"points": L_PATH, "max_speed": 0.5, "max_acceleration": 0.5},
        WaypointTrajectory(L_PATH, 0.5, 0.5, cg_offset=0.3),
    ),
    "hold": ({"pose": [1, 2, 3]}, Hold([1, 2, 3])),
}


def test_every_type_is_buildable_and_matches_its_class():
    assert set(SPECS) == set(TRAJECTORY_TYPES)
    t = np.linspace(0.0, 10.0, 51)
    for kind, (keys, expected) in SPECS.items():
        traj = make_trajectory({"type": kind, **keys}, cg_offset=0.3)
        assert type(traj) is type(expected)
        for a, b in zip(traj.evaluate(t), expected.evaluate(t), strict=True):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"type": "foo"}, r"trajectory\.type: unknown 'foo' \(expected one of: sinusoid, "),
        ({"c": 1.0}, r"trajectory\.type: missing"),
        ({"type": "circle", "radius": 2.0}, r"trajectory\.speed: missing"),
        (
            {"type": "circle", "radius": -1.0, "speed": 1.0},
            r"trajectory\.radius: must be > 0, got -1\.0",
        ),
        (
            {"type": "circle", "radius": 2.0, "speed": 1.0, "bogus": 1},
            r"trajectory\.bogus: unknown",
        ),
        ({"type": "circle", "radius": "2", "speed": 1.0}, r"trajectory\.radius: expected a number"),
        (
            {"type": "circle", "radius": True, "speed": 1.0},
            r"trajectory\.radius: expected a number",
        ),
        ({"type": "circle", "radius": 2.0, "speed": 0.0}, r"trajectory\.speed: must be > 0"),
        ({"type": "circle", "radius": 2.0, "speed": 1.0, "center": [0]}, r"trajectory\.center: "),
        ({"type": "sinusoid", "c": math.nan}, r"trajectory\.c: must be finite"),
        (
            {"type": "quadratic", "c1": 1, "c2": math.inf, "c3": 0},
            r"trajectory\.c2: must be finite",
        ),
        ({"type": "linear", "c1": 1, "c2": 2, "c3": None}, r"trajectory\.c3: expected a number"),
        ({"type": "line", "speed": -0.5}, r"trajectory\.speed: must be > 0"),
        (
            {"type": "line", "speed": 0.5, "heading": math.inf},
            r"trajectory\.heading: must be finite",
        ),
        ({"type": "line", "speed": 0.5, "start": [0, "x"]}, r"trajectory\.start\[1\]: expected a"),
        (
            {"type": "figure_eight", "size": 0.0, "peak_speed": 1.0},
            r"trajectory\.size: must be > 0",
        ),
        ({"type": "figure_eight", "size": 1.0, "peak_speed": -1}, r"trajectory\.peak_speed: must"),
        ({"type": "hold", "pose": [0, 0]}, r"trajectory\.pose: expected 3 numbers"),
    ],
)
def test_make_trajectory_bad_spec(spec, message):
    with pytest.raises(ConfigError, match="^" + message):
        make_trajectory(spec, cg_offset=0.3)


def waypoint_spec(**changes):
    spec = {"type": "waypoints", "points": L_PATH, "max_speed": 0.5, "max_acceleration": 0.5}
    return {**spec, **changes}


@pytest.mark.parametrize(
    "spec, message",
    [
        (waypoint_spec(points=[[0, 0]]), r"trajectory\.points: need at least 2 points"),
        (waypoint_spec(points="abc"), r"trajectory\.points: expected a list"),
        (waypoint_spec(points=[[0, 0], [1, 1], [1, 1]]), r"trajectory\.points\[2\]: same as"),
        (waypoint_spec(points=[[0, 0], [1, 1, 1]]), r"trajectory\.points\[1\]: expected 2"),
        (waypoint_spec(points=[[0, 0], [1, math.nan]]), r"trajectory\.points\[1\]\[1\]: must be"),
        (waypoint_spec(max_speed=0.0), r"trajectory\.max_speed: must be > 0"),
        (waypoint_spec(max_acceleration=-1.0), r"trajectory\.max_acceleration: must be > 0"),
        (waypoint_spec(max_acceleration="fast"), r"trajectory\.max_acceleration: expected a"),
    ],
)
def test_make_trajectory_bad_waypoints(spec, message):
    with pytest.raises(ConfigError, match="^" + message):
        make_trajectory(spec, cg_offset=0.0)


def test_make_trajectory_bad_spec_and_offset():
    with pytest.raises(ConfigError, match=r"^trajectory: expected a mapping"):
        make_trajectory([("type", "circle")], cg_offset=0.0)
    with pytest.raises(ConfigError, match=r"^cg_offset: must be finite"):
        make_trajectory({"type": "sinusoid", "c": 0.01}, cg_offset=math.nan)
    with pytest.raises(ConfigError, match=r"^trajectory\.cg_offset: expected a number"):
        Circle(1.0, 1.0, cg_offset="0.3")


def test_the_excitation_swings_the_figure_eights_speed():
    """u(t) is the integral of its rate, the rate of its acceleration (central differences),
    and the axle's speed is the figure-eight's scaled by 1 - eps cos(nu t) at each instant."""
    eps, period = 0.6, 7.3
    traj, plain = Excitation(1.5, 0.6, eps, period), FigureEight(1.5, 0.6)
    t = np.linspace(0.0, 40.0, 40001)
    u, du, ddu = traj.timing(t)
    h = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(u, h)[1:-1], du[1:-1], atol=1e-6)
    np.testing.assert_allclose(np.gradient(du, h)[1:-1], ddu[1:-1], atol=1e-6)
    swing = 1.0 - eps * np.cos(2 * math.pi * t / period)
    speed = np.hypot(*traj.axle_motion(t)[1].T)
    _, d1, _, _ = plain.path(u)
    np.testing.assert_allclose(speed, plain.rate * swing * np.hypot(*d1.T), rtol=1e-12)
    assert traj.duration is None
