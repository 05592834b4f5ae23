"""Nav2's ``speed_limit`` (nav2_msgs/msg/SpeedLimit, as its speed filter sends it) on
path_publisher's plan interface, without ROS.

A limit re-times the reference still to run from the current grid instant
(reference/retime.py): the same path, every speed scaled by limit / the plan's peak speed
after a ramp whose added acceleration keeps plan.max_acceleration, continuous in acceleration
(no torque step). A raised or removed limit scales it back up, never past the plan's own
timing. A limit that comes while a ramp is under way waits for its end (``retry``). The plans
that follow are timed under the limit (plan.max_speed lowered to it).
"""

from __future__ import annotations

from dataclasses import replace

from wmr_controller.common.constants import NS
from wmr_controller.reference.planned import PlannedTrajectory
from wmr_controller.reference.retime import retimed_from
from wmr_controller.runtime.follow_path import speed_limited
from wmr_controller.runtime.path_plans import PlanEvent, PlanInterface

RETIMED = "retimed"  # the events' info["join"]


class SpeedLimiter:
    """The speed limit in force on a PlanInterface (``max_speed`` m/s, None: plan.max_speed)."""

    def __init__(self):
        self.max_speed: float | None = None
        self.pending = False  # the reference is still to be re-timed to the limit

    def apply(
        self, plans: PlanInterface, values: dict, percentage: bool, limit: float, now_ns: int
    ) -> PlanEvent | None:
        """A SpeedLimit at robot time now_ns: the PlanEvent of the reference it re-timed, or
        None (no plan under way, no change, or a ramp under way: ``pending``). ConfigError for
        a limit that is no limit (negative, over 100 %)."""
        new = speed_limited(values["plan.max_speed"], percentage, limit)
        core = plans.core
        core.settings = replace(core.settings, limits=replace(core.settings.limits, max_speed=new))
        self.max_speed, self.pending = new, True
        return self.retry(plans, now_ns)

    def retry(self, plans: PlanInterface, now_ns: int) -> PlanEvent | None:
        """The limit on the reference, if still to be done (call it at each robot state)."""
        if not self.pending:
            return None
        core, publisher = plans.core, plans.publisher
        traj = core.trajectory
        if not isinstance(traj, PlannedTrajectory) or core.stopped:
            self.pending = False
            return None
        t_ns = max(int(now_ns), publisher.origin_ns)
        t_ns -= t_ns % publisher.spacing_ns  # the grid instant at or before now
        now = (t_ns - plans.epoch_ns) / NS
        tau = now - core.origin
        limits = core.settings.limits
        new = retimed_from(
            traj, tau, limits.max_speed, limits.max_acceleration, core.settings.blend_time
        )
        ramp = getattr(getattr(traj, "warp", None), "ramp", 0.0)
        if new is None and 0.0 < tau < ramp:
            return None  # a ramp under way: after it
        self.pending = False
        if new is None:
            return None
        core.retime(new, now)
        publisher.replace(new, t_ns)
        info = {"duration": new.duration, "join": RETIMED}
        reason = (
            f"speed_limit {limits.max_speed:.3g} m/s: the plan at {new.warp.f1:.3g} of its speed "
            f"after {new.warp.ramp:.2f} s"
        )
        return PlanEvent("accepted", reason, True, [], 0, info)
