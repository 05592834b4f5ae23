"""The plan builder: a plan's poses, from a join state, to a timed PlannedTrajectory.

From where the new motion starts (``Join``: the point, heading and speed of the reference,
an old motion to blend from or segments before it), the poses become drives and turns
(``motions``: legs split at cusps, each simplified and filleted within the corridor, in-place
turns at corners sharper than ``pivot_angle``), each timed under the Limits (plan_timing),
and, when joined under way, blended in over the longest of ``blend_time``, 1/2, 1/4 of it
that keeps the speed limit, the torque allowed and twice the acceleration limits
(``check_blend``; else ``CannotBlendError``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.reference.plan_direction import segment_directions, split_legs
from wmr_controller.reference.plan_geometry import (
    FILLET_SHARE,
    SIMPLIFY_SHARE,
    CurvePath,
    PlanRefusedError,
    drop_near_duplicates,
    merge_short_legs,
    simplify,
    wrap,
)
from wmr_controller.reference.plan_segments import DriveSegment, PlannedTrajectory, TurnSegment
from wmr_controller.reference.plan_settings import REST_SPEED, PlanSettings
from wmr_controller.reference.plan_timing import Limits, path_time_law, turn_time_law
from wmr_controller.reference.plan_torque import wheel_torque_peak

MIN_LEG = 5.0  # corridors: shorter legs between simplified vertices are merged if they can be
JOIN_CONTEXT = 1.0  # m of the plan behind the join point kept when smoothing it
BLEND_SHARES = (1.0, 0.5, 0.25)  # of blend_time, tried in turn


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

    def build_from(self, xy, yaw, informative, join: Join, L: Limits) -> PlannedTrajectory:
        s = self.settings
        moving = abs(join.speed) > REST_SPEED or join.under_way
        if len(xy) == 1:
            k, e = -1, float(np.hypot(*(xy[0] - join.point)))
        else:
            k, e = nearest_segment(xy, join.point)
        if e > s.max_join_distance:
            raise PlanRefusedError(
                f"plan: {e:.2f} m from the robot's reference, more than plan.max_join_distance "
                f"{s.max_join_distance:g} m"
            )
        on_plan = moving and len(xy) > 1 and e <= s.corridor
        if on_plan:  # the path behind the join, then the plan ahead; enter it where nearest
            back = self.context_behind(join)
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
        motions = self.motions(
            pts, yaws if informative else np.zeros(len(pts)), informative, at_rest_start
        )
        s_join = 0.0
        if on_plan and motions:
            s_join, gap = motions[0][1].nearest(join.point)
            if gap > s.corridor:
                raise CannotBlendError(f"new path {gap:.3f} m from the reference")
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
                raise CannotBlendError("joined at the end of a leg")
            tangent = path.start_heading if s0 == 0.0 else float(path.evaluate([s0])[1][0])
            start = tangent + (math.pi if reverse else 0.0)
            delta = float(wrap(start - heading))
            if first and moving:
                if (join.speed < 0.0) != reverse or abs(delta) > s.blend_max_heading:
                    raise CannotBlendError(f"direction or heading ({delta:.3f} rad)")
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
                self.check_blend(traj, old, L)
                return traj
            except CannotBlendError as exc:
                if exc.slow:
                    raise
                error = error or exc
        raise error

    def context_behind(self, join: Join) -> np.ndarray:
        """Axle points of the current reference over the last JOIN_CONTEXT m it drove in its
        present direction, ending at the join point (m, 2)."""
        v = max(abs(join.speed), self.settings.blend_min_speed)
        t = np.linspace(-min(JOIN_CONTEXT / v, 10.0), 0.0, 41)
        p, dp, _, _ = join.old_axle(t)
        same = (dp @ dp[-1]) > 0.0
        start = len(same) - int(np.argmin(same[::-1])) if not same.all() else 0
        return p[start:]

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
            raise CannotBlendError(f"{np.abs(m.speed).max():.3f} m/s during the blend")
        peak = wheel_torque_peak(traj, self.model, t)
        if peak > s.torque_fraction * self.model.max_wheel_torque:
            raise CannotBlendError(f"{peak:.1f} N m during the blend")
        if np.abs(m.alpha).max() > 2.0 * limits.max_yaw_acceleration:
            raise CannotBlendError("yaw acceleration during the blend")
        if np.abs(m.dspeed).max() > 2.0 * limits.max_acceleration:
            raise CannotBlendError("tangential acceleration during the blend")
        if np.abs(m.speed * m.omega).max() > 2.0 * limits.max_lateral_acceleration:
            raise CannotBlendError("lateral acceleration during the blend")

    def motions(self, pts, yaws, informative, start_heading=None):
        """[('drive', CurvePath, reverse) | ('turn', None, heading)] for the polyline.

        start_heading: the heading at rest the motion starts from. A first drive whose
        direction is within ``blend_max_heading`` of it starts along it and curves onto the
        plan inside the corridor (``curved_start``) instead of turning in place first: a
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
                    piece, room = curved_start(
                        piece, start_heading, leg.reverse, budget, s.blend_max_heading
                    )
                path = CurvePath.from_polyline(piece, room)
                out.append(("drive", path, leg.reverse))
        return out


def curved_start(verts, heading, reverse, budget, max_angle):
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


def nearest_segment(xy, point):
    """(index k of the polyline segment nearest point, its distance)."""
    a0, ab = xy[:-1], np.diff(xy, axis=0)
    L2 = np.maximum((ab * ab).sum(1), 1e-300)
    t = np.clip(((point - a0) * ab).sum(1) / L2, 0.0, 1.0)
    d = np.hypot(*(a0 + t[:, None] * ab - point).T)
    k = int(np.argmin(d))
    return k, float(d[k])
