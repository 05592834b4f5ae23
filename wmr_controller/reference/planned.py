"""The reference for a navigation plan, joined to the reference being tracked.

``PlanReference`` (pure, no rclpy) keeps the current reference and turns each plan (poses
[x, y, yaw] of the AXLE MIDPOINT, see plan_geometry) into a ``PlannedTrajectory``:

* orientation (plan_direction): the driving direction of each segment from the yaws (yaw 0
  an orientation like any other; identity yaws read as none only where unambiguous,
  ``identity_yaws``), the last pose's orientation the goal yaw (``goal_yaw``);
* geometry (plan_builder.motions): near-duplicates dropped, legs split at cusps, each leg
  simplified and filleted within ``corridor``, in-place turns at corners sharper than
  ``pivot_angle``, between legs whose headings do not meet and for the goal yaw (beyond
  ``goal_yaw_tolerance``);
* timing: each drive under the Limits (plan_timing), then checked against the wheel
  torque the reference demands through the model's inverse dynamics: where it exceeds
  ``torque_fraction`` of max_wheel_torque (the rest is left for feedback), every
  acceleration limit is scaled down and the plan re-timed;
* joining: under way on a drive of ours, the reference keeps its path for a lead (the
  shortest of LEADS, in stopping distances, that works), goes straight on and meets the
  plan by a chord, its time law continuing the drive's own profile: the same in every
  derivative at the join, every limit kept, and between the path it had and the new plan
  (``_safe``); from another reference under way, a blend; else a stop first (plan_brake),
  then from rest (an in-place turn under way redirected). Every accepted plan says when it
  takes effect (``take_time``). A robot farther than ``rejoin_distance`` from the reference
  is joined from its own state (``rejoin``: the same plan again); a plan farther than
  ``max_join_distance`` from the robot (and from the reference, where the robot is on it) is
  refused; a single pose within the stopping distance is a goal reached: a stop.
* a plan equal to the current one (``same_tolerance``), or one the rest of the current
  reference already drives within the corridor bound (same goal, same driving directions:
  a re-plan of the same route), changes nothing.

Times: a PlannedTrajectory's t = 0 is the switch; ``PlanReference.origin`` is that instant
on the caller's clock (s), so the reference at clock time c is trajectory.evaluate(c - origin).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.reference.base import Trajectory
from wmr_controller.reference.plan_brake import current_segment, stop
from wmr_controller.reference.plan_builder import (
    CannotBlendError,
    Join,
    Plan,
    PlanBuilder,
)
from wmr_controller.reference.plan_direction import (
    orientations_informative,
    segment_directions,
    split_legs,
)
from wmr_controller.reference.plan_geometry import (
    FILLET_SHARE,
    SIMPLIFY_SHARE,
    PlanRefusedError,
    drop_near_duplicates,
    plan_poses,
    polyline_distance,
    within_distance,
    wrap,
)
from wmr_controller.reference.plan_join import same_plan
from wmr_controller.reference.plan_segments import (
    PlannedTrajectory,
    Shifted,
    Taylor,
    axle_from_cg,
)
from wmr_controller.reference.plan_settings import REST_SPEED, PlanSettings
from wmr_controller.reference.plan_timing import Limits
from wmr_controller.reference.plan_torque import straight_torque_bound, wheel_torque_peak

LEADS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)  # leads tried in turn, in stopping distances
SOONER = 0.05  # s: a longer lead is taken when it reaches the goal this much sooner,
LATER = 1.0  # s: and is on the plan at most this much later than the shortest lead that fits
TAKE_HORIZON = 30.0  # s of a new reference searched for the instant it is on its plan
TAKE_STEP = 0.04  # s


@dataclass
class PlanOutcome:
    """What a plan did: status 'accepted', 'unchanged', 'deferred' or 'refused' (reason
    says why); info of an accepted plan: duration (s), poses, join (how it was joined:
    'blend', 'lead', 'stop', 'finish', 'rest'), take (s from acceptance until the reference
    is within plan.corridor of the plan's polyline for good)."""

    status: str
    reason: str = ""
    trajectory: Trajectory | None = None
    origin: float = 0.0
    info: dict = field(default_factory=dict)


class _DeferError(Exception):
    """Join the plan later (PlanReference.update)."""


class PlanReference:
    """The reference under a navigation stack: current trajectory + origin, and plans in."""

    def __init__(self, model: DiffDriveModel, settings: PlanSettings | None = None):
        self.model = model
        self.settings = settings or PlanSettings()
        self.trajectory: Trajectory | None = None
        self.origin = 0.0
        self._plan: Plan | None = None  # the plan in force
        self._pending = None  # (Plan, since) of a deferred plan
        self._may_defer = False
        self.stopped = False  # the reference is a stop (``stop``) and no plan came since
        self.last_join = ""
        self.last_join_problem = ""

    def set_reference(self, trajectory: Trajectory, origin: float) -> None:
        """A reference that is not a plan (an analytic one, a hold)."""
        self.trajectory, self.origin = trajectory, float(origin)
        self._plan = None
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
            plan = self.make_plan(poses[keep, :2], poses[keep, 2])
            xy, yaw = plan.xy, plan.yaw
            near = self._robot_near_reference(now, robot)
            old = self._plan
            if near and old is not None and same_plan(xy, yaw, old.xy, old.yaw, s.same_tolerance):
                return PlanOutcome(
                    "unchanged", "same as the current plan", self.trajectory, self.origin
                )
            if near and self._same_route_from_here(plan):
                return PlanOutcome(
                    "unchanged",
                    "the current plan's remaining poses from the robot's position",
                    self.trajectory,
                    self.origin,
                )
            if near and self._follows_already(plan, now):
                return PlanOutcome(
                    "unchanged",
                    "the current reference stays within the new plan's corridor",
                    self.trajectory,
                    self.origin,
                )
        except PlanRefusedError as exc:
            return PlanOutcome("refused", str(exc), self.trajectory, self.origin)
        # deferred plans replaced by newer ones: max_defer counts from the first of them
        since = now if self._pending is None else self._pending[1]
        self._pending = None
        return self._take(plan, now, robot, since)

    def make_plan(self, xy, yaw) -> Plan:
        """The Plan of poses (duplicates dropped): directions and goal yaw by the settings
        (plan_direction: plan.identity_yaws, plan.goal_yaw)."""
        s = self.settings
        informative = orientations_informative(xy, yaw, s.identity_yaws)
        dirs = segment_directions(xy, yaw, informative)
        return Plan(xy, yaw, dirs, float(yaw[-1]) if s.goal_yaw else None)

    def plan_in_force(self) -> np.ndarray | None:
        """The poses (n, 3) of the plan the reference drives (duplicates dropped), or None."""
        if self._plan is None:
            return None
        return np.column_stack([self._plan.xy, self._plan.yaw])

    def has_plan(self) -> bool:
        """Whether the reference is a plan's (not an analytic one, a hold or a stop)."""
        return self._plan is not None

    def robot_distance(self, now: float, robot) -> float:
        """Distance (m) of the robot's axle point from the reference's at clock time now."""
        return float(np.hypot(*(self._robot_axle(robot) - self._reference_point(now))))

    def rejoin(self, now: float, robot) -> PlanOutcome | None:
        """The current plan again, joined from the robot's state (a robot farther than
        rejoin_distance from its reference, pushed or stuck): the recovery is a reference
        under the limits from where the robot is, not feedback on a large error. None when
        there is no plan or the robot is near its reference."""
        if self._plan is None or self.robot_distance(now, robot) <= self.settings.rejoin_distance:
            return None
        self._pending = None
        return self._take(self._plan, now, robot, now)

    def update(self, now: float, robot=None) -> PlanOutcome | None:
        """Retry a deferred plan (call it periodically); None when there is none."""
        if self._pending is None:
            return None
        plan, since = self._pending
        return self._take(plan, now, robot, since)

    def stop(self, now: float, robot=None) -> PlanOutcome:
        """Brake to rest on the current path at the deceleration limit from now on (a
        cancel, an empty plan, a refused plan with the node's 'stop'): plan_brake.stop."""
        join = self._join_state(now, robot)
        segs, _, kind = stop(
            self.trajectory, now - self.origin, join, self.settings.limits, self.model.d, True
        )
        traj = PlannedTrajectory(segs, self.model.d, (join.point, join.heading))
        self.trajectory, self.origin = traj, float(now)
        self._plan = None
        self._pending = None
        self.stopped = True
        self.last_join = kind
        return PlanOutcome("accepted", "stopping", traj, self.origin, {"join": kind})

    def retime(self, trajectory: Trajectory, now: float) -> None:
        """The same plan on another timing from clock time now (a speed limit:
        reference/retime.py); the plan stays the plan the next ones are compared with."""
        self.trajectory, self.origin = trajectory, float(now)

    # -- taking a plan ------------------------------------------------------------------------
    def _take(self, plan: Plan, now, robot, since) -> PlanOutcome:
        self._may_defer = now - since < self.settings.max_defer
        try:
            self._check_distance(plan, now, robot)
            traj = self._goal_reached(plan, now, robot) or self._build(plan, now, robot)
        except PlanRefusedError as exc:
            self._pending = None
            return PlanOutcome("refused", str(exc), self.trajectory, self.origin)
        except _DeferError as exc:
            self._pending = (plan, since)
            return PlanOutcome("deferred", str(exc), self.trajectory, self.origin)
        self._pending = None
        self.trajectory, self.origin = traj, float(now)
        self._plan = plan
        self.stopped = False
        info = {
            "duration": traj.duration,
            "poses": len(plan.xy),
            "join": self.last_join,
            "take": take_time(traj, plan.xy, self.settings.corridor),
        }
        return PlanOutcome("accepted", "", traj, self.origin, info)

    def _goal_reached(self, plan: Plan, now, robot) -> PlannedTrajectory | None:
        """A plan that is one pose within the stopping distance of where the robot is (or
        within the corridor: a goal reached, a cancel as a pose at the robot): a stop at the
        deceleration limit from now (plan_brake.stop, emergency), then the turn to the goal
        yaw; None for any other plan."""
        s = self.settings
        if len(plan.xy) != 1 or self.trajectory is None:
            return None
        join = self._join_state(now, robot)
        here = self._robot_axle(robot) if robot is not None else join.point
        reach = max(s.corridor, lead_scale(join.speed, s.limits))
        if float(np.hypot(*(plan.xy[0] - here))) > reach:
            return None
        segs, rest, _ = stop(self.trajectory, now - self.origin, join, s.limits, self.model.d, True)
        rest.prefix, rest.t0 = segs, (segs[-1].t1 if segs else 0.0)
        self.last_join = "stop"
        builder = PlanBuilder(self.model, s)
        at_rest = Plan(rest.point[None, :], plan.yaw, np.zeros(0), plan.goal_yaw)
        return builder.build_from(at_rest, rest, s.limits)

    def _check_distance(self, plan: Plan, now, robot) -> None:
        """PlanRefusedError when the plan is farther than max_join_distance from the robot
        (its axle point) and from the reference being tracked where the robot is on it
        (within rejoin_distance: the join is from there)."""
        limit = self.settings.max_join_distance
        near = []
        if robot is not None:
            near.append(("the robot", _distance_to(plan.xy, self._robot_axle(robot))))
        on_reference = robot is None or (
            self.trajectory is not None
            and self.robot_distance(now, robot) <= self.settings.rejoin_distance
        )
        if self.trajectory is not None and on_reference:
            near.append(("its reference", _distance_to(plan.xy, self._reference_point(now))))
        if not near or min(e for _, e in near) <= limit:
            return
        said = " and ".join(f"{e:.2f} m from {who}" for who, e in near)
        raise PlanRefusedError(f"plan: {said}, more than plan.max_join_distance {limit:g} m")

    def _build(self, plan: Plan, now, robot) -> PlannedTrajectory:
        s = self.settings
        join = self._join_state(now, robot)
        limits = s.limits
        allowed = s.torque_fraction * self.model.max_wheel_torque
        for _ in range(8):
            traj = self._attempt(plan, join, now, limits)
            straight_ok = straight_torque_bound(self.model, limits) <= allowed
            peak = wheel_torque_peak(traj, self.model, curved_only=straight_ok)
            if peak <= allowed:
                return traj
            limits = limits.scaled(0.95 * allowed / peak)
        raise PlanRefusedError(
            f"plan: the reference would need {peak:.1f} N m at a wheel, more than "
            f"plan.torque_fraction x max_wheel_torque = {allowed:.1f} N m"
        )

    def _attempt(self, plan: Plan, join: Join, now, limits: Limits):
        """Under way on a drive of ours: straight on along the heading for the shortest of
        LEADS (in stopping distances) from which the plan is reached within the limits
        (``PlanBuilder.build_on_path``); another reference under way (analytic, a blend of
        its own, the robot's state): blended in at once; if none of that can be smooth, a
        stop first (a stop or an in-place turn under way goes on, or the turn is
        redirected). At rest: from there."""
        s = self.settings
        builder = PlanBuilder(self.model, s)
        seg, tau = current_segment(self.trajectory, now - self.origin)
        under_way = (
            not join.from_robot
            and seg is not None
            and seg.kind in ("drive", "stop")
            and seg.t0 + 1e-9 < tau < seg.t1 - 1e-9
        )  # inside a drive, even while still slow, it is not at rest: join or defer
        self.last_join_problem = ""

        bound = take_bound(s)
        takes = {}  # id(trajectory): its take_time

        def attempt(kind, make, safe=False):
            """make()'s trajectory, or the CannotBlendError why not: a join or blend on the
            plan within take_bound, and (safe) between the current path and the plan."""
            try:
                traj = make()
                if kind in ("join", "blend"):
                    take = take_time(traj, plan.xy, s.corridor)
                    if take > bound:
                        raise CannotBlendError(
                            f"the {kind} would be on the plan after {take:.1f} s, more than "
                            f"{bound:.1f} s"
                        )
                    if safe:
                        self._safe(traj, plan, now, take)
                    takes[id(traj)] = take
            except CannotBlendError as exc:
                self.last_join_problem = self.last_join_problem or str(exc)
                return exc
            self.last_join = kind
            return traj

        if (abs(join.speed) > REST_SPEED or under_way) and not (seg and seg.kind == "stop"):
            join.under_way = True
            if under_way:
                join.ahead = seg.t1 - tau
            if under_way and seg.kind == "drive" and self._blend_over(tau):
                join.drive = (seg, tau - seg.t0)
                scale = lead_scale(join.speed, limits) + 4.0 * s.corridor  # room to turn
                best = first = None  # the first join that fits, or a longer lead's if sooner
                for lead in (f * scale for f in LEADS):
                    make = lambda lead=lead: builder.build_on_path(  # noqa: E731
                        plan, join, limits, lead, scale
                    )
                    out = attempt("join", make, safe=True)
                    if isinstance(out, CannotBlendError):
                        if best is None:
                            continue
                        break
                    if best is not None and (
                        out.duration > best.duration - SOONER
                        or takes[id(out)] > takes[id(first)] + LATER
                    ):
                        break
                    best, first = out, first or out
                if best is not None:
                    self.last_join = "join"
                    return best
                out = attempt("blend", lambda: builder.build_from(plan, join, limits), True)
                if not isinstance(out, CannotBlendError):
                    return out
            else:
                out = attempt("blend", lambda: builder.build_from(plan, join, limits))
                if not isinstance(out, CannotBlendError):
                    return out
                if out.slow and self._may_defer:
                    raise _DeferError(f"deferred: {out}") from None
        segs, rest, kind = stop(self.trajectory, tau, join, limits, self.model.d)
        if kind == "finish":  # an in-place turn under way: redirected from where it is
            here = Join(join.point, join.heading, 0.0)
            redirect = lambda: builder.redirect_turn(plan, here, seg, tau - seg.t0, limits)  # noqa: E731
            out = attempt("turn", redirect)
            if not isinstance(out, CannotBlendError):
                return out
        rest.prefix, rest.t0 = segs, (segs[-1].t1 if segs else 0.0)
        self.last_join = kind
        return builder.build_from(plan, rest, limits)

    def _safe(self, traj: PlannedTrajectory, plan: Plan, now, take) -> PlannedTrajectory:
        """traj, if until it is on the new plan it stays between the path the reference
        had and the new plan's polyline (where each planner found room), plan.corridor
        beyond either at most: d_old + d_new <= (their distance there) + 2 corridor at each
        point; else CannotBlendError."""
        s = self.settings
        if take <= 0.0:
            return traj
        t = np.arange(0.0, take, TAKE_STEP)
        p = traj.motion(t).p
        tau = now - self.origin
        before = self.trajectory.motion(np.arange(tau, tau + take + 5.0, 0.5 * TAKE_STEP)).p
        gap = ((p[:, None, :] - before[None, :, :]) ** 2).sum(-1)
        nearest = before[np.argmin(gap, axis=1)]
        d_old = np.sqrt(gap.min(1))
        d_new = polyline_distance(p, plan.xy)
        apart = polyline_distance(nearest, plan.xy)
        outside = d_old + d_new > apart + 2.0 * s.corridor
        if outside.any():
            raise CannotBlendError(
                f"the join would leave the room between the current path and the plan at "
                f"{t[np.argmax(outside)]:.2f} s"
            )
        return traj

    def _blend_over(self, tau) -> bool:
        """Whether the reference's own blend (if any) is over at its time tau."""
        traj = self.trajectory
        return traj.old_axle is None or tau >= traj.blend_t0 + traj.blend_time

    # -- where the robot and the reference are -------------------------------------------------
    def _robot_axle(self, robot) -> np.ndarray:
        d, th = self.model.d, float(robot.theta)
        return np.array([robot.x - d * math.cos(th), robot.y - d * math.sin(th)])

    def _reference_point(self, now) -> np.ndarray:
        tau = now - self.origin
        if isinstance(self.trajectory, PlannedTrajectory):
            return self.trajectory.motion(np.array([tau])).p[0]
        q, dq, d2q = self.trajectory.evaluate(tau)
        return axle_from_cg(q, dq, d2q, self.model.d)[0]

    def _robot_near_reference(self, now, robot) -> bool:
        """No robot state given, or its axle point within rejoin_distance of the reference."""
        if robot is None or not isinstance(self.trajectory, PlannedTrajectory):
            return True
        return self.robot_distance(now, robot) <= self.settings.rejoin_distance

    def _same_route_from_here(self, plan: Plan) -> bool:
        """The new plan is its first pose (where the robot is, as planners start) and then
        the current plan's last poses; that pose within 2 corridors of the current plan."""
        s = self.settings
        xy, yaw = plan.xy, plan.yaw
        if self._plan is None:
            return False
        old = self._plan.xy
        if len(xy) < 2 or len(xy) > len(old) + 1:
            return False
        if not same_plan(xy[1:], yaw[1:], old, self._plan.yaw, s.same_tolerance):
            return False
        before = old[: len(old) - len(xy) + 2]
        return bool(polyline_distance(xy[:1], before)[0] <= 2.0 * s.corridor)

    def _follows_already(self, plan: Plan, now) -> bool:
        """The rest of the current reference (from now) already is a drive of the new plan:
        the same goal pose, the same sequence of driving directions, and every point of its
        path within (SIMPLIFY_SHARE + FILLET_SHARE) corridor of the new plan's polyline, the
        bound a freshly smoothed plan keeps. A planner's re-plan of the same route (noise,
        a trimmed start, another discretization) then changes nothing, as the same plan."""
        s = self.settings
        traj = self.trajectory
        xy, yaw = plan.xy, plan.yaw
        if self._plan is None or not isinstance(traj, PlannedTrajectory) or len(xy) < 2:
            return False
        tau = now - self.origin
        if tau >= traj.duration:
            return False
        old_goal = self._plan.xy[-1], self._plan.yaw[-1]
        if np.hypot(*(xy[-1] - old_goal[0])) > s.same_tolerance:
            return False
        if abs(float(wrap(yaw[-1] - old_goal[1]))) > s.same_tolerance:
            return False
        new_legs = [leg.reverse for leg in split_legs(plan.dirs)]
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

    # -- join state --------------------------------------------------------------------------
    def _join_state(self, now, robot) -> Join:
        d = self.model.d
        tau = now - self.origin
        ref = None
        if self.trajectory is not None:
            if isinstance(self.trajectory, PlannedTrajectory):
                m = self.trajectory.motion(np.array([tau]))
                old = Shifted(self.trajectory, tau)
                ref = Join(m.p[0], float(m.heading[0]), float(m.speed[0]), old)
            else:
                q, dq, d2q = self.trajectory.evaluate(tau)
                p, dp, d2p, th, _, v = axle_from_cg(q, dq, d2q, d)
                ref = Join(p, th, v, Taylor(p, dp, d2p))
        if robot is not None:
            p_rob = self._robot_axle(robot)
            if ref is None or float(np.hypot(*(p_rob - ref.point))) > self.settings.rejoin_distance:
                th, v, w = float(robot.theta), float(robot.v), float(robot.omega)
                h = np.array([math.cos(th), math.sin(th)])
                n = np.array([-h[1], h[0]])
                return Join(p_rob, th, v, Taylor(p_rob, v * h, v * w * n), from_robot=True)
        if ref is None:
            raise PlanRefusedError("no reference and no robot state to join the plan from")
        return ref


def lead_scale(speed, limits: Limits) -> float:
    """The stopping distance at ``speed`` under the limits, smoothing included (m)."""
    v = abs(float(speed))
    return v * v / (2.0 * limits.max_acceleration) + v * limits.smoothing_time


def take_bound(settings: PlanSettings) -> float:
    """s within which every accepted plan takes effect (its reference within the corridor
    of the plan's polyline for good, ``take_time``), from the settings' limits: the worst
    of the fallback, a stop from max_speed (v / a + 2 tau), an in-place turn by pi
    (pi / w + w / alpha + 2 tau) and the chord from rest to the plan (``_from_rest``: to
    2 e along it, e at most max_join_distance plus the stopping distance: sqrt(5) e at
    max_speed, v / a + 2 tau to reach it). A join or blend that would take longer is not
    used (a longer lead, or that fallback, is)."""
    L = settings.limits
    tau2 = 2.0 * L.smoothing_time
    brake = L.max_speed / L.max_acceleration + tau2
    turn = math.pi / L.max_yaw_rate + L.max_yaw_rate / L.max_yaw_acceleration + tau2
    e = settings.max_join_distance + lead_scale(L.max_speed, L)
    drive = math.sqrt(5.0) * e / L.max_speed + L.max_speed / L.max_acceleration + tau2
    return brake + turn + drive


def _distance_to(xy, point) -> float:
    return float(polyline_distance(np.asarray(point)[None, :], xy)[0])


def take_time(trajectory, xy, radius) -> float:
    """s from a reference's start until its axle point is within ``radius`` of the polyline
    xy for good (searched over TAKE_HORIZON s, every TAKE_STEP)."""
    end = min(float(trajectory.duration or 0.0), TAKE_HORIZON)
    t = np.append(np.arange(0.0, end, TAKE_STEP), end)
    near = within_distance(trajectory.motion(t).p, xy, radius)
    far = np.flatnonzero(~near)
    return 0.0 if len(far) == 0 else float(t[min(far[-1] + 1, len(t) - 1)])
