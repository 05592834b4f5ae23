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

import math
from dataclasses import dataclass, field

import numpy as np

from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.reference.base import Trajectory
from wmr_controller.reference.plan_brake import brake, current_segment
from wmr_controller.reference.plan_builder import CannotBlendError, Join, PlanBuilder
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
from wmr_controller.reference.plan_segments import PlannedTrajectory, Taylor, axle_from_cg
from wmr_controller.reference.plan_settings import REST_SPEED, PlanSettings
from wmr_controller.reference.plan_torque import straight_torque_bound, wheel_torque_peak


@dataclass
class PlanOutcome:
    """What a plan did: status 'accepted', 'unchanged' or 'refused' (reason says why)."""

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
        segs, _, overlay, _ = brake(
            self.trajectory, now - self.origin, join, self.settings.limits, self.settings
        )
        old, t0 = overlay if overlay else (None, 0.0)
        traj = PlannedTrajectory(
            segs, self.model.d, (join.point, join.heading), old, self.settings.blend_time, t0
        )
        self.trajectory, self.origin = traj, float(now)
        self._plan_xy = self._plan_yaw = None
        self._pending = None
        self.stopped = True
        return PlanOutcome("accepted", "stopping", traj, self.origin)

    # -- join state --------------------------------------------------------------------------

    # -- join state --------------------------------------------------------------------------
    def _join_state(self, now, robot) -> Join:
        d = self.model.d
        tau = now - self.origin
        ref = None
        if self.trajectory is not None:
            if isinstance(self.trajectory, PlannedTrajectory):
                m = self.trajectory.motion(np.array([tau]))
                ref = Join(m.p[0], float(m.heading[0]), float(m.speed[0]), self._old_planned(tau))
            else:
                q, dq, d2q = self.trajectory.evaluate(tau)
                p, dp, d2p, th, _, v = axle_from_cg(q, dq, d2q, d)
                ref = Join(p, th, v, Taylor(p, dp, d2p))
        if robot is not None:
            x, y, th, v, w = (float(getattr(robot, k)) for k in ("x", "y", "theta", "v", "omega"))
            p_rob = np.array([x - d * math.cos(th), y - d * math.sin(th)])
            if ref is None or float(np.hypot(*(p_rob - ref.point))) > self.settings.rejoin_distance:
                h = np.array([math.cos(th), math.sin(th)])
                n = np.array([-h[1], h[0]])
                return Join(p_rob, th, v, Taylor(p_rob, v * h, v * w * n), from_robot=True)
        if ref is None:
            raise PlanRefusedError("no reference and no robot state to join the plan from")
        return ref

    def _old_planned(self, tau):
        old = self.trajectory
        if old.old_axle is not None and tau >= old.blend_t0 + old.blend_time:  # over: drop it,
            old = PlannedTrajectory(old.segments, old.cg_offset, old.start_pose)  # no chain
        return lambda t: old.axle(np.asarray(t) + tau)

    # -- braking and deferring ---------------------------------------------------------------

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
        seg, tau = current_segment(self.trajectory, now - self.origin)
        under_way = (
            not join.from_robot
            and seg is not None
            and seg.kind == "drive"
            and seg.t0 + 1e-9 < tau < seg.t1 - 1e-9
        )  # inside a drive, even while still slow, it is not at rest: blend or defer
        if abs(join.speed) > REST_SPEED or under_way:
            join.under_way = True
            try:
                traj = PlanBuilder(self.model, self.settings).build_from(
                    xy, yaw, informative, join, limits
                )
                self.last_join = "blend"
                return traj
            except CannotBlendError as exc:
                self.last_join_problem = str(exc)
                if exc.slow and self._may_defer:
                    raise _DeferError(f"deferred: {exc}") from None
        segs, rest, overlay, self.last_join = brake(
            self.trajectory, now - self.origin, join, limits, self.settings
        )
        rest.prefix, rest.t0 = segs, (segs[-1].t1 if segs else 0.0)
        rest.old_axle, rest.blend_t0 = overlay if overlay else (None, 0.0)
        return PlanBuilder(self.model, self.settings).build_from(xy, yaw, informative, rest, limits)
