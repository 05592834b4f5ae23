"""The reference for a navigation plan, joined to the reference being tracked.

``PlanReference`` (pure, no rclpy) keeps the current reference and turns each plan (poses
[x, y, yaw] of the AXLE MIDPOINT, see plan_geometry) into a ``PlannedTrajectory``:

* geometry: near-duplicates dropped, direction from the orientations (plan_direction),
  legs split at cusps, each leg simplified and filleted within ``corridor``, in-place turns
  at corners sharper than ``pivot_angle``, between legs whose headings do not meet and for
  the goal yaw (beyond ``goal_yaw_tolerance``);
* timing: each drive under the Limits (plan_timing), then checked against the wheel
  torque the reference demands through the model's inverse dynamics: where it exceeds
  ``torque_fraction`` of max_wheel_torque (the rest is left for feedback), every
  acceleration limit is scaled down and the plan re-timed;
* joining (plan_join): the new motion starts at the point of the new path nearest the
  current reference, at the current reference speed, blended in over the longest of
  ``blend_time``, 1/2, 1/4 of it that keeps the speed limit and twice the acceleration
  limits; when that cannot be smooth (reverse start, heading off by more than
  ``blend_max_heading``, speed near zero) the current reference first brakes to rest on its
  own path. A first drive from rest within ``blend_max_heading`` of the heading curves onto
  the plan inside the corridor (no in-place turn). A robot farther than ``rejoin_distance``
  from the reference is joined from its own state (``rejoin``: the same plan again); a plan
  farther than ``max_join_distance`` from the join point is refused.
* a plan equal to the current one (``same_tolerance``), or one the rest of the current
  reference already drives within the corridor bound (same goal, same driving directions:
  a re-plan of the same route), changes nothing.

Times: a PlannedTrajectory's t = 0 is the switch; ``PlanReference.origin`` is that instant
on the caller's clock (s), so the reference at clock time c is trajectory.evaluate(c - origin).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, fields, replace
from types import SimpleNamespace

import numpy as np

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import positive
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.reference.base import Trajectory
from wmr_controller.reference.plan_direction import (
    orientations_informative,
    segment_directions,
    split_legs,
)
from wmr_controller.reference.plan_geometry import (
    FILLET_SHARE,
    SIMPLIFY_SHARE,
    CurvePath,
    PlanRefusedError,
    drop_near_duplicates,
    merge_short_legs,
    plan_poses,
    polyline_distance,
    simplify,
    within_distance,
    wrap,
)
from wmr_controller.reference.plan_join import BlendedLaw, blend, same_plan
from wmr_controller.reference.plan_timing import (
    Limits,
    TimeLaw,
    path_time_law,
    turn_time_law,
    window_extreme,
)

MIN_LEG = 5.0  # corridors: shorter legs between simplified vertices are merged if they can be
REST_SPEED = 1e-6  # m/s, rad/s: below this the reference is at rest
CUSP_CHOICES = ("stop", "refuse")


@dataclass(frozen=True)
class PlanSettings:
    """How plans become references; SI units, angles in rad (docs/navigation.md)."""

    limits: Limits = field(default_factory=Limits)
    corridor: float = 0.04  # m: the driven path stays this close to the plan's polyline
    min_spacing: float = 1e-3  # m: poses closer than this to the previous one are dropped
    pivot_angle: float = 2.0  # rad: sharper corners are in-place turns, not fillets
    goal_yaw_tolerance: float = 0.05  # rad: goal yaw farther than this: turn in place
    cusps: str = "stop"  # "stop": stop and reverse at a cusp; "refuse": refuse such plans
    same_tolerance: float = 1e-3  # m and rad: a plan this close to the current one is kept
    max_join_distance: float = 1.0  # m: a plan farther from the join point is refused
    rejoin_distance: float = 0.25  # m: robot this far from the reference: join from robot
    blend_time: float = 2.0  # s
    blend_min_speed: float = 0.05  # m/s: slower than this during a blend: brake instead
    blend_max_heading: float = 0.5  # rad: larger heading change at a join: brake, turn
    torque_fraction: float = 0.5  # of max_wheel_torque the reference may demand
    max_defer: float = 5.0  # s: a plan that cannot be blended in yet is retried this long
    max_poses: int = 1_000_000

    def __post_init__(self):
        if not isinstance(self.limits, Limits):
            raise ConfigError("plan.limits: expected a Limits")
        if self.cusps not in CUSP_CHOICES:
            raise ConfigError(f"plan.cusps: expected one of {CUSP_CHOICES}, got {self.cusps!r}")
        for f in fields(self):
            if f.type == "float":  # every number of the settings is > 0
                positive(getattr(self, f.name), f"plan.{f.name}")
        if not 0.0 < self.pivot_angle <= math.pi:
            raise ConfigError(f"plan.pivot_angle: must be in (0, pi], got {self.pivot_angle!r}")
        if self.torque_fraction > 1.0:
            raise ConfigError(f"plan.torque_fraction: must be <= 1, got {self.torque_fraction!r}")
        if not isinstance(self.max_poses, int) or self.max_poses < 1:
            raise ConfigError(f"plan.max_poses: must be an integer >= 1, got {self.max_poses!r}")


# ---- motion segments -----------------------------------------------------------------------
def _motion(p, dp, d2p, d3p, heading, omega, alpha, speed, dspeed):
    return SimpleNamespace(
        p=p,
        dp=dp,
        d2p=d2p,
        d3p=d3p,
        heading=heading,
        omega=omega,
        alpha=alpha,
        speed=speed,
        dspeed=dspeed,
    )


class DriveSegment:
    """Along ``path`` from arc length s_offset by ``law`` (from t0), forwards or reversed.

    heading = path tangent angle + heading_offset (pi, +- 2 pi k, in reverse)."""

    kind = "drive"

    def __init__(self, t0, path: CurvePath, s_offset, law: TimeLaw, reverse, heading_offset):
        self.t0, self.path, self.s_offset, self.law = float(t0), path, float(s_offset), law
        self.reverse, self.heading_offset = bool(reverse), float(heading_offset)
        self.t1 = self.t0 + law.duration

    def shifted(self, dt):
        """The same motion dt later."""
        out = copy.copy(self)
        out.t0, out.t1 = self.t0 + dt, self.t1 + dt
        return out

    def motion(self, t, positions=True):
        s, v, a, j = self.law(np.asarray(t) - self.t0)
        p, th, k, kr = self.path.evaluate(self.s_offset + s, positions=positions)
        if p is None:
            p = np.zeros((len(th), 2))
        T = np.stack([np.cos(th), np.sin(th)], 1)
        N = np.stack([-T[:, 1], T[:, 0]], 1)
        c = lambda x: x[:, None]  # noqa: E731
        d3 = c(kr * v**3 + 3 * k * v * a) * N + c(j - k * k * v**3) * T
        sign = -1.0 if self.reverse else 1.0
        return _motion(
            p,
            c(v) * T,
            c(k * v * v) * N + c(a) * T,
            d3,
            th + self.heading_offset,
            k * v,
            kr * v * v + k * a,
            sign * v,
            sign * a,
        )

    def curved_sample_times(self, per_knot=2):
        """The law's sample times in cells within 2 tau v_max of a curve (None: a law
        without a grid, a blend of two: all of its times)."""
        law = self.law
        if not isinstance(law, TimeLaw):
            return None
        _, _, k, _ = self.path.evaluate(self.s_offset + law._S, positions=False)
        reach = 2.0 * law.tau * float(law._V.max()) + 1e-9
        curved = window_extreme(law._S, (k != 0.0).astype(float), reach, maximum=True) > 0.0
        cells = curved[:-1] | curved[1:]
        if not cells.any():
            return np.array([0.0, law.duration])
        return law.sample_times(per_knot, cells)

    def end_pose(self):
        s_end = self.s_offset + float(self.law(np.array([self.law.duration]))[0][0])
        p, th, _, _ = self.path.evaluate(np.array([s_end]))
        return p[0], float(th[0] + self.heading_offset)


class TurnSegment:
    """In place at ``point``: heading from theta0 by ``angle`` (signed) by ``law``."""

    kind = "turn"

    def __init__(self, t0, point, theta0, angle, law: TimeLaw):
        self.t0, self.point, self.theta0, self.angle = float(t0), np.asarray(point), theta0, angle
        self.law, self.t1 = law, float(t0) + law.duration

    def shifted(self, dt):
        """The same motion dt later."""
        out = copy.copy(self)
        out.t0, out.t1 = self.t0 + dt, self.t1 + dt
        return out

    def motion(self, t, positions=True):
        s, v, a, _ = self.law(np.asarray(t) - self.t0)
        sign = 1.0 if self.angle >= 0.0 else -1.0
        n = len(s)
        zero = np.zeros((n, 2))
        return _motion(
            zero + self.point,
            zero,
            zero.copy(),
            zero.copy(),
            self.theta0 + sign * s,
            sign * v,
            sign * a,
            np.zeros(n),
            np.zeros(n),
        )

    def end_pose(self):
        return self.point, self.theta0 + self.angle


class PlannedTrajectory(Trajectory):
    """Segments in time from 0 (the switch) to ``duration``, at rest at the end pose after
    it; optionally a blend from an old motion over [0, blend_time] (plan_join)."""

    def __init__(
        self, segments, cg_offset, start_pose, old_axle=None, blend_time=0.0, blend_t0=0.0
    ):
        self.segments = list(segments)
        self.cg_offset = float(cg_offset)
        self.start_pose = (np.asarray(start_pose[0], dtype=float), float(start_pose[1]))
        self.old_axle, self.blend_time = old_axle, float(blend_time)
        self.blend_t0 = float(blend_t0)  # the blend runs over [blend_t0, blend_t0 + blend_time]
        self.duration = self.segments[-1].t1 if self.segments else 0.0
        self._t1 = np.array([s.t1 for s in self.segments])
        self.end_pose = self.segments[-1].end_pose() if self.segments else self.start_pose

    def segment_index(self, t):
        return np.clip(np.searchsorted(self._t1, t, side="right"), 0, len(self.segments) - 1)

    def motion(self, t, positions=True):
        """Axle point p and its first three derivatives (n, 2), heading, yaw rate and
        acceleration, signed speed and its rate, at trajectory times t (n,); positions=False
        (no blend): p is not computed (zeros), the rest is."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, None)
        n = len(t)
        if not self.segments:
            zero = np.zeros((n, 2))
            p, th = self.start_pose
            z = np.zeros(n)
            return _motion(zero + p, zero, zero, zero, z + th, z, z, z, z)
        t = np.minimum(t, self.duration)
        k = self.segment_index(t)
        out = None
        positions = positions or self.old_axle is not None
        for j in np.unique(k):
            sel = k == j
            m = self.segments[j].motion(t[sel], positions)
            if out is None:
                out = {key: np.empty((n,) + val.shape[1:]) for key, val in vars(m).items()}
            for key, val in vars(m).items():
                out[key][sel] = val
        out = SimpleNamespace(**out)
        if self.old_axle is not None:
            inside = (t >= self.blend_t0) & (t < self.blend_t0 + self.blend_time)
            if np.any(inside):
                self._blend(out, t, inside)
        return out

    def _blend(self, out, t, inside):
        ti = t[inside]
        old = self.old_axle(ti)
        new = (out.p[inside], out.dp[inside], out.d2p[inside], out.d3p[inside])
        x = (ti - self.blend_t0) / self.blend_time
        p, dp, d2p, d3p = blend(old, new, x, self.blend_time)
        cross = lambda a, b: a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]  # noqa: E731
        sq = (dp * dp).sum(1)
        if np.any(sq <= 0.0):  # at rest inside a blend (not built so): the new motion
            keep = sq > 0.0
            inside = inside.copy()
            inside[np.flatnonzero(inside)[~keep]] = False
            ti, p, dp, d2p, d3p, sq = ti[keep], p[keep], dp[keep], d2p[keep], d3p[keep], sq[keep]
        speed = np.sqrt(sq)
        reverse = out.speed[inside] < 0.0
        th = np.arctan2(dp[:, 1], dp[:, 0]) + np.where(reverse, np.pi, 0.0)
        th = th + 2 * np.pi * np.round((out.heading[inside] - th) / (2 * np.pi))
        w = cross(dp, d2p) / sq
        alpha = cross(dp, d3p) / sq - 2.0 * cross(dp, d2p) * (dp * d2p).sum(1) / sq**2
        sign = np.where(reverse, -1.0, 1.0)
        out.p[inside], out.dp[inside], out.d2p[inside], out.d3p[inside] = p, dp, d2p, d3p
        out.heading[inside], out.omega[inside], out.alpha[inside] = th, w, alpha
        out.speed[inside] = sign * speed
        out.dspeed[inside] = sign * (dp * d2p).sum(1) / speed

    def path_samples(self, step):
        """(times, axle points) every ``step`` s over [0, duration], computed once."""
        cached = getattr(self, "_path_samples", None)
        if cached is None or cached[0] != step:
            t = np.concatenate([np.arange(0.0, self.duration, step), [self.duration]])
            cached = self._path_samples = (step, t, self.motion(t).p)
        return cached[1], cached[2]

    def axle(self, t):
        """(p, dp, d2p, d3p) of the axle point at times t: the old motion of a blend."""
        m = self.motion(t)
        return m.p, m.dp, m.d2p, m.d3p

    def _evaluate(self, t):
        return cg_reference(self.motion(t), self.cg_offset)

    def sample_times(self, curved_only=False, per_knot=2):
        """Times dense enough to check limits on (each segment's and the blend's);
        curved_only: of drives, only where the path curves (and what the smoothing averages
        from around there): straight on, only speed and tangential acceleration act."""
        parts = [
            (seg.curved_sample_times(per_knot) if curved_only and seg.kind == "drive" else None)
            for seg in self.segments
        ]
        parts = [
            (seg.law.sample_times(per_knot) if part is None else part) + seg.t0
            for seg, part in zip(self.segments, parts, strict=True)
        ]
        if self.old_axle is not None:
            parts.append(np.linspace(0.0, self.blend_time, 201) + self.blend_t0)
        return np.unique(np.clip(np.concatenate(parts or [np.zeros(1)]), 0.0, self.duration))


def cg_reference(m, d):
    """(q, dq, d2q) of the CG, d ahead of the axle point, from an axle motion."""
    h = np.stack([np.cos(m.heading), np.sin(m.heading)], 1)
    n = np.stack([-h[:, 1], h[:, 0]], 1)
    w, a = m.omega[:, None], m.alpha[:, None]
    xy = m.p + d * h
    dxy = m.dp + d * w * n
    d2xy = m.d2p + d * a * n - d * w * w * h
    return (
        np.column_stack([xy, m.heading]),
        np.column_stack([dxy, m.omega]),
        np.column_stack([d2xy, m.alpha]),
    )


def axle_from_cg(q, dq, d2q, d):
    """Axle p, dp, d2p (each (2,)) and heading, yaw rate, signed speed of a CG reference."""
    th, w, a = q[2], dq[2], d2q[2]
    h, n = np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])
    p = q[:2] - d * h
    dp = dq[:2] - d * w * n
    d2p = d2q[:2] - d * a * n + d * w * w * h
    return p, dp, d2p, float(th), float(w), float(h @ dp)


class Taylor:
    """An axle motion extrapolated from its value and two derivatives at t = 0."""

    def __init__(self, p, dp, d2p):
        self.p, self.dp, self.d2p = (np.asarray(x, dtype=float) for x in (p, dp, d2p))

    def __call__(self, t):
        t = np.asarray(t, dtype=float)[:, None]
        zero = np.zeros_like(t) + np.zeros(2)
        return (
            self.p + self.dp * t + 0.5 * self.d2p * t * t,
            self.dp + self.d2p * t,
            zero + self.d2p,
            zero,
        )


def straight_torque_bound(model: DiffDriveModel, limits: Limits) -> float:
    """Largest |wheel torque| of any motion along a line within the limits: the inverse
    dynamics with omega = alpha = 0 is linear in (v, dv), so its largest value on the box
    |v| <= max_speed, |dv| <= max_acceleration is at a corner."""
    v = np.array([1.0, 1.0, -1.0, -1.0]) * limits.max_speed
    a = np.array([1.0, -1.0, 1.0, -1.0]) * limits.max_acceleration
    tl, tr = model.inverse_reduced_dynamics(v, np.zeros(4), a, np.zeros(4))
    return float(max(np.abs(tl).max(), np.abs(tr).max()))


def wheel_torque_peak(
    trajectory: PlannedTrajectory, model: DiffDriveModel, t=None, curved_only=False
) -> float:
    """Largest |wheel torque| the reference demands (inverse dynamics, model's friction);
    curved_only: sampled only where drives curve (see straight_torque_bound). Sampled three
    times per cell of each time law (the torque is smooth within one: < 1 cm of path)."""
    t = trajectory.sample_times(curved_only, per_knot=1) if t is None else t
    m = trajectory.motion(t, positions=False)
    tl, tr = model.inverse_reduced_dynamics(m.speed, m.omega, m.dspeed, m.alpha)
    return float(max(np.abs(tl).max(), np.abs(tr).max()))


# ---- the core ------------------------------------------------------------------------------
@dataclass
class PlanOutcome:
    """What a plan did: status 'accepted', 'unchanged' or 'refused' (reason says why)."""

    status: str
    reason: str = ""
    trajectory: Trajectory | None = None
    origin: float = 0.0
    info: dict = field(default_factory=dict)


@dataclass
class _Join:
    """Where the new motion starts: time (trajectory time of the new one is 0 = now),
    axle point, heading, signed speed; how to blend (old axle motion) or a prefix."""

    point: np.ndarray
    heading: float
    speed: float
    old_axle: object = None
    prefix: list = field(default_factory=list)  # segments before the plan (shifted)
    t0: float = 0.0  # where the plan's own segments start
    blend_t0: float = 0.0  # where the blend from old_axle starts
    from_robot: bool = False  # joined from the robot's state, not from the reference
    under_way: bool = False  # inside a drive of the reference (moving, however slowly)


class PlanReference:
    """The reference under a navigation stack: current trajectory + origin, and plans in."""

    def __init__(self, model: DiffDriveModel, settings: PlanSettings | None = None):
        self.model = model
        self.settings = settings or PlanSettings()
        self.trajectory: Trajectory | None = None
        self.origin = 0.0
        self._plan_xy = self._plan_yaw = None
        self._plan_informative = False
        self._pending = None
        self._may_defer = False
        self.stopped = False  # the reference is a stop (``stop``) and no plan came since

    def set_reference(self, trajectory: Trajectory, origin: float) -> None:
        """A reference that is not a plan (an analytic one, a hold)."""
        self.trajectory, self.origin = trajectory, float(origin)
        self._plan_xy = self._plan_yaw = None
        self._pending = None
        self.stopped = False

    # -- public -----------------------------------------------------------------------------
    def plan(self, poses, now: float, robot=None) -> PlanOutcome:
        """Take a plan (n, 3) [x, y, yaw] of the axle point at clock time now (s); robot:
        the robot's state (x, y, theta of the CG, v, omega), or None to trust the
        reference. A refused plan leaves the reference as it was (see ``stop``)."""
        s = self.settings
        try:
            poses = plan_poses(poses)
            if len(poses) > s.max_poses:
                raise PlanRefusedError(f"poses: {len(poses)} poses, more than {s.max_poses}")
            keep = drop_near_duplicates(poses, s.min_spacing)
            xy, yaw = poses[keep, :2], poses[keep, 2]
            near = self._robot_near_reference(now, robot)
            if near and same_plan(xy, yaw, self._plan_xy, self._plan_yaw, s.same_tolerance):
                return PlanOutcome(
                    "unchanged", "same as the current plan", self.trajectory, self.origin
                )
            if near and self._same_route_from_here(xy, yaw):
                return PlanOutcome(
                    "unchanged",
                    "the current plan's remaining poses from the robot's position",
                    self.trajectory,
                    self.origin,
                )
            informative = bool(orientations_informative(poses[:, 2]))
            if near and self._follows_already(xy, yaw, informative, now):
                return PlanOutcome(
                    "unchanged",
                    "the current reference stays within the new plan's corridor",
                    self.trajectory,
                    self.origin,
                )
        except PlanRefusedError as exc:
            return PlanOutcome("refused", str(exc), self.trajectory, self.origin)
        # deferred plans replaced by newer ones: max_defer counts from the first of them
        since = now if self._pending is None else self._pending[3]
        self._pending = None
        return self._take(xy, yaw, informative, now, robot, since)

    def has_plan(self) -> bool:
        """Whether the reference is a plan's (not an analytic one, a hold or a stop)."""
        return self._plan_xy is not None

    def robot_distance(self, now: float, robot) -> float:
        """Distance (m) of the robot's axle point from the reference's at clock time now."""
        d, th = self.model.d, float(robot.theta)
        p = np.array([robot.x - d * math.cos(th), robot.y - d * math.sin(th)])
        if isinstance(self.trajectory, PlannedTrajectory):
            ref = self.trajectory.motion(np.array([now - self.origin])).p[0]
        else:
            q, dq, d2q = self.trajectory.evaluate(now - self.origin)
            ref = axle_from_cg(q, dq, d2q, d)[0]
        return float(np.hypot(*(p - ref)))

    def rejoin(self, now: float, robot) -> PlanOutcome | None:
        """The current plan again, joined from the robot's state (a robot farther than
        rejoin_distance from its reference, pushed or stuck): the recovery is a reference
        under the limits from where the robot is, not feedback on a large error. None when
        there is no plan or the robot is near its reference."""
        if (
            self._plan_xy is None
            or self.robot_distance(now, robot) <= self.settings.rejoin_distance
        ):
            return None
        self._pending = None
        return self._take(self._plan_xy, self._plan_yaw, self._plan_informative, now, robot, now)

    def update(self, now: float, robot=None) -> PlanOutcome | None:
        """Retry a deferred plan (call it periodically); None when there is none."""
        if self._pending is None:
            return None
        xy, yaw, informative, since = self._pending
        return self._take(xy, yaw, informative, now, robot, since)

    def retime(self, trajectory: Trajectory, now: float) -> None:
        """The same plan on another timing from clock time now (a speed limit:
        reference/retime.py); the plan stays the plan the next ones are compared with."""
        self.trajectory, self.origin = trajectory, float(now)

    def _take(self, xy, yaw, informative, now, robot, since) -> PlanOutcome:
        self._may_defer = now - since < self.settings.max_defer
        try:
            traj = self._build(xy, yaw, informative, now, robot)
        except PlanRefusedError as exc:
            self._pending = None
            return PlanOutcome("refused", str(exc), self.trajectory, self.origin)
        except _DeferError as exc:
            self._pending = (xy, yaw, informative, since)
            return PlanOutcome("deferred", str(exc), self.trajectory, self.origin)
        self._pending = None
        self.trajectory, self.origin = traj, float(now)
        self._plan_xy, self._plan_yaw, self._plan_informative = xy, yaw, informative
        self.stopped = False
        return PlanOutcome(
            "accepted", "", traj, self.origin, {"duration": traj.duration, "poses": len(xy)}
        )

    def _robot_near_reference(self, now, robot) -> bool:
        """No robot state given, or its axle point within rejoin_distance of the reference."""
        if robot is None or not isinstance(self.trajectory, PlannedTrajectory):
            return True
        d, th = self.model.d, float(robot.theta)
        p = np.array([robot.x - d * math.cos(th), robot.y - d * math.sin(th)])
        ref = self.trajectory.motion(np.array([now - self.origin])).p[0]
        return float(np.hypot(*(p - ref))) <= self.settings.rejoin_distance

    def _same_route_from_here(self, xy, yaw) -> bool:
        """The new plan is its first pose (where the robot is, as planners start) and then
        the current plan's last poses; that pose within 2 corridors of the current plan."""
        s = self.settings
        old = self._plan_xy
        if old is None or len(xy) < 2 or len(xy) > len(old) + 1:
            return False
        if not same_plan(xy[1:], yaw[1:], old, self._plan_yaw, s.same_tolerance):
            return False
        before = old[: len(old) - len(xy) + 2]
        return bool(polyline_distance(xy[:1], before)[0] <= 2.0 * s.corridor)

    def _follows_already(self, xy, yaw, informative, now) -> bool:
        """The rest of the current reference (from now) already is a drive of the new plan:
        the same goal pose, the same sequence of driving directions, and every point of its
        path within (SIMPLIFY_SHARE + FILLET_SHARE) corridor of the new plan's polyline, the
        bound a freshly smoothed plan keeps. A planner's re-plan of the same route (noise,
        a trimmed start, another discretization) then changes nothing, as the same plan."""
        s = self.settings
        traj = self.trajectory
        if self._plan_xy is None or not isinstance(traj, PlannedTrajectory) or len(xy) < 2:
            return False
        tau = now - self.origin
        if tau >= traj.duration:
            return False
        old_goal = self._plan_xy[-1], self._plan_yaw[-1]
        if np.hypot(*(xy[-1] - old_goal[0])) > s.same_tolerance:
            return False
        if abs(float(wrap(yaw[-1] - old_goal[1]))) > s.same_tolerance:
            return False
        dirs = segment_directions(xy, yaw) if informative else np.ones(len(xy) - 1)
        new_legs = [leg.reverse for leg in split_legs(dirs)]
        old_legs = []
        for seg in traj.segments:
            if seg.kind != "drive" or seg.t1 <= tau:
                continue
            if not old_legs or old_legs[-1] != seg.reverse:
                old_legs.append(seg.reverse)
        if old_legs != new_legs:
            return False
        step = 0.25 * s.corridor / max(s.limits.max_speed, 1e-9)  # <= corridor / 4 apart
        t_all, p_all = traj.path_samples(step)
        first = max(0, int(np.searchsorted(t_all, tau)) - 1)
        radius = (SIMPLIFY_SHARE + FILLET_SHARE) * s.corridor
        return bool(within_distance(p_all[first:], xy, radius).all())

    def stop(self, now: float, robot=None) -> PlanOutcome:
        """Brake to rest on the current path (a refused plan, with the node's 'stop')."""
        join = self._join_state(now, robot)
        segs, rest, overlay = self._brake(join, now, self.settings.limits)
        old, t0 = overlay if overlay else (None, 0.0)
        traj = PlannedTrajectory(
            segs, self.model.d, (join.point, join.heading), old, self._blend_time(), t0
        )
        self.trajectory, self.origin = traj, float(now)
        self._plan_xy = self._plan_yaw = None
        self._pending = None
        self.stopped = True
        return PlanOutcome("accepted", "stopping", traj, self.origin)

    # -- join state --------------------------------------------------------------------------
    def _blend_time(self):
        return self.settings.blend_time

    def _join_state(self, now, robot) -> _Join:
        d = self.model.d
        tau = now - self.origin
        ref = None
        if self.trajectory is not None:
            if isinstance(self.trajectory, PlannedTrajectory):
                m = self.trajectory.motion(np.array([tau]))
                ref = _Join(m.p[0], float(m.heading[0]), float(m.speed[0]), self._old_planned(tau))
                self._ref_motion = m
            else:
                q, dq, d2q = self.trajectory.evaluate(tau)
                p, dp, d2p, th, _, v = axle_from_cg(q, dq, d2q, d)
                ref = _Join(p, th, v, Taylor(p, dp, d2p))
                self._ref_motion = None
        if robot is not None:
            x, y, th, v, w = (float(getattr(robot, k)) for k in ("x", "y", "theta", "v", "omega"))
            p_rob = np.array([x - d * math.cos(th), y - d * math.sin(th)])
            if ref is None or float(np.hypot(*(p_rob - ref.point))) > self.settings.rejoin_distance:
                h = np.array([math.cos(th), math.sin(th)])
                n = np.array([-h[1], h[0]])
                self._ref_motion = None
                return _Join(p_rob, th, v, Taylor(p_rob, v * h, v * w * n), from_robot=True)
        if ref is None:
            raise PlanRefusedError("no reference and no robot state to join the plan from")
        return ref

    def _old_planned(self, tau):
        old = self.trajectory
        if old.old_axle is not None and tau >= old.blend_t0 + old.blend_time:  # over: drop it,
            old = PlannedTrajectory(old.segments, old.cg_offset, old.start_pose)  # no chain
        return lambda t: old.axle(np.asarray(t) + tau)

    # -- braking and deferring ---------------------------------------------------------------
    def _current_segment(self, now):
        if not isinstance(self.trajectory, PlannedTrajectory) or not self.trajectory.segments:
            return None, 0.0
        tau = now - self.origin
        traj = self.trajectory
        if tau >= traj.duration:
            return None, tau
        return traj.segments[int(traj.segment_index(np.array([tau]))[0])], tau

    def _brake(self, join: _Join, now, limits: Limits):
        """(segments from trajectory time 0 = now bringing the current reference to rest,
        the join state at rest after them, (old axle motion, start) of a blend overlay or
        None). Sets _brake_kind: 'rest', 'finish' (the current segment to its end: it stops
        there by itself) or 'brake' (to rest on the current path)."""
        seg, tau = self._current_segment(now)
        if join.from_robot:  # the reference is not where the robot is: start from the robot
            self._brake_kind = "rest"
            return [], _Join(join.point, join.heading, 0.0), None
        traj = self.trajectory
        carry = None  # the current reference's own blend, if still under way: kept
        if isinstance(traj, PlannedTrajectory) and traj.old_axle is not None:
            if tau < traj.blend_t0 + traj.blend_time:
                carry = (lambda t, f=traj.old_axle: f(np.asarray(t) + tau), traj.blend_t0 - tau)
        self._brake_kind = "finish"
        if abs(join.speed) <= REST_SPEED:
            if seg is not None and seg.kind == "turn":  # let a turn under way finish
                p, th = seg.end_pose()
                return [seg.shifted(-tau)], _Join(p, th, 0.0), None
            self._brake_kind = "rest"
            return [], _Join(join.point, join.heading, 0.0), None
        if seg is None or seg.kind != "drive" or self._ref_motion is None:
            # not our own drive (an analytic reference, the robot's state): stop where it is
            self._brake_kind = "rest"
            return [], _Join(join.point, join.heading, 0.0), None
        v0 = abs(join.speed)
        s_now = seg.s_offset + float(seg.law(np.array([tau - seg.t0]))[0][0])
        need = v0 * self._blend_time() + v0 * v0 / limits.max_acceleration
        need += v0 * limits.smoothing_time
        finish = [seg.shifted(-tau)], _Join(*seg.end_pose(), 0.0), carry
        if seg.path.length - s_now <= need:  # it stops at its own end soon: keep it
            return finish
        # The brake: no faster than now (so it lasts the blend at least), to rest `need`
        # ahead, blended in from the current motion: on the path coordinate when that is
        # the current segment's law, else (a blend under way) in the plane.
        sub = _OffsetPath(seg.path, s_now, need)
        capped = replace(limits, max_speed=min(v0, limits.max_speed))
        brake_law = path_time_law(sub, capped, 0.0, v0)
        t_check = np.linspace(0.0, self._blend_time(), 101)
        if carry is None:
            old_law = seg.law

            def old_s(t, tau=tau, seg=seg):
                s, v, a, j = old_law(np.asarray(t) + tau - seg.t0)
                return seg.s_offset + s, v, a, j

            def new_s(t):
                s, v, a, j = brake_law(t)
                return s_now + s, v, a, j

            law = BlendedLaw(old_s, new_s, self._blend_time(), brake_law)
            if law(t_check)[1].min() < 0.0:
                return finish
            brake = DriveSegment(0.0, seg.path, 0.0, law, seg.reverse, seg.heading_offset)
            overlay = None
        else:
            brake = DriveSegment(0.0, sub, 0.0, brake_law, seg.reverse, seg.heading_offset)
            overlay = (join.old_axle, 0.0)
            old_speed = np.hypot(*join.old_axle(t_check)[1].T)
            if old_speed.min() < self.settings.blend_min_speed:
                return finish
        self._brake_kind = "brake"
        p, th = brake.end_pose()
        return [brake], _Join(p, th, 0.0), overlay

    # -- building ----------------------------------------------------------------------------
    def _build(self, xy, yaw, informative, now, robot) -> PlannedTrajectory:
        s = self.settings
        join = self._join_state(now, robot)
        limits = s.limits
        allowed = s.torque_fraction * self.model.max_wheel_torque
        for _ in range(8):
            traj = self._attempt(xy, yaw, informative, join, now, limits)
            straight_ok = straight_torque_bound(self.model, limits) <= allowed
            peak = wheel_torque_peak(traj, self.model, curved_only=straight_ok)
            if peak <= allowed:
                return traj
            limits = limits.scaled(0.95 * allowed / peak)
        raise PlanRefusedError(
            f"plan: the reference would need {peak:.1f} N m at a wheel, more than "
            f"plan.torque_fraction x max_wheel_torque = {allowed:.1f} N m"
        )

    def _attempt(self, xy, yaw, informative, join, now, limits):
        seg, tau = self._current_segment(now)
        under_way = (
            not join.from_robot
            and seg is not None
            and seg.kind == "drive"
            and seg.t0 + 1e-9 < tau < seg.t1 - 1e-9
        )  # inside a drive, even while still slow, it is not at rest: blend or defer
        if abs(join.speed) > REST_SPEED or under_way:
            join.under_way = True
            try:
                traj = self._build_from(xy, yaw, informative, join, limits)
                self.last_join = "blend"
                return traj
            except _CannotBlendError as exc:
                self.last_join_problem = str(exc)
                if exc.slow and self._may_defer:
                    raise _DeferError(f"deferred: {exc}") from None
        segs, rest, overlay = self._brake(join, now, limits)
        self.last_join = self._brake_kind
        rest.prefix, rest.t0 = segs, (segs[-1].t1 if segs else 0.0)
        rest.old_axle, rest.blend_t0 = overlay if overlay else (None, 0.0)
        return self._build_from(xy, yaw, informative, rest, limits)

    def _build_from(self, xy, yaw, informative, join: _Join, L: Limits) -> PlannedTrajectory:
        s = self.settings
        moving = abs(join.speed) > REST_SPEED or join.under_way
        if len(xy) == 1:
            k, e = -1, float(np.hypot(*(xy[0] - join.point)))
        else:
            k, e = _nearest_segment(xy, join.point)
        if e > s.max_join_distance:
            raise PlanRefusedError(
                f"plan: {e:.2f} m from the robot's reference, more than plan.max_join_distance "
                f"{s.max_join_distance:g} m"
            )
        on_plan = moving and len(xy) > 1 and e <= s.corridor
        if on_plan:  # the path behind the join, then the plan ahead; enter it where nearest
            back = self._context_behind(join)
            ahead = np.arange(k + 1, len(xy))
            near = np.hypot(*(xy[ahead] - join.point).T) < 2.0 * s.corridor
            first = int(np.argmin(near)) if not near.all() else len(ahead) - 1
            ahead = ahead[first:]
            pts = np.concatenate([back, xy[ahead]])
            yaws = np.concatenate([np.full(len(back), join.heading), yaw[ahead]])
            keep = drop_near_duplicates(np.column_stack([pts, yaws]), s.min_spacing)
            pts, yaws = pts[keep], yaws[keep]
        else:  # start exactly at the join point: it becomes the plan's first vertex
            pts = np.concatenate([join.point[None, :], xy[k + 1 :]])
            yaws = np.concatenate([[join.heading], yaw[k + 1 :]])
            keep = drop_near_duplicates(np.column_stack([pts, yaws]), s.min_spacing)
            if keep[0] != 0:
                keep = np.concatenate([[0], keep])
            pts, yaws = pts[keep], yaws[keep]
            if len(pts) == 2 and np.hypot(*(pts[-1] - pts[0])) < s.min_spacing:
                pts, yaws = pts[:1], yaws[-1:]
        goal_yaw = float(yaw[-1]) if (informative or yaw[-1] != 0.0) else None
        at_rest_start = None if moving else join.heading
        motions = self._motions(
            pts, yaws if informative else np.zeros(len(pts)), informative, at_rest_start
        )
        s_join = 0.0
        if on_plan and motions:
            s_join, gap = motions[0][1].nearest(join.point)
            if gap > s.corridor:
                raise _CannotBlendError(f"new path {gap:.3f} m from the reference")
        # time them
        segs = list(join.prefix)
        t = join.t0
        heading = join.heading
        point = join.point
        first = True
        for kind, a, b in motions:
            if kind == "turn":
                delta = float(wrap(b - heading))
                if abs(delta) > 1e-9:
                    segs.append(TurnSegment(t, point, heading, delta, turn_time_law(delta, L)))
                    t = segs[-1].t1
                    heading += delta
                first = False
                continue
            path, reverse = a, b
            s0 = s_join if first else 0.0
            if path.length - s0 < 1e-6:  # joined at its very end
                raise _CannotBlendError("joined at the end of a leg")
            tangent = path.start_heading if s0 == 0.0 else float(path.evaluate([s0])[1][0])
            start = tangent + (math.pi if reverse else 0.0)
            delta = float(wrap(start - heading))
            if first and moving:
                if (join.speed < 0.0) != reverse or abs(delta) > s.blend_max_heading:
                    raise _CannotBlendError(f"direction or heading ({delta:.3f} rad)")
                law = path_time_law(path, L, s0, abs(join.speed))
            else:
                if abs(delta) > 1e-9:
                    segs.append(TurnSegment(t, point, heading, delta, turn_time_law(delta, L)))
                    t = segs[-1].t1
                law = path_time_law(path, L)
            offset = heading + delta - tangent
            segs.append(DriveSegment(t, path, s0, law, reverse, offset))
            t = segs[-1].t1
            point, heading = segs[-1].end_pose()
            first = False
        if goal_yaw is not None:
            delta = float(wrap(goal_yaw - heading))
            if abs(delta) > s.goal_yaw_tolerance:
                segs.append(TurnSegment(t, point, heading, delta, turn_time_law(delta, L)))
        old = join.old_axle if (moving or join.prefix) else None
        start = (join.point, join.heading)
        if old is None or join.prefix:
            return PlannedTrajectory(segs, self.model.d, start, old, s.blend_time, join.blend_t0)
        # a blend: the longest of blend_time, 1/2, 1/4 of it that keeps the limits (the
        # blend adds velocity where the two motions part: a shorter one adds less)
        error = None
        for share in BLEND_SHARES:
            bt = share * s.blend_time
            traj = PlannedTrajectory(segs, self.model.d, start, old, bt, join.blend_t0)
            try:
                self._check_blend(traj, old, L)
                return traj
            except _CannotBlendError as exc:
                if exc.slow:
                    raise
                error = error or exc
        raise error

    def _context_behind(self, join: _Join) -> np.ndarray:
        """Axle points of the current reference over the last JOIN_CONTEXT m it drove in its
        present direction, ending at the join point (m, 2)."""
        v = max(abs(join.speed), self.settings.blend_min_speed)
        t = np.linspace(-min(JOIN_CONTEXT / v, 10.0), 0.0, 41)
        p, dp, _, _ = join.old_axle(t)
        same = (dp @ dp[-1]) > 0.0
        start = len(same) - int(np.argmin(same[::-1])) if not same.all() else 0
        return p[start:]

    def _check_blend(self, traj, old, limits):
        """_CannotBlendError unless the blend keeps moving (a heading), within the speed
        limit, the torque allowed and twice the acceleration limits (tangential, lateral,
        yaw: a blend is short)."""
        s = self.settings
        t = np.linspace(0.0, traj.blend_time, 101)
        m = traj.motion(t)
        speeds = [np.hypot(*old(t)[1].T), np.abs(m.speed)]
        slowest = min(float(x.min()) for x in speeds)
        if slowest < s.blend_min_speed:
            raise _CannotBlendError(f"speed {slowest:.3f} m/s during the blend", slow=True)
        if np.abs(m.speed).max() > limits.max_speed * (1.0 + 1e-6):
            raise _CannotBlendError(f"{np.abs(m.speed).max():.3f} m/s during the blend")
        peak = wheel_torque_peak(traj, self.model, t)
        if peak > s.torque_fraction * self.model.max_wheel_torque:
            raise _CannotBlendError(f"{peak:.1f} N m during the blend")
        if np.abs(m.alpha).max() > 2.0 * limits.max_yaw_acceleration:
            raise _CannotBlendError("yaw acceleration during the blend")
        if np.abs(m.dspeed).max() > 2.0 * limits.max_acceleration:
            raise _CannotBlendError("tangential acceleration during the blend")
        if np.abs(m.speed * m.omega).max() > 2.0 * limits.max_lateral_acceleration:
            raise _CannotBlendError("lateral acceleration during the blend")

    def _motions(self, pts, yaws, informative, start_heading=None):
        """[('drive', CurvePath, reverse) | ('turn', None, heading)] for the polyline.

        start_heading: the heading at rest the motion starts from. A first drive whose
        direction is within ``blend_max_heading`` of it starts along it and curves onto the
        plan inside the corridor (``_curved_start``) instead of turning in place first: a
        re-plan from rest (a noisy planner's slightly different first chord) is driven, not
        an endless sequence of small in-place turns."""
        s = self.settings
        if len(pts) < 2:
            return []
        dirs = segment_directions(pts, yaws) if informative else np.ones(len(pts) - 1)
        legs = split_legs(dirs)
        if len(legs) > 1 and s.cusps == "refuse":
            c = pts[legs[1].first]
            raise PlanRefusedError(
                f"plan: a cusp (change of driving direction) at ({c[0]:.3f}, {c[1]:.3f}) and "
                "plan.cusps is 'refuse'"
            )
        out = []
        eps = SIMPLIFY_SHARE * s.corridor
        for leg in legs:
            leg_pts = pts[leg.first : leg.last + 1]
            keep, deviation = simplify(leg_pts, eps)
            if len(keep) > 2:  # no legs much shorter than the corridor's turn radius
                keep, deviation = merge_short_legs(leg_pts, keep, MIN_LEG * s.corridor, 1.5 * eps)
            verts = leg_pts[keep]
            budget = (SIMPLIFY_SHARE + FILLET_SHARE) * s.corridor - deviation
            seg = np.diff(verts, axis=0)
            heading = np.arctan2(seg[:, 1], seg[:, 0])
            turn = np.abs(wrap(np.diff(heading)))
            cuts = np.flatnonzero(turn > s.pivot_angle) + 1  # vertices where to turn in place
            bounds = np.concatenate([[0], cuts, [len(verts) - 1]])
            for a, b in zip(bounds[:-1], bounds[1:], strict=True):
                piece, room = verts[a : b + 1], budget
                if start_heading is not None and not out:
                    piece, room = _curved_start(
                        piece, start_heading, leg.reverse, budget, s.blend_max_heading
                    )
                path = CurvePath.from_polyline(piece, room)
                out.append(("drive", path, leg.reverse))
        return out


class _CannotBlendError(Exception):
    """The new motion cannot be blended in smoothly from the current one (slow: only
    because the reference is too slow now: retrying later may do)."""

    def __init__(self, message, slow=False):
        super().__init__(message)
        self.slow = slow


class _DeferError(Exception):
    """Join the plan later (PlanReference.update)."""


JOIN_CONTEXT = 1.0  # m of the plan behind the join point kept when smoothing it
BLEND_SHARES = (1.0, 0.5, 0.25)  # of blend_time, tried in turn


def _back_from(xy, k, distance):
    """The largest index i <= k with the polyline from pose i to pose k >= distance long."""
    step = np.hypot(*np.diff(xy[: k + 1], axis=0).T)
    behind = np.cumsum(step[::-1])
    far = np.flatnonzero(behind >= distance)
    return int(k - 1 - far[0]) if len(far) else 0


def _curved_start(verts, heading, reverse, budget, max_angle):
    """(vertices, fillet budget) of a first drive that leaves verts[0] along the robot's
    ``heading`` (the path's tangent: heading + pi in reverse): a vertex l along it is
    inserted, l sin|delta| <= budget / 2 from the first chord (delta its angle to the
    heading), so the fillets at it and at the next vertex (whose legs it moved by up to
    that) get budget / 2 and the whole stays within the corridor. Unchanged when delta is
    negligible or above max_angle (turn in place). The budget: one per inner vertex."""
    chord = verts[1] - verts[0]
    length = float(np.hypot(*chord))
    tangent = heading + (math.pi if reverse else 0.0)
    delta = float(wrap(math.atan2(chord[1], chord[0]) - tangent))
    if abs(delta) <= 1e-6 or abs(delta) > max_angle or length <= 0.0:
        return verts, budget
    ell = min(0.5 * length, 0.5 * budget / math.sin(abs(delta)))
    v = verts[0] + ell * np.array([math.cos(tangent), math.sin(tangent)])
    room = np.full(len(verts) - 1, budget)  # inner vertices of the new polyline
    room[:2] = 0.5 * budget
    return np.vstack([verts[:1], v[None, :], verts[1:]]), room


def _nearest_segment(xy, point):
    """(index k of the polyline segment nearest point, its distance)."""
    a0, ab = xy[:-1], np.diff(xy, axis=0)
    L2 = np.maximum((ab * ab).sum(1), 1e-300)
    t = np.clip(((point - a0) * ab).sum(1) / L2, 0.0, 1.0)
    d = np.hypot(*(a0 + t[:, None] * ab - point).T)
    k = int(np.argmin(d))
    return k, float(d[k])


class _OffsetPath:
    """A window [s_from, s_from + length] of a CurvePath, as a path from 0 (same API)."""

    def __init__(self, path, s_from, length):
        self.base, self.s_from, self.length = path, float(s_from), float(length)
        self.phi, self.s0 = path.phi, path.s0 - s_from
        self.piece_length = path.piece_length
        p, th, _, _ = path.evaluate(np.array([s_from, s_from + length]), extrapolate=False)
        self.start_point, self.start_heading = p[0], float(th[0])
        self.end_point, self.end_heading = p[1], float(th[1])

    def evaluate(self, s, extrapolate=True, positions=True):
        return self.base.evaluate(np.asarray(s) + self.s_from, extrapolate, positions)

    def curvature_second(self, s):
        return self.base.curvature_second(np.asarray(s) + self.s_from)

    def pieces_at(self, s):
        return self.base.pieces_at(np.asarray(s) + self.s_from)

    def sample_parameters(self, spacing, per_fillet=16):
        s = self.base.sample_parameters(spacing, per_fillet) - self.s_from
        s = s[(s > 0.0) & (s < self.length)]
        return np.concatenate([[0.0], s, [self.length]])


__all__ = [
    "DriveSegment",
    "Limits",
    "PlanOutcome",
    "PlanReference",
    "PlanSettings",
    "PlannedTrajectory",
    "TurnSegment",
    "cg_reference",
    "replace",
    "wheel_torque_peak",
]
