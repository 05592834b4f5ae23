"""What ``path_publisher`` does with a planner's plans (/plan), without ROS.

``PlanInterface`` keeps a PlanReference (reference/planned.py) on the publisher's grid: a
plan switches the reference at the grid instant at or before its arrival, where the
reference is continuous; a refused plan stops the robot on its current path or holds the
current reference (``plan.on_refusal``), with a warning; a deferred plan is retried and a robot
far from its reference is joined again from its state (``check``). Warnings once per episode
when plans start far from the robot or last too long.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wmr_controller.common.angles import quaternion_yaw
from wmr_controller.common.constants import NS
from wmr_controller.model.integrator import RobotState
from wmr_controller.reference.planned import PlanReference
from wmr_controller.runtime.path import ReferencePublisher
from wmr_controller.runtime.path_params import plan_settings


@dataclass
class PlanEvent:
    """What a plan (or the node's own check) did to the reference.

    status: 'accepted', 'unchanged', 'deferred', 'refused' (a /plan), 'canceled' (an empty
    plan: the robot stops), 'rejoined' (the robot was far from its reference: the plan
    joined again from the robot), 'stopped' (a rejoin refused: the robot stops); reason: one
    line; changed: the reference changed (republish it); warnings: (kind, text) to log;
    stamp_ns: the plan's header stamp (0 for the node's own checks)."""

    status: str
    reason: str = ""
    changed: bool = False
    warnings: list = field(default_factory=list)
    stamp_ns: int = 0
    info: dict = field(default_factory=dict)


class PlanInterface:
    """The /plan side of ``path_publisher``: a PlanReference on the publisher's grid.

    Plans switch at the grid instant at or before their arrival (the reference's continuity
    holds there); a refused plan stops the robot on its current path or holds the current
    reference (``plan.on_refusal``); every ``plan.retry_period`` of robot time a deferred plan
    is retried and a robot farther than ``plan.rejoin_distance`` from its reference gets the
    plan again from where it is (the governor: recovery from a large error runs under the
    plan's limits, not on feedback alone). Times: robot ns; the core's seconds count from the
    first origin (precision with epoch clocks)."""

    def __init__(self, publisher: ReferencePublisher, model, values: dict):
        self.publisher = publisher
        self.epoch_ns = publisher.origin_ns
        self.core = PlanReference(model, plan_settings(values))
        self.core.set_reference(publisher.trajectory, 0.0)
        self.configure(values)
        self._next_check_ns = None
        self._pending_stamp = 0
        self._warned_far = self._warned_long = False

    def configure(self, values: dict) -> None:
        """(Re)read the plan.* values; a new PlanSettings applies to the next plan."""
        self.core.settings = plan_settings(values)
        self.frame_id = values["frame_id"]
        self.on_refusal = values["plan.on_refusal"]
        self.warn_distance = values["plan.warn_distance"]
        self.max_duration = values["plan.max_duration"]
        self.retry_ns = int(round(values["plan.retry_period"] * NS))

    def set_trajectory(self, trajectory, now_ns: int) -> None:
        """An analytic reference from the grid instant at or before now_ns."""
        self.publisher.replace(trajectory, now_ns)
        self.core.set_reference(trajectory, self._seconds(self.publisher.origin_ns))

    def _seconds(self, t_ns: int) -> float:
        return (t_ns - self.epoch_ns) / NS

    def _grid(self, now_ns: int) -> int:
        now_ns = max(int(now_ns), self.publisher.origin_ns)
        return now_ns - now_ns % self.publisher.spacing_ns

    def _install(self, trajectory, t_ns: int) -> None:
        self.publisher.replace(trajectory, t_ns)

    # -- a plan ------------------------------------------------------------------------------
    def plan(self, poses, now_ns: int, robot=None, stamp_ns: int = 0, frame_id=None) -> PlanEvent:
        """A planner's poses (n, 3) [x, y, yaw] of the axle midpoint in frame ``frame_id``
        (None or "": unstated, the tracking frame), at robot time now_ns; robot: the robot's
        state (RobotState-like: x, y, theta of the CG, v, omega) or None. A plan in another
        frame than the robot is tracked in (``frame_id``) is refused naming both (there is no
        tf here); an empty plan is a cancel: the robot stops (``cancel``)."""
        if frame_id and frame_id != self.frame_id:
            reason = (
                f"frame {frame_id!r} is not the frame the robot is tracked in, "
                f"{self.frame_id!r} (frame_id; no transform is applied)"
            )
            return self.refuse(reason, now_ns, robot, stamp_ns)
        if len(poses) == 0:
            return self.cancel(now_ns, robot, stamp_ns)
        t_ns = self._grid(now_ns)
        warnings = []
        start_far = self._start_distance(poses, t_ns, robot)
        if start_far is not None and start_far > self.warn_distance:
            if not self._warned_far:
                warnings.append(
                    (
                        "plan_far",
                        f"/plan starts {start_far:.2f} m from the robot, more than "
                        f"plan.warn_distance {self.warn_distance:g} m",
                    )
                )
            self._warned_far = True
        elif start_far is not None:
            self._warned_far = False
        out = self.core.plan(poses, self._seconds(t_ns), robot)
        event = self._event(out, t_ns, robot, stamp_ns, warnings)
        if out.status == "deferred":
            self._pending_stamp = stamp_ns
        return event

    def _start_distance(self, poses, t_ns, robot) -> float | None:
        try:
            first = np.asarray(poses, dtype=float)[0, :2]
        except (IndexError, TypeError, ValueError):
            return None
        if robot is None or first.shape != (2,) or not np.all(np.isfinite(first)):
            return None
        d = self.core.model.d
        axle = np.array([robot.x - d * math.cos(robot.theta), robot.y - d * math.sin(robot.theta)])
        return float(np.hypot(*(first - axle)))

    def _event(self, out, t_ns, robot, stamp_ns, warnings, refused_status="refused"):
        if out.status == "accepted":
            self._install(out.trajectory, t_ns)
            duration = out.trajectory.duration or 0.0
            if duration > self.max_duration:
                if not self._warned_long:
                    warnings.append(
                        (
                            "plan_long",
                            f"/plan: the reference lasts {duration:.0f} s, more than "
                            f"plan.max_duration {self.max_duration:g} s",
                        )
                    )
                self._warned_long = True
            else:
                self._warned_long = False
            info = {
                "duration": duration,
                "join": out.info.get("join", ""),
                "take": out.info.get("take", 0.0),
            }
            return PlanEvent("accepted", "", True, warnings, stamp_ns, info)
        if out.status == "refused":
            head = f"/plan refused: {out.reason}"
            return self._refused(head, out.reason, t_ns, robot, stamp_ns, warnings, refused_status)
        return PlanEvent(out.status, out.reason, False, warnings, stamp_ns)

    def cancel(self, now_ns: int, robot=None, stamp_ns: int = 0) -> PlanEvent:
        """An empty plan: the robot stops on its current path at the deceleration limit
        from the grid instant at or before now_ns (plan_brake.stop), status 'canceled'."""
        t_ns = self._grid(now_ns)
        changed = not self.core.stopped  # a stop already under way is kept
        if changed:
            self._install(self.core.stop(self._seconds(t_ns), robot).trajectory, t_ns)
        reason = "an empty plan: stopping on the current path (a cancel)"
        return PlanEvent("canceled", reason, changed, [], stamp_ns, {"stopping": True})

    def refuse(self, reason: str, now_ns: int, robot=None, stamp_ns: int = 0) -> PlanEvent:
        """A plan refused before the core saw it (a message that is no plan): as any
        refusal, under plan.on_refusal; ``reason`` in one line."""
        head = f"/plan refused: {reason}"
        return self._refused(head, reason, self._grid(now_ns), robot, stamp_ns, [], "refused")

    def stop(self, reason: str, now_ns: int, robot=None) -> PlanEvent:
        """Brake to rest on the current path whatever plan.on_refusal says (a canceled or
        failed follow_path goal); status 'stopped', ``reason`` in one line."""
        t_ns = self._grid(now_ns)
        changed = not self.core.stopped  # a stop already under way is kept
        if changed:
            stop = self.core.stop(self._seconds(t_ns), robot)
            self._install(stop.trajectory, t_ns)
        return PlanEvent("stopped", reason, changed, [], 0, {"stopping": True})

    def _refused(self, head, reason, t_ns, robot, stamp_ns, warnings, status, force_stop=False):
        kind = "rejoin" if force_stop else "bad_plan"
        if self.on_refusal == "stop" or force_stop:
            changed = not self.core.stopped  # a stop already under way is kept
            if changed:
                stop = self.core.stop(self._seconds(t_ns), robot)
                self._install(stop.trajectory, t_ns)
            warnings.append((kind, f"{head}; stopping on the current path"))
            return PlanEvent(status, reason, changed, warnings, stamp_ns, {"stopping": True})
        warnings.append(
            (
                "bad_plan",
                f"{head}; keeping the current reference (plan.on_refusal hold: it carries on "
                "to its end)",
            )
        )
        return PlanEvent(status, reason, False, warnings, stamp_ns)

    # -- the periodic check ------------------------------------------------------------------
    def check(self, now_ns: int, robot) -> PlanEvent | None:
        """At each robot state: a robot farther than plan.rejoin_distance from its plan's
        reference gets the plan again from where it is (its refusal always stops: a
        reference the robot is far from is no reference); every plan.retry_period, a
        deferred plan is retried. None when nothing was due or done."""
        t_ns = self._grid(now_ns)
        now = self._seconds(t_ns)
        if self._next_check_ns is None or now_ns >= self._next_check_ns:
            self._next_check_ns = int(now_ns) + self.retry_ns
            out = self.core.update(now, robot)
            if out is not None and out.status != "deferred":
                return self._event(out, t_ns, robot, self._pending_stamp, [])
        if robot is None or self.core.stopped:
            return None
        out = self.core.rejoin(now, robot)
        if out is None:
            return None
        if out.status == "accepted":
            event = self._event(out, t_ns, robot, 0, [])
            event.status = "rejoined"
            event.reason = "the robot was more than plan.rejoin_distance from its reference"
            event.warnings.append(("rejoin", f"{event.reason}: the plan joined from the robot"))
            return event
        if out.status == "refused":
            head = f"the robot is far from its reference and cannot rejoin the plan: {out.reason}"
            return self._refused(head, out.reason, t_ns, robot, 0, [], "stopped", True)
        return None


def outside_planners(plan_publishers, participants) -> list[str]:
    """The nodes publishing plans into a lockstep run without taking part in its handshake
    (not among the nodes that acknowledge samples, ``participants``): robot time does not
    wait for them, so when their plans arrive depends on the load (docs/nodes.md)."""
    taking_part = set(participants)
    return sorted({name for name in plan_publishers if name not in taking_part})


def robot_from_odometry(x, y, orientation, v, omega) -> RobotState | None:
    """The robot's state from /odom (pose of the CG, (x, y, z, w) orientation, body twist
    linear.x and angular.z), or None if unusable (not a unit quaternion, not finite)."""
    yaw = quaternion_yaw(*orientation)
    values = (x, y, v, omega)
    if yaw is None or not all(math.isfinite(c) and abs(c) <= 1e9 for c in values):
        return None
    return RobotState(float(x), float(y), float(yaw), float(v), float(omega))
