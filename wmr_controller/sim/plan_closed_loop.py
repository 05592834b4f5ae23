"""Offline closed loop under a navigation stack: plans in at 1 Hz, the simulator between.

``run_plan`` drives the plant (wmr_controller.simulation.simulate, one piece per planning
period) with a control law tracking the PlanReference, and at every period either keeps the
first plan ("once"), re-sends it unchanged ("resend") or re-plans from the robot's position
("replan", with the case's planner). It logs what the tests and docs measure: the robot's
axle path, cross-track from the plan in force, clearance, wheel torques, time to goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.reference.base import Trajectory
from wmr_controller.reference.paper import Hold
from wmr_controller.reference.plan_direction import orientations_informative
from wmr_controller.reference.plan_geometry import polyline_distance
from wmr_controller.reference.plan_segments import PlannedTrajectory
from wmr_controller.reference.plan_settings import PlanSettings
from wmr_controller.reference.planned import PlanReference
from wmr_controller.sim.closed_loop import simulate

MODES = ("once", "resend", "replan")
GOAL_POSITION_TOLERANCE = 0.02  # m
GOAL_YAW_TOLERANCE = 0.06  # rad


class _Window(Trajectory):
    """trajectory(t + shift): a piece of the reference from the simulator's own t = 0."""

    def __init__(self, trajectory, shift):
        self.trajectory, self.shift = trajectory, shift

    def _evaluate(self, t):
        return self.trajectory.evaluate(t + self.shift)


@dataclass
class PlanRun:
    t: np.ndarray  # (n,) s
    axle: np.ndarray  # (n, 2) robot's axle point
    theta: np.ndarray  # (n,)
    tau: np.ndarray  # (n, 2) wheel torques applied
    cross_track: np.ndarray  # (n,) m, from the plan in force
    outcomes: list  # (t, status, reason) per plan sent
    time_to_goal: float  # s, math.inf if never
    reference_end: float  # s: when the last reference ends
    accepted: list  # (t, poses, info) per plan accepted (info: join, take, duration)
    references: list  # (t, trajectory) per reference taken (accepted plans, a goal's stop)


def start_pose(plan, d) -> list[float]:
    """The CG pose [x, y, theta] of a robot at rest with its axle point on the plan's first
    pose, heading along the plan's start (its first point 5 cm away), reversed when the
    plan's yaws say it starts in reverse (plan_direction, the default plan.identity_yaws)."""
    plan = np.asarray(plan, dtype=float)
    xy0 = plan[0, :2]
    k = int(np.argmax(np.hypot(*(plan[:, :2] - xy0).T) > 0.05))
    th0 = math.atan2(*(plan[k, :2] - xy0)[::-1])
    if orientations_informative(plan[:, :2], plan[:, 2]) and math.cos(plan[0, 2] - th0) < 0.0:
        th0 = th0 + math.pi
    return [xy0[0] + d * math.cos(th0), xy0[1] + d * math.sin(th0), th0]


def goal_yaw_of(plan):
    """The goal yaw a plan asks for: its last pose's orientation, whatever its value."""
    return float(np.asarray(plan, dtype=float)[-1, 2])


def time_to_goal(t, axle, theta, goal, goal_yaw=None) -> float:
    """The first time from which the robot's axle point stays within
    GOAL_POSITION_TOLERANCE of the goal (and its heading within GOAL_YAW_TOLERANCE of
    goal_yaw) to the end of the log; math.inf if it is not there at the end."""
    ok = np.hypot(*(np.asarray(axle) - goal[:2]).T) <= GOAL_POSITION_TOLERANCE
    if goal_yaw is not None:
        ok &= np.abs(np.angle(np.exp(1j * (np.asarray(theta) - goal_yaw)))) <= GOAL_YAW_TOLERANCE
    if not ok[-1]:
        return math.inf
    bad = np.flatnonzero(~ok)
    return float(t[bad[-1] + 1]) if len(bad) else float(t[0])


def robot_state_of(q, dq) -> RobotState:
    c, s = math.cos(q[2]), math.sin(q[2])
    return RobotState(float(q[0]), float(q[1]), float(q[2]), c * dq[0] + s * dq[1], float(dq[2]))


def run_plan(
    model: DiffDriveModel,
    law,
    plan,
    replan=None,
    mode="once",
    settings: PlanSettings | None = None,
    period=1.0,
    control_period=0.02,
    integration_step=0.002,
    settle=3.0,
    max_time=600.0,
    seed=0,
    goal_yaw=None,
    start=None,
) -> PlanRun:
    """Drive ``plan`` (poses (n, 3)) from rest at its first pose, heading along its start
    (``start``: the CG pose [x, y, theta] to start from at rest instead)."""
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
    plan = np.asarray(plan, dtype=float)
    d = model.d
    q0 = start_pose(plan, d) if start is None else [float(c) for c in start]
    state = RobotState(*q0)
    ref = PlanReference(model, settings)
    ref.set_reference(Hold(q0), 0.0)
    rng = np.random.default_rng(seed)
    out = ref.plan(plan, 0.0, state)
    outcomes = [(0.0, out.status, out.reason)]
    accepted = [(0.0, plan, out.info)] if out.status == "accepted" else []
    references = [(0.0, ref.trajectory)]
    current_plan = plan[:, :2]
    logs = {"t": [], "q": [], "tau": [], "ct": []}
    t = 0.0
    while t < max_time:
        piece = _Window(ref.trajectory, t - ref.origin)
        res = simulate(model, law, piece, period, integration_step, state, control_period)
        sl = slice(0 if not logs["t"] else 1, None)
        logs["t"].append(res.t[sl] + t)
        logs["q"].append(res.q[sl])
        logs["tau"].append(res.tau_wheels[sl])
        axle = res.q[sl, :2] - d * np.column_stack([np.cos(res.q[sl, 2]), np.sin(res.q[sl, 2])])
        logs["ct"].append(polyline_distance(axle, current_plan))
        state = robot_state_of(res.q[-1], res.dq[-1])
        t += period
        end = ref.origin + (ref.trajectory.duration or 0.0)
        if t > end + settle:
            break
        robot_axle = np.array(
            [state.x - d * math.cos(state.theta), state.y - d * math.sin(state.theta)]
        )
        pending = ref.update(t, state)
        if pending is not None:
            outcomes.append((t, pending.status, pending.reason))
            if pending.status == "accepted":
                current_plan = ref.plan_in_force()[:, :2]
                accepted.append((t, ref.plan_in_force(), pending.info))
                references.append((t, ref.trajectory))
        if mode == "resend":
            new = plan
        elif mode == "replan":
            new = replan(robot_axle, rng)
        else:
            continue
        out = ref.plan(new, t, state)
        outcomes.append((t, out.status, out.reason))
        if out.status == "accepted":
            current_plan = np.asarray(new)[:, :2]
            accepted.append((t, np.asarray(new), out.info))
            references.append((t, ref.trajectory))
    tt = np.concatenate(logs["t"])
    q = np.concatenate(logs["q"])
    axle = q[:, :2] - d * np.column_stack([np.cos(q[:, 2]), np.sin(q[:, 2])])
    ttg = time_to_goal(tt, axle, q[:, 2], plan[-1], goal_yaw)
    return PlanRun(
        tt,
        axle,
        q[:, 2],
        np.concatenate(logs["tau"]),
        np.concatenate(logs["ct"]),
        outcomes,
        ttg,
        ref.origin + (ref.trajectory.duration or 0.0),
        accepted,
        references,
    )


def torque_steps(model: DiffDriveModel, run: PlanRun, control_period=0.02) -> tuple[float, float]:
    """Largest sample-to-sample step (N m) of a run's wheel torques at its control instants:
    (demanded by its planned references, the model's inverse dynamics; applied)."""
    tc = np.arange(0.0, run.t[-1], control_period)
    demanded = np.zeros((len(tc), 2))
    ends = [t for t, _ in run.references[1:]] + [math.inf]
    for (t0, traj), t1 in zip(run.references, ends, strict=True):
        on = (tc >= t0 - 1e-9) & (tc < t1 - 1e-9)
        if on.any() and isinstance(traj, PlannedTrajectory):  # a Hold demands nothing
            m = traj.motion(tc[on] - t0, positions=False)
            tl, tr = model.inverse_reduced_dynamics(m.speed, m.omega, m.dspeed, m.alpha)
            demanded[on] = np.column_stack([tl, tr])
    applied = run.tau[np.clip(np.searchsorted(run.t, tc + 1e-6), 0, len(run.tau) - 1)]
    return tuple(float(np.abs(np.diff(x, axis=0)).max()) for x in (demanded, applied))
