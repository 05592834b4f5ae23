"""Stops: the current reference brought to rest on its own path.

``stop`` returns the segments from trajectory time 0 (now) that bring the reference to rest,
the join state at rest after them, and their kind:

* 'stop': a ``StopSegment``: the reference under way (a drive, a blend, an analytic
  reference) slowed on its own path at ``max_acceleration``, its deceleration ramped down to
  0 before rest at the time law's jerk J = 2 max_acceleration / smoothing_time. An emergency
  stop (a cancel, an empty plan, a refusal, a goal reached) decelerates at the limit from
  the first instant: from cruising at v it rests v^2 / (2 max_acceleration) +
  max_acceleration smoothing_time^2 / 96 ahead. The stop before a plan that cannot be joined
  under way reaches the limit at the jerk J (no step in the acceleration). A stop already
  under way goes on as it is, never restarted;
* 'finish': an in-place turn under way ends as it would (it ends at rest);
* 'rest': at rest already, or joined from the robot's state: start where it is.
"""

from __future__ import annotations

import math

import numpy as np

from wmr_controller.reference.plan_builder import Join
from wmr_controller.reference.plan_segments import (
    AnalyticAxle,
    PlannedTrajectory,
    StopSegment,
)
from wmr_controller.reference.plan_settings import REST_SPEED
from wmr_controller.reference.plan_timing import Limits


def current_segment(trajectory, tau):
    """(the segment of a PlannedTrajectory under way at trajectory time tau or None, tau)."""
    if not isinstance(trajectory, PlannedTrajectory) or not trajectory.segments:
        return None, 0.0
    if tau >= trajectory.duration:
        return None, tau
    return trajectory.segments[int(trajectory.segment_index(np.array([tau]))[0])], tau


def stop_jerk(limits: Limits) -> float:
    """The jerk of a stop's ramps (m/s^3): the time law's bound, 2 max_acceleration /
    smoothing_time."""
    return 2.0 * limits.max_acceleration / limits.smoothing_time


def stop(trajectory, tau, join: Join, limits: Limits, d: float, emergency=False):
    """(segments, the join state at rest after them, kind) for the reference ``trajectory``
    at its time tau, joined at ``join`` (d: the CG offset, for an analytic reference);
    emergency: at the deceleration limit from the first instant."""
    if join.from_robot:  # the reference is not where the robot is: start from the robot
        return [], Join(join.point, join.heading, 0.0), "rest"
    seg, tau = current_segment(trajectory, tau)
    if seg is not None and seg.kind in ("turn", "stop"):  # under way: it ends at rest
        p, th = seg.end_pose()
        return [seg.shifted(-tau)], Join(p, th, 0.0), "finish" if seg.kind == "turn" else "stop"
    if abs(join.speed) <= REST_SPEED:
        return [], Join(join.point, join.heading, 0.0), "rest"
    if seg is not None:  # a drive of ours (perhaps blended): to rest before its end
        base = _shifted_motion(trajectory, tau)
        u_end = seg.t1 - tau
    else:  # an analytic reference: to rest before it turns back
        base = AnalyticAxle(trajectory, tau, d)
        u_end = _before_reversal(base, abs(join.speed) / limits.max_acceleration + 1.0)
    jerk = stop_jerk(limits)
    start = math.inf if emergency else jerk
    segment = StopSegment(0.0, base, u_end, limits.max_acceleration, start, jerk)
    p, th = segment.end_pose()
    return [segment], Join(p, th, 0.0), "stop"


def _shifted_motion(trajectory, tau):
    return lambda u, positions=True: trajectory.motion(np.asarray(u) + tau, positions)


def _before_reversal(base, horizon, step=0.005):
    """The first base time within horizon where the signed speed changes sign (or horizon)."""
    u = np.arange(0.0, horizon + step, step)
    v = base(u, False).speed
    flip = np.flatnonzero(np.sign(v[1:]) != np.sign(v[0]))
    return float(u[flip[0]]) if len(flip) else float(horizon)
