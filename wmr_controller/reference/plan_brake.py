"""Bringing the current planned reference to rest on its own path (a stop, or the first part
of a join that cannot blend).

``brake`` returns the segments from trajectory time 0 (now) that bring the reference to
rest, the join state at rest after them, and the old motion to overlay when the reference's
own blend is still under way. Its kind: 'rest' (already at rest, or not a drive of ours:
start where it is), 'finish' (the current segment to its end: it stops there by itself) or
'brake' (no faster than now, to rest v (blend_time + v / a + smoothing_time) ahead, blended
in from the current motion).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from wmr_controller.reference.plan_builder import Join
from wmr_controller.reference.plan_join import BlendedLaw
from wmr_controller.reference.plan_segments import DriveSegment, OffsetPath, PlannedTrajectory
from wmr_controller.reference.plan_settings import REST_SPEED, PlanSettings
from wmr_controller.reference.plan_timing import Limits, path_time_law


def current_segment(trajectory, tau):
    """(the segment of a PlannedTrajectory under way at trajectory time tau or None, tau)."""
    if not isinstance(trajectory, PlannedTrajectory) or not trajectory.segments:
        return None, 0.0
    if tau >= trajectory.duration:
        return None, tau
    return trajectory.segments[int(trajectory.segment_index(np.array([tau]))[0])], tau


def brake(trajectory, tau, join: Join, limits: Limits, settings: PlanSettings):
    """(segments, the join state at rest after them, overlay (old axle motion, start) or
    None, kind) for the reference ``trajectory`` at its time tau, joined at ``join``."""
    seg, tau = current_segment(trajectory, tau)
    if join.from_robot:  # the reference is not where the robot is: start from the robot
        return [], Join(join.point, join.heading, 0.0), None, "rest"
    traj = trajectory
    carry = None  # the current reference's own blend, if still under way: kept
    if isinstance(traj, PlannedTrajectory) and traj.old_axle is not None:
        if tau < traj.blend_t0 + traj.blend_time:
            carry = (lambda t, f=traj.old_axle: f(np.asarray(t) + tau), traj.blend_t0 - tau)
    if abs(join.speed) <= REST_SPEED:
        if seg is not None and seg.kind == "turn":  # let a turn under way finish
            p, th = seg.end_pose()
            return [seg.shifted(-tau)], Join(p, th, 0.0), None, "finish"
        return [], Join(join.point, join.heading, 0.0), None, "rest"
    if seg is None or seg.kind != "drive":
        # not our own drive (an analytic reference): stop where it is
        return [], Join(join.point, join.heading, 0.0), None, "rest"
    blend_time = settings.blend_time
    v0 = abs(join.speed)
    s_now = seg.s_offset + float(seg.law(np.array([tau - seg.t0]))[0][0])
    need = v0 * blend_time + v0 * v0 / limits.max_acceleration
    need += v0 * limits.smoothing_time
    finish = [seg.shifted(-tau)], Join(*seg.end_pose(), 0.0), carry, "finish"
    if seg.path.length - s_now <= need:  # it stops at its own end soon: keep it
        return finish
    # The brake: no faster than now (so it lasts the blend at least), to rest `need`
    # ahead, blended in from the current motion: on the path coordinate when that is
    # the current segment's law, else (a blend under way) in the plane.
    sub = OffsetPath(seg.path, s_now, need)
    capped = replace(limits, max_speed=min(v0, limits.max_speed))
    brake_law = path_time_law(sub, capped, 0.0, v0)
    t_check = np.linspace(0.0, blend_time, 101)
    if carry is None:
        old_law = seg.law

        def old_s(t, tau=tau, seg=seg):
            s, v, a, j = old_law(np.asarray(t) + tau - seg.t0)
            return seg.s_offset + s, v, a, j

        def new_s(t):
            s, v, a, j = brake_law(t)
            return s_now + s, v, a, j

        law = BlendedLaw(old_s, new_s, blend_time, brake_law)
        if law(t_check)[1].min() < 0.0:
            return finish
        segment = DriveSegment(0.0, seg.path, 0.0, law, seg.reverse, seg.heading_offset)
        overlay = None
    else:
        segment = DriveSegment(0.0, sub, 0.0, brake_law, seg.reverse, seg.heading_offset)
        overlay = (join.old_axle, 0.0)
        old_speed = np.hypot(*join.old_axle(t_check)[1].T)
        if old_speed.min() < settings.blend_min_speed:
            return finish
    p, th = segment.end_pose()
    return [segment], Join(p, th, 0.0), overlay, "brake"
