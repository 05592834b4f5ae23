"""The plan builder: a plan's poses, from a join state, to a timed PlannedTrajectory.

From where the new motion starts (``Join``: the point, heading and speed of the reference,
an old motion to blend from, or segments before it such as a stop), the plan (``Plan``: its
poses, the driving direction of each segment, the goal yaw) becomes drives and turns
(``motions``: legs split at cusps, each simplified (across a grid's stair steps too) and its
stair-stepped corners consolidated, filleted within the corridor, in-place turns at corners
sharper than ``pivot_angle``), each timed under the Limits (plan_timing).

Under way on a drive of ours, ``build_on_path`` keeps that drive's own path for a while,
goes straight on to a vertex V and meets the plan by a chord that does not cut its corners
(``entry_point``); its time law continues the drive's profile (plan_timing.profile_window),
so the join is exact in every derivative and keeps every limit. From another reference under
way (an analytic one, the robot's state) ``build_from`` blends the new motion in over the
longest of ``blend_time``, 1/2, 1/4 of it that keeps the limits (``check_blend``). A join
that cannot be made raises ``CannotBlendError``; PlanReference then tries another lead, and
at last stops first (plan_brake).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.reference.plan_direction import split_legs
from wmr_controller.reference.plan_geometry import (
    FILLET_SHARE,
    SIMPLIFY_SHARE,
    CurvePath,
    PlanRefusedError,
    _chord_deviation,
    consolidate_corners,
    drop_near_duplicates,
    fitted_chain,
    merge_short_legs,
    polyline_distance,
    simplify,
    wrap,
)
from wmr_controller.reference.plan_join import BlendedLaw
from wmr_controller.reference.plan_segments import DriveSegment, PlannedTrajectory, TurnSegment
from wmr_controller.reference.plan_settings import REST_SPEED, PlanSettings
from wmr_controller.reference.plan_timing import (
    Limits,
    TimeLaw,
    path_time_law,
    profile_window,
    turn_time_law,
)
from wmr_controller.reference.plan_torque import wheel_torque_peak

MIN_LEG = 5.0  # corridors: shorter legs between simplified vertices are merged if they can be
FIT_VERTICES = 8  # legs with more kept vertices than this are tried with fitted lines,
FIT_SHARE = 0.5  # which replace them when they need at most this share of the vertices
STEPS_SHARE = 0.7  # of the path's bound: how near a chord across a grid's steps stays to them
JOIN_CONTEXT = 1.0  # m of the plan behind the join point kept when smoothing it
BLEND_SHARES = (1.0, 0.5, 0.25)  # of blend_time, tried in turn
START_SPEED_SLACK = 0.02  # a new law may start this share slower than the reference (blended)
SLOWER = (0.0, 0.02, 0.05, 0.1, 0.2)  # shares of max_speed a blend may start slower by, in turn
SHIFT_TIME = 2.0  # s: a join that moves across by more than the corridor takes this long


@dataclass(frozen=True)
class Plan:
    """A plan as the builder takes it: poses xy (n, 2) and yaw (n,), the driving direction
    of each segment (n - 1,: +1 forwards, -1 reverse) and the goal yaw (None: none)."""

    xy: np.ndarray
    yaw: np.ndarray
    dirs: np.ndarray
    goal_yaw: float | None


@dataclass
class Join:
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
    ahead: float = math.inf  # s the current drive of the reference goes on (its path)
    drive: tuple | None = None  # (that DriveSegment, the time into it): no blend under way


class CannotBlendError(Exception):
    """The new motion cannot be blended in smoothly from the current one (slow: only
    because the reference is too slow now: retrying later may do)."""

    def __init__(self, message, slow=False):
        super().__init__(message)
        self.slow = slow


class PlanBuilder:
    """Builds plans under ``settings`` for ``model`` (one per plan: settings may change)."""

    def __init__(self, model: DiffDriveModel, settings: PlanSettings):
        self.model, self.settings = model, settings

    def build_from(self, plan: Plan, join: Join, L: Limits) -> PlannedTrajectory:
        """The plan joined at ``join``: from rest, or under way blended in at once."""
        s = self.settings
        moving = abs(join.speed) > REST_SPEED or join.under_way
        if not moving:
            pts, dirs = self._from_rest(plan, join)
        else:
            pts, dirs = self._at_once(plan, join)
        at_rest_start = None if moving else join.heading
        motions = self.motions(pts, dirs, at_rest_start)
        s_join = 0.0
        if moving and motions and motions[0][0] == "drive":
            s_join, gap = motions[0][1].nearest(join.point)
            if gap > s.corridor:
                raise CannotBlendError(f"new path {gap:.3f} m from the reference")
        old = join.old_axle if (moving or join.prefix) else None
        if old is None or join.prefix:
            segs = self._with_goal_yaw(self._timed(motions, join, s_join, moving, L), plan, join, L)
            return self._trajectory(segs, join, old, s.blend_time)
        # a blend: the longest of blend_time, 1/2, 1/4 of it that keeps the limits (the
        # blend adds velocity where the two motions part: a shorter one adds less), while
        # the old motion still moves; if none does at the reference's speed, the new motion
        # starts slower (SLOWER shares of max_speed over the blend), the blend slowing down
        longest = self._moving_time(old, s.blend_time)
        if longest < min(BLEND_SHARES) * s.blend_time:
            raise CannotBlendError(f"the reference stops within {longest:.2f} s", slow=True)
        error = None
        v0 = abs(join.speed)
        for slower in SLOWER:
            cap = None
            if slower:
                cap = (L.max_speed * (1.0 - slower), v0 * s.blend_time + s.corridor)
            segs = self._timed(motions, join, s_join, moving, L, cap)
            segs = self._with_goal_yaw(segs, plan, join, L)
            for share in BLEND_SHARES:
                bt = share * s.blend_time
                if bt > longest:
                    continue
                traj = self._trajectory(segs, join, old, bt)
                try:
                    self.check_blend(traj, old, L)
                    return traj
                except CannotBlendError as exc:
                    if exc.slow:
                        raise
                    error = error or exc
            if not getattr(error, "speed", False):
                break  # slower does not help a blend that fails for other reasons
        raise error

    def build_on_path(
        self, plan: Plan, join: Join, L: Limits, lead, reach=0.0
    ) -> PlannedTrajectory:
        """Under way on a drive of ours (``join.drive``: the segment and the time into it,
        timed by a TimeLaw): the new path is that drive's own path for lead / 2 m (and past
        what its profile covers in the next smoothing_time; on to the end of a fillet: zero
        curvature and curvature rate there), then straight on along its heading to a vertex
        V, a chord to the plan (``entry`` past the point nearest V, at least ``reach`` on)
        and the plan, V's fillet as wide as V's distance from the plan (it turns towards
        it). Its time law continues the drive's own profile over +- smoothing_time of now
        (``profile_window``), so the reference is the same in every derivative at the join
        and keeps every limit of a plan's time law, its jerk included."""
        s = self.settings
        seg, u = join.drive
        old = seg.law
        if not isinstance(old, TimeLaw):
            raise CannotBlendError("the drive under way is not timed by a time law")
        path = seg.path
        s_now = seg.s_offset + float(old(np.array([u]))[0][0])
        times, ks, kv = profile_window(old, u, old.tau, old.tau)
        if kv[-1] <= 0.0 or times[-1] >= old.profile_duration:
            raise CannotBlendError("the drive under way comes to rest first")
        s_back, s_ahead = seg.s_offset + ks[0], seg.s_offset + ks[-1]  # on path
        k0 = int(path.pieces_at(np.array([s_back]))[0])
        s_follow = max(s_now + 0.5 * lead, s_ahead + 1e-6)  # on the current path first
        if s_follow >= path.length - 1e-9:
            raise CannotBlendError("the current drive ends before it could turn")
        k_a = int(path.pieces_at(np.array([s_follow]))[0])
        ends = path.s0 + path.piece_length
        if path.phi[k_a] != 0.0:  # to the end of that fillet (zero curvature there)
            if k_a + 1 >= len(path.s0):
                raise CannotBlendError("the current drive ends in that turn")
            k_b, s_b = k_a + 1, float(ends[k_a])
        else:  # from where that straight piece starts
            k_b, s_b = k_a, float(path.s0[k_a])
        # the new polyline: from s_b (zero curvature) along the current heading, kept up to
        # s_follow (the turn at V may not reach back before it), on to V
        s_keep = max(s_follow, s_b)
        # the old profile is kept (pinned) to where the two paths part: the new law is the
        # old one up to there, and free (within the limits) from there on
        t_part = float(np.interp(s_keep - seg.s_offset, old._S, old._T)) - old.t_start
        times, ks, kv = profile_window(old, u, old.tau, max(old.tau, t_part - u))
        if kv[-1] <= 0.0 or times[-1] >= old.profile_duration:
            raise CannotBlendError("the drive under way comes to rest first")
        a, keep_to, theta = _points_and_heading(path, s_b, s_keep)
        straight = max(0.5 * lead, 0.25 * reach, s.corridor)
        v = keep_to + straight * np.array([math.cos(theta), math.sin(theta)])
        head = [a] if s_keep - s_b < s.min_spacing else [a, keep_to]
        xy = plan.xy
        own = -1.0 if seg.reverse else 1.0
        n_own = len(head)  # segments driven the current way: to keep_to, then to V
        if len(xy) == 1:
            pts = np.vstack([*head, v, xy])
            dirs, e = np.full(n_own + 1, own), float(np.hypot(*(xy[0] - v)))
        else:
            k, e = nearest_segment(xy, v)
            reach = max(2.0 * s.corridor, 4.0 * e, lead, reach)  # a gentle chord at speed:
            if e > s.corridor:  # a shift across, over SHIFT_TIME of travel at least
                reach = max(reach, SHIFT_TIME * abs(join.speed))
            entry, k = entry_point(xy, k, v, reach, e, 0.5 * s.corridor)
            pts = np.vstack([*head, v, entry, xy[k + 1 :]])
            dirs = np.concatenate(
                [np.full(n_own, own), [plan.dirs[k], plan.dirs[k]], plan.dirs[k + 1 :]]
            )
        fixed = tuple(range(n_own + 1))
        keep = drop_near_duplicates(np.column_stack([pts, np.zeros(len(pts))]), s.min_spacing)
        keep = np.unique(np.concatenate([fixed, keep[keep > n_own]]))
        pts, dirs = pts[keep], _kept_dirs(dirs[: len(pts) - 1], keep)
        motions = self.motions(pts, dirs, fixed=fixed, rooms={n_own: e})
        first = motions[0][1].prefixed(path, k0, k_b)
        base = float(path.s0[k0])  # where ``first`` starts on path
        s_first = s_back - base
        common = seg.s_offset + old._S  # the old law's grid, where the two paths agree
        common = common[(common > s_ahead) & (common <= max(s_keep, s_b))] - s_back
        pinned = (ks - ks[0], kv, u + old.t_start - times[0], common)
        law = path_time_law(first, L, s_first, fixed=pinned)
        if not law.feasible:
            raise CannotBlendError(
                f"turning {lead:.2f} m on asks to slow down harder than the limits allow"
            )
        tangent = float(first.evaluate(np.array([s_now - base]))[1][0])
        offset = join.heading - tangent  # pi in reverse, and the turns made so far
        drive = DriveSegment(0.0, first, s_first, law, seg.reverse, offset)
        point, heading = drive.end_pose()
        rest = Join(point, heading, 0.0, prefix=[drive], t0=drive.t1)
        segs = self._with_goal_yaw(self._timed(motions[1:], rest, 0.0, False, L), plan, rest, L)
        return PlannedTrajectory(segs, self.model.d, (join.point, join.heading))

    def redirect_turn(self, plan: Plan, here: Join, turn, u, L: Limits) -> PlannedTrajectory:
        """The plan from rest at ``here``, the pose the in-place turn ``turn`` has reached
        at its time u, its own first turn blended in from the one under way (the yaw rate
        continuous, the yaw acceleration within twice its limit): a newer plan takes over
        the turn where it is, rather than after it."""
        traj = self.build_from(plan, here, L)
        segs = traj.segments
        if not segs or segs[0].kind != "turn":
            raise CannotBlendError("the plan starts with a drive while the reference turns")
        new = segs[0]
        sign = (1.0 if new.angle >= 0.0 else -1.0) * (1.0 if turn.angle >= 0.0 else -1.0)
        s_u = float(turn.law(np.array([u]))[0][0])

        def old_angle(t):  # the turn under way, in the new turn's sense, from here
            x, v, acc, jerk = turn.law(np.asarray(t) + u)
            return sign * (x - s_u), sign * v, sign * acc, sign * jerk

        error = "no blend of the turns fits"
        for share in BLEND_SHARES:
            bt = min(share * self.settings.blend_time, new.law.duration)
            law = BlendedLaw(old_angle, new.law, bt, new.law)
            _, v, acc, _ = law(np.linspace(0.0, bt, 201))
            if np.abs(acc).max() > 2.0 * L.max_yaw_acceleration:
                error = "yaw acceleration in the blend of the turns"
                continue
            if np.abs(v).max() > L.max_yaw_rate * (1.0 + 1e-6):
                error = "yaw rate in the blend of the turns"
                continue
            first = TurnSegment(new.t0, new.point, new.theta0, new.angle, law)
            return PlannedTrajectory([first, *segs[1:]], self.model.d, traj.start_pose)
        raise CannotBlendError(error)

    def _trajectory(self, segs, join: Join, old, blend_time) -> PlannedTrajectory:
        start = (join.point, join.heading)
        return PlannedTrajectory(segs, self.model.d, start, old, blend_time, join.blend_t0)

    def _with_goal_yaw(self, segs, plan: Plan, join: Join, L: Limits):
        """segs, then an in-place turn to the goal yaw if it is beyond goal_yaw_tolerance."""
        if plan.goal_yaw is None:
            return segs
        point, heading = segs[-1].end_pose() if segs else (join.point, join.heading)
        delta = float(wrap(plan.goal_yaw - heading))
        if abs(delta) <= self.settings.goal_yaw_tolerance:
            return segs
        t = segs[-1].t1 if segs else join.t0
        return [*segs, TurnSegment(t, point, heading, delta, turn_time_law(delta, L))]

    def _moving_time(self, old, horizon) -> float:
        """s from now the old motion keeps at least blend_min_speed (horizon at most)."""
        t = np.linspace(0.0, horizon, 201)
        slow = np.flatnonzero(np.hypot(*old(t)[1].T) < self.settings.blend_min_speed)
        return horizon if len(slow) == 0 else float(t[slow[0]])

    # -- the polyline the new motion follows ---------------------------------------------------
    def _from_rest(self, plan: Plan, join: Join):
        """From the join point by a chord to the plan (its point ``entry`` past the one
        nearest: at 2 corridors or twice the distance, so the chord meets the plan at 27
        degrees at most), then the plan; the chord is driven in the direction of the plan's
        segment it reaches."""
        s = self.settings
        xy = plan.xy
        if len(xy) == 1:
            pts, dirs = np.vstack([join.point, xy]), np.ones(1)
        else:
            k, e = nearest_segment(xy, join.point)
            entry, k = along(xy, k, join.point, max(2.0 * s.corridor, 2.0 * e))
            pts = np.vstack([join.point, entry, xy[k + 1 :]])
            dirs = np.concatenate([[plan.dirs[k], plan.dirs[k]], plan.dirs[k + 1 :]])
        keep = drop_near_duplicates(np.column_stack([pts, np.zeros(len(pts))]), s.min_spacing)
        if keep[0] != 0:
            keep = np.concatenate([[0], keep])
        pts, dirs = pts[keep], _kept_dirs(dirs, keep)
        if len(pts) == 2 and np.hypot(*(pts[-1] - pts[0])) < s.min_spacing:
            pts, dirs = pts[:1], dirs[:0]
        return pts, dirs

    def _at_once(self, plan: Plan, join: Join):
        """Under way, leaving the current path now: within the corridor of the plan, the
        path behind the join point and the plan ahead of it (entered where nearest);
        farther, a chord from the join point to the plan."""
        s = self.settings
        xy = plan.xy
        if len(xy) == 1:
            k, e = -1, float(np.hypot(*(xy[0] - join.point)))
        else:
            k, e = nearest_segment(xy, join.point)
        if len(xy) > 1 and e <= s.corridor:
            back = self.context_behind(join)
            ahead = np.arange(k + 1, len(xy))
            near = np.hypot(*(xy[ahead] - join.point).T) < 2.0 * s.corridor
            first = int(np.argmin(near)) if not near.all() else len(ahead) - 1
            ahead = ahead[first:]
            entry = plan.dirs[ahead[0] - 1]
            pts = np.concatenate([back, xy[ahead]])
            dirs = np.concatenate(
                [np.full(len(back) - 1, _sign(join.speed, entry)), [entry], plan.dirs[ahead[:-1]]]
            )
            return self._dedup(pts, dirs)
        return self._from_rest(plan, join)

    def _dedup(self, pts, dirs):
        keep = drop_near_duplicates(
            np.column_stack([pts, np.zeros(len(pts))]), self.settings.min_spacing
        )
        return pts[keep], _kept_dirs(dirs, keep)

    def context_behind(self, join: Join) -> np.ndarray:
        """Axle points of the current reference over the last JOIN_CONTEXT m it drove in its
        present direction, ending at the join point (m, 2)."""
        v = max(abs(join.speed), self.settings.blend_min_speed)
        t = np.linspace(-min(JOIN_CONTEXT / v, 10.0), 0.0, 41)
        p, dp, _, _ = join.old_axle(t)
        same = (dp @ dp[-1]) > 0.0
        start = len(same) - int(np.argmin(same[::-1])) if not same.all() else 0
        return p[start:]

    # -- timing -------------------------------------------------------------------------------
    def _timed(self, motions, join: Join, s_join, moving, L: Limits, cap=None):
        """The drives and turns timed from the join (under way: the first drive from the
        reference's speed, or from cap[0] no faster over cap[1] m)."""
        s = self.settings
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
                raise CannotBlendError("joined at the end of a leg")
            tangent = path.start_heading if s0 == 0.0 else float(path.evaluate([s0])[1][0])
            start = tangent + (math.pi if reverse else 0.0)
            delta = float(wrap(start - heading))
            if first and moving:
                if (join.speed < 0.0) != reverse or abs(delta) > s.blend_max_heading:
                    raise CannotBlendError(f"direction or heading ({delta:.3f} rad)")
                v0 = abs(join.speed) if cap is None else min(abs(join.speed), cap[0])
                law = path_time_law(path, L, s0, v0, cap=cap)
                if law.start_speed < v0 * (1.0 - START_SPEED_SLACK) - 1e-9:
                    raise CannotBlendError(
                        f"the new path asks to slow down from {v0:.3f} to "
                        f"{law.start_speed:.3f} m/s at once"
                    )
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
        return segs

    def check_blend(self, traj, old, limits):
        """CannotBlendError unless the blend keeps moving (a heading), within the speed
        limit, the torque allowed and twice the acceleration limits (tangential, lateral,
        yaw: a blend is short)."""
        s = self.settings
        t = np.linspace(0.0, traj.blend_time, 101)
        m = traj.motion(t)
        speeds = [np.hypot(*old(t)[1].T), np.abs(m.speed)]
        slowest = min(float(x.min()) for x in speeds)
        if slowest < s.blend_min_speed:
            raise CannotBlendError(f"speed {slowest:.3f} m/s during the blend", slow=True)
        if np.abs(m.speed).max() > limits.max_speed * (1.0 + 1e-6):
            raise _slower_helps(f"{np.abs(m.speed).max():.3f} m/s during the blend")
        peak = wheel_torque_peak(traj, self.model, t)
        if peak > s.torque_fraction * self.model.max_wheel_torque:
            raise _slower_helps(f"{peak:.1f} N m during the blend")
        if np.abs(m.alpha).max() > 2.0 * limits.max_yaw_acceleration:
            raise _slower_helps("yaw acceleration during the blend")
        if np.abs(m.dspeed).max() > 2.0 * limits.max_acceleration:
            raise CannotBlendError("tangential acceleration during the blend")
        if np.abs(m.speed * m.omega).max() > 2.0 * limits.max_lateral_acceleration:
            raise _slower_helps("lateral acceleration during the blend")

    # -- geometry -------------------------------------------------------------------------------
    def motions(self, pts, dirs, start_heading=None, fixed=(), rooms=None):
        """[('drive', CurvePath, reverse) | ('turn', None, heading)] for the polyline pts
        whose segments are driven in the directions dirs (+1, -1); the points of ``fixed``
        (indices) stay vertices, those of ``rooms`` ({index: m}) with that fillet budget
        (a join's own vertices, off the plan) instead of the corridor's.

        start_heading: the heading at rest the motion starts from. A first drive whose
        direction is within ``blend_max_heading`` of it starts along it and curves onto the
        plan inside the corridor (``curved_start``) instead of turning in place first: a
        re-plan from rest (a noisy planner's slightly different first chord) is driven, not
        an endless sequence of small in-place turns."""
        s = self.settings
        if len(pts) < 2:
            return []
        legs = split_legs(np.asarray(dirs, dtype=float))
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
            mine = [i - leg.first for i in fixed if leg.first <= i <= leg.last]
            radius = (SIMPLIFY_SHARE + FILLET_SHARE) * s.corridor
            chords = {}  # each chord's own bound: a fillet at a vertex gets what is left
            keep, _ = simplify(leg_pts, eps, mine, radius, chords, STEPS_SHARE * radius)
            if len(keep) > 2:  # no legs much shorter than the corridor's turn radius
                keep, _ = merge_short_legs(leg_pts, keep, MIN_LEG * s.corridor, 1.5 * eps, mine)
            devs = np.array(
                [
                    chords.get((a, b), _chord_deviation(leg_pts, a, b))
                    for a, b in zip(keep[:-1], keep[1:], strict=True)
                ]
            )
            budget = radius - float(devs.max(initial=0.0))
            inner = radius - np.maximum(devs[:-1], devs[1:])
            keep, verts, inner = consolidate_corners(
                leg_pts, keep, MIN_LEG * s.corridor, radius, inner, mine
            )
            if len(keep) > FIT_VERTICES:  # many vertices: perhaps a grid's steps on a slope
                fitted = fitted_chain(leg_pts, radius, mine, int(FIT_SHARE * len(keep)))
                if fitted is not None:
                    keep, verts, inner, gap = fitted
                    budget = radius - gap
            own = np.concatenate([[budget], inner, [budget]])  # per vertex
            for i, room in (rooms or {}).items():
                at = np.flatnonzero(keep + leg.first == i)
                own[at] = max(room, budget)
            seg = np.diff(verts, axis=0)
            heading = np.arctan2(seg[:, 1], seg[:, 0])
            turn = np.abs(wrap(np.diff(heading)))
            cuts = np.flatnonzero(turn > s.pivot_angle) + 1  # vertices where to turn in place
            bounds = np.concatenate([[0], cuts, [len(verts) - 1]])
            for a, b in zip(bounds[:-1], bounds[1:], strict=True):
                piece = verts[a : b + 1]
                room = own[a + 1 : b]
                if start_heading is not None and not out:
                    piece, room = curved_start(
                        piece, start_heading, leg.reverse, budget, s.blend_max_heading, room
                    )
                path = CurvePath.from_polyline(piece, room)
                out.append(("drive", path, leg.reverse))
        return out


def _points_and_heading(path: CurvePath, s_a, s_b):
    """(point at s_a, point at s_b, the path's heading at s_b)."""
    p, th, _, _ = path.evaluate(np.array([s_a, s_b]), extrapolate=False)
    return p[0], p[1], float(th[1])


def _distance(xy, point) -> float:
    """Distance from point to the polyline xy (a single pose: to it)."""
    if len(xy) == 1:
        return float(np.hypot(*(xy[0] - point)))
    return nearest_segment(xy, point)[1]


def _slower_helps(message) -> CannotBlendError:
    """A blend that fails by a demand a slower start lowers (speed, lateral and yaw
    acceleration, torque)."""
    error = CannotBlendError(message)
    error.speed = True
    return error


def _sign(speed, fallback):
    """The driving direction (+1, -1) of a signed speed (fallback when at rest)."""
    if speed > REST_SPEED:
        return 1.0
    if speed < -REST_SPEED:
        return -1.0
    return float(fallback)


def _kept_dirs(dirs, keep):
    """The directions of the segments between kept points: each its first point's."""
    return np.asarray(dirs, dtype=float)[keep[:-1]] if len(keep) > 1 else np.zeros(0)


def entry_point(xy, k, point, reach, room, slack):
    """(the point of polyline xy where a chord from ``point`` (nearest segment k, ``room``
    away) joins it, the segment it lies on): ``reach`` past the foot of point, or less
    (halved, down to 2 % of it) until the chord nears the polyline steadily (its distance
    within slack of falling linearly from room to 0): it does not cut a corner of the plan."""
    x = np.linspace(0.0, 1.0, 17)
    for share in (1.0, 0.5, 0.25, 0.12, 0.06, 0.02):
        entry, j = along(xy, k, point, share * reach)
        chord = point + x[:, None] * (entry - point)
        lo, hi = max(k - 1, 0), min(j + 2, len(xy))
        if np.all(polyline_distance(chord, xy[lo:hi]) <= (1.0 - x) * room + slack):
            return entry, j
    return entry, j


def along(xy, k, point, distance):
    """(the point of polyline xy ``distance`` beyond the foot of ``point`` on segment k,
    the index of the segment it lies on); the last pose if the polyline ends before."""
    a, b = xy[k], xy[k + 1]
    ab = b - a
    L2 = float(ab @ ab)
    u = float(np.clip((point - a) @ ab / L2, 0.0, 1.0)) if L2 > 0.0 else 0.0
    left = distance + u * math.sqrt(L2)
    for j in range(k, len(xy) - 1):
        step = float(np.hypot(*(xy[j + 1] - xy[j])))
        if left <= step:
            return xy[j] + (xy[j + 1] - xy[j]) * (left / step), j
        left -= step
    return xy[-1].copy(), len(xy) - 2


def curved_start(verts, heading, reverse, budget, max_angle, rooms=None):
    """(vertices, fillet budget per inner vertex) of a first drive that leaves verts[0]
    along the robot's ``heading`` (the path's tangent: heading + pi in reverse): a vertex l
    along it is inserted, l sin|delta| <= budget / 2 from the first chord (delta its angle
    to the heading), so the fillets at it and at the next vertex (whose legs it moved by up
    to that) get budget / 2 at most and the whole stays within the corridor. Unchanged when
    delta is negligible or above max_angle (turn in place). rooms: the budgets of verts'
    inner vertices (default budget each)."""
    rooms = np.full(max(len(verts) - 2, 0), budget) if rooms is None else np.asarray(rooms)
    chord = verts[1] - verts[0]
    length = float(np.hypot(*chord))
    tangent = heading + (math.pi if reverse else 0.0)
    delta = float(wrap(math.atan2(chord[1], chord[0]) - tangent))
    if abs(delta) <= 1e-6 or abs(delta) > max_angle or length <= 0.0:
        return verts, rooms
    ell = min(0.5 * length, 0.5 * budget / math.sin(abs(delta)))
    v = verts[0] + ell * np.array([math.cos(tangent), math.sin(tangent)])
    room = np.concatenate([[0.5 * budget], rooms])  # inner vertices of the new polyline
    if len(room) > 1:
        room[1] = min(room[1], 0.5 * budget)
    return np.vstack([verts[:1], v[None, :], verts[1:]]), room


def nearest_segment(xy, point):
    """(index k of the polyline segment nearest point, its distance)."""
    a0, ab = xy[:-1], np.diff(xy, axis=0)
    L2 = np.maximum((ab * ab).sum(1), 1e-300)
    t = np.clip(((point - a0) * ab).sum(1) / L2, 0.0, 1.0)
    d = np.hypot(*(a0 + t[:, None] * ab - point).T)
    k = int(np.argmin(d))
    return k, float(d[k])
