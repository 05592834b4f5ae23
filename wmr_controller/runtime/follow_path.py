"""What the ``follow_path`` action does, without ROS: Nav2 controller_server's goal life cycle.

A FollowPath goal is a plan: its path enters the plan core exactly as a /plan does (the shell
hands it to runtime/path_plans.py's PlanInterface and reports the PlanEvent here). This module
decides what becomes of the goals, as Nav2's controller_server and its SimpleActionServer do:

* a new goal preempts the active one, which ends aborted with an empty result (error_code
  NONE); the new one is checked (``controller_id``, ``goal_checker_id``,
  ``progress_checker_id``: an empty id selects the default, an unknown one gives
  INVALID_CONTROLLER), then its plan: refused gives INVALID_PATH with the reason;
* success: the goal checker (Nav2's SimpleGoalChecker: ``xy_goal_tolerance``,
  ``yaw_goal_tolerance``, ``stateful``) on the robot's odometry;
* failure: the progress checker (Nav2's SimpleProgressChecker: ``required_movement_radius``
  within ``movement_time_allowance``) gives FAILED_TO_MAKE_PROGRESS; a fault (no robot pose,
  the robot unable to rejoin its plan, a lockstep failure) ends the goal aborted with the
  reason;
* cancel: the shell brakes the robot to rest on its path; the goal ends canceled once the
  reference and the robot are at rest;
* feedback every ``feedback_period``: ``distance_to_goal`` along the rest of the goal's path
  from the robot's axle point, ``speed`` of the robot.

Poses are of the AXLE MIDPOINT (Nav2's base_link), times robot ns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wmr_controller.common.angles import wrap_angle
from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import ParamSpec, boolean, double, string

# nav2_msgs/action/FollowPath Result.error_code (Nav2 Jazzy), as plain ints: no ROS here
NONE = 0
UNKNOWN = 100
INVALID_CONTROLLER = 101
TF_ERROR = 102
INVALID_PATH = 103
PATIENCE_EXCEEDED = 104
FAILED_TO_MAKE_PROGRESS = 105
NO_VALID_CONTROL = 106
CONTROLLER_TIMED_OUT = 107

SUCCEEDED, ABORTED, CANCELED = "succeeded", "aborted", "canceled"
REST_SPEED = 0.01  # m/s and rad/s: a canceled goal ends once the robot is slower than this


# ---- Nav2's checkers -----------------------------------------------------------------------
class GoalChecker:
    """Nav2's SimpleGoalChecker: the goal is reached when the robot is within
    ``xy_goal_tolerance`` of the goal's position and ``yaw_goal_tolerance`` of its yaw;
    ``stateful``: once the position was within tolerance it is not checked again (the robot
    may drift while it turns to the goal yaw) until ``reset`` (a new path)."""

    def __init__(self, xy_goal_tolerance=0.25, yaw_goal_tolerance=0.25, stateful=True):
        self.xy_goal_tolerance, self.yaw_goal_tolerance = xy_goal_tolerance, yaw_goal_tolerance
        self.stateful = stateful
        self._check_xy = True

    def reset(self) -> None:
        self._check_xy = True

    def reached(self, xy, yaw: float, goal_xy, goal_yaw: float | None) -> bool:
        """Robot pose (axle point xy, yaw) against the goal; goal_yaw None: position only."""
        if self._check_xy:
            dx, dy = float(xy[0] - goal_xy[0]), float(xy[1] - goal_xy[1])
            if dx * dx + dy * dy > self.xy_goal_tolerance**2:
                return False
            if self.stateful:
                self._check_xy = False
        if goal_yaw is None:
            return True
        return abs(wrap_angle(goal_yaw - yaw)) <= self.yaw_goal_tolerance


class ProgressChecker:
    """Nav2's SimpleProgressChecker: the robot must move ``required_movement_radius`` from
    where it last did within ``movement_time_allowance`` (s); ``reset`` at a new goal."""

    def __init__(self, required_movement_radius=0.5, movement_time_allowance=10.0):
        self.radius = required_movement_radius
        self.allowance_ns = int(round(movement_time_allowance * NS))
        self._baseline = None  # (xy, t_ns)

    def reset(self) -> None:
        self._baseline = None

    def check(self, xy, t_ns: int) -> bool:
        """False once the robot has stayed within the radius for longer than the allowance."""
        if self._baseline is None or math.dist(xy, self._baseline[0]) > self.radius:
            self._baseline = ((float(xy[0]), float(xy[1])), int(t_ns))
            return True
        return t_ns - self._baseline[1] <= self.allowance_ns


class PathProgress:
    """The robot's progress along a goal's path (the poses' polyline): the segment it is on,
    moving forwards only (the nearest segment within ``window`` m of path ahead of the last
    one: a route that comes back near itself, a cusp, is not cut short), and the length of
    the path left from its projection there (Nav2's distance_to_goal)."""

    def __init__(self, xy, window: float = 1.0):
        self.xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        steps = np.hypot(*np.diff(self.xy, axis=0).T) if len(self.xy) > 1 else np.zeros(0)
        self.cumulative = np.concatenate([[0.0], np.cumsum(steps)])
        self.length = float(self.cumulative[-1])
        self.window = window
        self._segment = 0
        self._s = 0.0  # arc length of the last projection

    def remaining(self, point) -> float:
        """Path length (m) from the robot's axle point's projection to the goal."""
        if len(self.xy) < 2:
            return float(math.dist(point, self.xy[0])) if len(self.xy) else 0.0
        last = int(np.searchsorted(self.cumulative, self._s + self.window, side="right"))
        segments = np.arange(self._segment, min(len(self.xy) - 1, max(last, self._segment + 1)))
        a, b = self.xy[segments], self.xy[segments + 1]
        ab = b - a
        length2 = np.maximum((ab * ab).sum(1), 1e-300)
        u = np.clip(((np.asarray(point, dtype=float) - a) * ab).sum(1) / length2, 0.0, 1.0)
        d = np.hypot(*(a + u[:, None] * ab - point).T)
        k = int(np.argmin(d))
        s = float(self.cumulative[segments[k]] + u[k] * math.sqrt(length2[k]))
        if s >= self._s:  # forwards only
            self._segment, self._s = int(segments[k]), s
        return max(0.0, self.length - self._s)


def speed_limited(max_speed: float, percentage: bool, speed_limit: float) -> float:
    """The plan speed limit under a nav2_msgs/SpeedLimit (as Nav2's speed filter sends it):
    ``speed_limit`` percent of ``max_speed`` or m/s; 0 (or 100 %) is no limit. ConfigError
    for a negative or non-finite limit."""
    if not math.isfinite(speed_limit) or speed_limit < 0.0:
        raise ConfigError(f"speed_limit: expected a finite value >= 0, got {speed_limit!r}")
    if speed_limit == 0.0:
        return max_speed
    if percentage:
        if speed_limit > 100.0:
            raise ConfigError(f"speed_limit: a percentage is at most 100, got {speed_limit!r}")
        return max_speed * speed_limit / 100.0
    return min(max_speed, speed_limit)


@dataclass(frozen=True)
class FollowPathSettings:
    """The follow_path.* values (Nav2 controller_server's names and defaults)."""

    controller_ids: tuple = ("FollowPath",)
    controller_laws: tuple = ("ct_controller",)
    goal_checker_id: str = "general_goal_checker"
    progress_checker_id: str = "progress_checker"
    xy_goal_tolerance: float = 0.25  # m
    yaw_goal_tolerance: float = 0.25  # rad
    stateful: bool = True
    required_movement_radius: float = 0.5  # m
    movement_time_allowance: float = 10.0  # s
    feedback_period: float = 0.1  # s
    odometry_timeout: float = 0.5  # s

    @classmethod
    def from_values(cls, values: dict) -> FollowPathSettings:
        """The settings of the node's follow_path.* values."""
        out = {}
        for name in cls.__dataclass_fields__:
            value = values[f"follow_path.{name}"]
            out[name] = tuple(value) if isinstance(value, list) else value
        return cls(**out)


_F = FollowPathSettings()


# ---- the parameters -------------------------------------------------------------------------
def follow_path_specs() -> tuple[ParamSpec, ...]:
    """The ``follow_path.*`` parameters (Nav2 controller_server's names and defaults)."""
    return (
        boolean("follow_path.enabled", True, "Serve the follow_path action", read_only=True),
        boolean(
            "lifecycle",
            False,
            "A managed node (Nav2's lifecycle_manager): unconfigured at start, follow_path "
            "goals only while active; false: configured and active from the start",
            read_only=True,
        ),
        ParamSpec(
            "follow_path.controller_ids",
            "string_array",
            list(_F.controller_ids),
            "follow_path: the controller ids a goal may name (an empty id: the first), as "
            "Nav2's controller_plugins",
            read_only=True,
        ),
        ParamSpec(
            "follow_path.controller_laws",
            "string_array",
            list(_F.controller_laws),
            "follow_path: the law each controller id names (one per id): the law ct_controller "
            "runs ('ct_controller': whichever it is configured with)",
            read_only=True,
        ),
        string(
            "follow_path.goal_checker_id",
            _F.goal_checker_id,
            "follow_path: the goal checker id a goal may name (an empty id: this one)",
            read_only=True,
        ),
        string(
            "follow_path.progress_checker_id",
            _F.progress_checker_id,
            "follow_path: the progress checker id a goal may name (an empty id: this one)",
            read_only=True,
        ),
        double(
            "follow_path.xy_goal_tolerance",
            _F.xy_goal_tolerance,
            "Goal checker: the goal is reached within this distance of its position",
            "m",
            1e-3,
        ),
        double(
            "follow_path.yaw_goal_tolerance",
            _F.yaw_goal_tolerance,
            "Goal checker: ... and this far from its yaw",
            "rad",
            1e-3,
            math.pi,
        ),
        boolean(
            "follow_path.stateful",
            _F.stateful,
            "Goal checker: once within xy_goal_tolerance, only the yaw is checked (until the "
            "next path)",
        ),
        double(
            "follow_path.required_movement_radius",
            _F.required_movement_radius,
            "Progress checker: the robot must move this far ...",
            "m",
            1e-3,
        ),
        double(
            "follow_path.movement_time_allowance",
            _F.movement_time_allowance,
            "Progress checker: ... within this time (robot time), else FAILED_TO_MAKE_PROGRESS",
            "s",
            1e-3,
        ),
        double(
            "follow_path.feedback_period",
            _F.feedback_period,
            "follow_path: feedback every this much robot time (at the /odom of that time)",
            "s",
            1e-3,
        ),
        double(
            "follow_path.odometry_timeout",
            _F.odometry_timeout,
            "follow_path: odometry older than this aborts the goal (TF_ERROR: no robot pose)",
            "s",
            1e-3,
        ),
    )


def follow_path_problem(values: dict) -> str | None:
    """Why the follow_path.* values cannot work together, or None."""
    ids, laws = values["follow_path.controller_ids"], values["follow_path.controller_laws"]
    if not ids:
        return "follow_path.controller_ids: at least one id"
    if len(laws) != len(ids):
        return (
            f"follow_path.controller_laws: one law per controller id, got {len(laws)} for "
            f"{len(ids)} ids"
        )
    if any(not i for i in ids) or len(set(ids)) != len(ids):
        return f"follow_path.controller_ids: ids must be non-empty and distinct, got {ids}"
    return None


# ---- the goals ------------------------------------------------------------------------------
@dataclass
class Ending:
    """A goal's end: ``state`` succeeded, aborted or canceled; the result's code and reason."""

    goal_id: object
    state: str
    error_code: int = NONE
    error_msg: str = ""


@dataclass
class Feedback:
    distance_to_goal: float
    speed: float


@dataclass
class _Goal:
    goal_id: object
    goal_xy: np.ndarray
    goal_yaw: float | None
    progress: PathProgress
    controller: str
    planned: bool = False  # its plan is the reference (accepted, or the same as it)
    canceling: bool = False
    started_ns: int = 0
    info: dict = field(default_factory=dict)


class FollowPathCore:
    """The goals of one follow_path server (one active at a time, as in Nav2)."""

    def __init__(self, settings: FollowPathSettings | None = None, frame_id: str = "odom"):
        self.settings = settings or FollowPathSettings()
        self.frame_id = frame_id  # the frame the robot is tracked in (no tf here)
        s = self.settings
        self.goal_checker = GoalChecker(s.xy_goal_tolerance, s.yaw_goal_tolerance, s.stateful)
        self.progress_checker = ProgressChecker(
            s.required_movement_radius, s.movement_time_allowance
        )
        self.active: _Goal | None = None
        self._feedback_ns = None  # robot time of the next feedback

    # -- goals in ----------------------------------------------------------------------------
    def controller_of(self, goal) -> tuple[str | None, str]:
        """(the controller id a goal selects, or None; why not): Nav2's findControllerId and
        its checker ids, an empty id selecting the default."""
        s = self.settings
        controller = goal.get("controller_id") or s.controller_ids[0]
        if controller not in s.controller_ids:
            return None, (
                f"controller_id {controller!r} is not one of follow_path.controller_ids "
                f"{list(s.controller_ids)}"
            )
        for key, known in (
            ("goal_checker_id", s.goal_checker_id),
            ("progress_checker_id", s.progress_checker_id),
        ):
            value = goal.get(key) or known
            if value != known:
                return None, f"{key} {value!r} is not follow_path.{key} {known!r}"
        return controller, ""

    def law_of(self, controller: str) -> str:
        s = self.settings
        return s.controller_laws[s.controller_ids.index(controller)]

    def start(self, goal_id, goal: dict, now_ns: int) -> tuple[list[Ending], bool]:
        """A new goal (``goal``: controller_id, goal_checker_id, progress_checker_id,
        ``frame_id`` of its path and ``poses`` (n, 3) of the axle point): (endings,
        take_plan). The active goal, if any, ends aborted with an empty result (a
        preemption); a goal naming an unknown controller or checker ends at once
        (INVALID_CONTROLLER), an empty path or one in another frame than ``frame_id`` (an
        empty frame_id is taken as it) INVALID_PATH, take_plan False; else the shell gives
        its path to the plan core and reports the event (``planned``)."""
        endings = []
        previous = self.active
        if previous is not None:
            endings.append(Ending(previous.goal_id, ABORTED, NONE, "preempted by a new goal"))
            self.active = None
        controller, why = self.controller_of(goal)
        if controller is None:
            endings.append(Ending(goal_id, ABORTED, INVALID_CONTROLLER, why))
            return endings, False
        poses = np.asarray(goal.get("poses", np.zeros((0, 3))), dtype=float).reshape(-1, 3)
        if len(poses) == 0:
            endings.append(Ending(goal_id, ABORTED, INVALID_PATH, "the path is empty"))
            return endings, False
        frame = goal.get("frame_id", "")
        if frame and frame != self.frame_id:
            why = (
                f"the path is in frame {frame!r}, the robot is tracked in {self.frame_id!r} "
                "(frame_id; there is no tf here)"
            )
            endings.append(Ending(goal_id, ABORTED, INVALID_PATH, why))
            return endings, False
        goal_yaw = None if goal.get("ignore_goal_yaw") else float(poses[-1, 2])
        self.active = _Goal(
            goal_id,
            poses[-1, :2].copy(),
            goal_yaw,
            PathProgress(poses[:, :2]),
            controller,
            started_ns=int(now_ns),
        )
        self.goal_checker.reset()  # Nav2: a new path resets the goal checker
        if previous is None:  # a new goal, not a preemption: progress from here
            self.progress_checker.reset()
        self._feedback_ns = int(now_ns)
        return endings, True

    def planned(self, status: str, reason: str) -> Ending | None:
        """What the plan core did with the active goal's plan (or a later check with it):
        PlanEvent status 'accepted' or 'unchanged': its plan is the reference; 'deferred':
        still waiting; 'refused': INVALID_PATH with the reason; 'stopped' (the robot could
        not rejoin the plan: it brakes to rest): NO_VALID_CONTROL with the reason."""
        goal = self.active
        if goal is None:
            return None
        if status in ("accepted", "unchanged", "rejoined"):
            goal.planned = True
            return None
        if status == "deferred":
            return None
        code = INVALID_PATH if status == "refused" else NO_VALID_CONTROL
        return self._end(ABORTED, code, reason)

    def cancel(self, goal_id) -> bool:
        """A cancel request: accepted for the active goal (the shell brakes the robot);
        the goal ends canceled in ``sample`` once robot and reference are at rest."""
        goal = self.active
        if goal is None or goal.goal_id != goal_id:
            return False
        goal.canceling = True
        return True

    def fault(self, code: int, reason: str) -> Ending | None:
        """A fault ends the active goal aborted with the reason (None: no goal)."""
        if self.active is None:
            return None
        return self._end(ABORTED, code, reason)

    # -- the robot ---------------------------------------------------------------------------
    def sample(
        self, now_ns: int, xy, yaw: float, v: float, omega: float, reference_at_rest: bool
    ) -> tuple[Ending | None, Feedback | None]:
        """The robot's odometry at robot time now_ns (axle point xy, heading yaw, signed
        speed v, yaw rate omega); reference_at_rest: the reference has ended (its end pose).
        (the active goal's ending, the feedback due now), either None."""
        goal = self.active
        if goal is None:
            return None, None
        if goal.canceling:
            if reference_at_rest and abs(v) < REST_SPEED and abs(omega) < REST_SPEED:
                return self._end(CANCELED, NONE, "canceled: at rest on the path"), None
            return None, self._feedback(now_ns, xy, v)
        if goal.planned and self.goal_checker.reached(xy, yaw, goal.goal_xy, goal.goal_yaw):
            return self._end(SUCCEEDED), None
        if not self.progress_checker.check(xy, now_ns):
            s = self.settings
            why = (
                f"the robot moved less than follow_path.required_movement_radius "
                f"{s.required_movement_radius:g} m in follow_path.movement_time_allowance "
                f"{s.movement_time_allowance:g} s"
            )
            return self._end(ABORTED, FAILED_TO_MAKE_PROGRESS, why), None
        return None, self._feedback(now_ns, xy, v)

    def odometry_age(self, now_ns: int, odom_ns: int | None) -> Ending | None:
        """The watch on the robot's pose: the active goal aborts (TF_ERROR, as Nav2 when it
        cannot get the robot's pose) when the odometry is older than odometry_timeout."""
        if self.active is None:
            return None
        limit = self.settings.odometry_timeout
        since = self.active.started_ns if odom_ns is None else odom_ns
        age = (now_ns - since) / NS
        if age <= limit:
            return None
        what = "no odometry" if odom_ns is None else f"the odometry is {age:.2f} s old"
        return self.fault(
            TF_ERROR, f"no robot pose: {what} (follow_path.odometry_timeout {limit:g} s)"
        )

    def _feedback(self, now_ns, xy, v) -> Feedback | None:
        remaining = self.active.progress.remaining(xy)  # at every sample: it moves forwards
        if now_ns < self._feedback_ns:
            return None
        period = int(round(self.settings.feedback_period * NS))
        self._feedback_ns += period
        if self._feedback_ns <= now_ns:  # robot time jumped: the next period from now
            self._feedback_ns = now_ns + period
        return Feedback(remaining, abs(v))

    def _end(self, state, code=NONE, reason="") -> Ending:
        goal, self.active = self.active, None
        return Ending(goal.goal_id, state, code, reason)
