"""What ``nav_client`` does, without ROS: an example navigation client, as Nav2 drives a
controller: a planner's path sent on /plan, then re-planned at a rate from the robot's pose.

The path comes from reference/plan_examples (``source``: the grid planner at 5 or 50 cm, the
noisy polyline, the zigzag, the spline, the reverse path with a cusp) or from a file (YAML
``poses: [[x, y, yaw], ...]`` or CSV ``x, y, yaw`` lines, poses of the axle midpoint). After
the first plan (at ``start_time``), every ``period`` of robot time it sends:

* ``once``: nothing more;
* ``resend``: the identical first plan again;
* ``replan``: a new plan from the robot's axle point: ``route`` keeps the route (the robot's
  position, then the rest of it, as RouteReplanner; the noisy polyline re-noised), ``planner``
  re-runs the grid planner from the robot's position (grid sources: another route of equal
  cost may come out, as from NavFn), ``random`` a different near-shortest route to the goal
  each time (plan_streams.RandomRoutePlanner, a sampling planner's look), ``shifting`` the
  grid planner on a grid whose origin shifts each time (plan_streams.ShiftingGridPlanner).

Nothing is sent once the robot is within ``goal_tolerance`` of the goal at rest.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import (
    NodeSpec,
    boolean,
    choice,
    double,
    integer_param,
    string,
)
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.plan_examples import (
    CASE_NAMES,
    RouteReplanner,
    World,
    example_case,
    grid_planner,
)
from wmr_controller.reference.plan_geometry import plan_poses
from wmr_controller.reference.plan_streams import RandomRoutePlanner, ShiftingGridPlanner
from wmr_controller.runtime.lockstep import cpu_affinity_spec, participant_specs

SOURCES = CASE_NAMES + ("file",)
MODES = ("once", "resend", "replan")
INTERFACES = ("plan", "follow_path")
REPLANNERS = ("route", "planner", "random", "shifting")
REST_SPEED = 1e-3  # m/s: the robot is at rest below this (goal check)


def load_path_file(path: str) -> np.ndarray:
    """Poses (n, 3) [x, y, yaw] from a YAML (``poses:`` list) or CSV (x, y, yaw) file."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"file: cannot read {path}: {exc.strerror or exc}") from None
    if p.suffix.lower() == ".csv":
        rows = [r for r in csv.reader(text.splitlines()) if r and not r[0].lstrip().startswith("#")]
        try:
            poses = [[float(c) for c in r] for r in rows]
        except ValueError:
            raise ConfigError(f"file: {path}: expected numbers x, y, yaw on each line") from None
    else:
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ConfigError(f"file: {path}: not YAML ({str(exc).splitlines()[0]})") from None
        if not isinstance(data, dict) or "poses" not in data:
            raise ConfigError(f"file: {path}: expected a mapping with 'poses: [[x, y, yaw], ...]'")
        poses = data["poses"]
    try:
        return plan_poses(poses)
    except ConfigError as exc:
        raise ConfigError(f"file: {path}: {exc}") from None


def nav_client_spec() -> NodeSpec:
    return NodeSpec(
        "nav_client",
        "An example navigation client: sends a planner's path (plan_examples or a file) on "
        "/plan and re-plans it at a rate from the robot's pose (/odom), as Nav2 does; reads "
        "the answers on /plan_status.",
        (
            choice(
                "source", "grid_50cm", SOURCES, "The plan: an example of plan_examples, or file"
            ),
            string("file", "", "source file: YAML (poses: [[x, y, yaw], ...]) or CSV x, y, yaw"),
            choice(
                "mode", "replan", MODES, "After the first plan: nothing, the same again, re-plan"
            ),
            choice(
                "interface",
                "plan",
                INTERFACES,
                "How plans are sent: /plan messages, or follow_path goals as Nav2's bt_navigator "
                "sends them (each re-plan preempts the goal; the results are reported)",
            ),
            choice(
                "replanner",
                "route",
                REPLANNERS,
                "replan: keep the route from the robot's position, re-run the grid planner, a "
                "different random route each time, or the grid planner on a shifting grid",
            ),
            double("period", 1.0, "Time between plans after the first (robot time)", "s", gt=0.0),
            double("start_time", 0.0, "Robot time of the first plan", "s", 0.0, 1e7),
            double(
                "goal_tolerance",
                0.02,
                "No more plans once the robot's axle point is this close to the goal, at rest",
                "m",
                gt=0.0,
            ),
            integer_param("seed", 0, "Seed of the re-planning noise (noisy_polyline)", "", 0),
            boolean("exit_at_goal", False, "End (exit code 0) once the goal is reached"),
            string("frame_id", "odom", "Frame of the plans"),
            boolean("use_sim_time", False, "Run on /clock (fast and lockstep runs)"),
            double(
                "robot.cg_offset",
                robot_from_parameter_file().cg_offset,
                "CG ahead of the axle point (the pose /odom gives is the CG's)",
                "m",
                read_only=True,
            ),
            *participant_specs(),
            cpu_affinity_spec(),
        ),
        rules=(_file_problem,),
        example="nav_client --ros-args -p source:=grid_5cm -p mode:=replan -p period:=1.0",
    )


def _file_problem(values: dict) -> str | None:
    if values["exit_at_goal"] and values["lockstep.participate"]:
        return "exit_at_goal: a lockstep participant cannot leave the run (the plant waits for it)"
    if values["source"] == "file" and not values["file"]:
        return "file: required with source 'file'"
    if values["replanner"] in ("planner", "shifting") and values["mode"] == "replan":
        if not values["source"].startswith("grid_"):
            return (
                f"replanner: {values['replanner']!r} re-runs a grid planner, source is "
                f"{values['source']!r}"
            )
    if values["replanner"] == "random" and values["source"] == "file":
        return "replanner: 'random' plans in an example's world, source is 'file'"
    return None


@dataclass
class Send:
    """A plan to publish now: poses (n, 3), and which one it is (0 the first)."""

    poses: np.ndarray
    index: int


class NavClientCore:
    """When to send which plan (see the module doc); times in robot ns."""

    def __init__(self, values: dict):
        self.mode, self.period_ns = values["mode"], int(round(values["period"] * NS))
        self.start_ns = int(round(values["start_time"] * NS))
        self.goal_tolerance, self.d = values["goal_tolerance"], values["robot.cg_offset"]
        if values["source"] == "file":
            self.poses, factory = load_path_file(values["file"]), None
        else:
            self.poses, factory, _ = example_case(values["source"])
        replanner = values["replanner"] if self.mode == "replan" else "route"
        goal = self.poses[-1]
        if replanner == "planner":
            grid = grid_planner(int(values["source"][5:-2]) / 100.0)
            self._replan = lambda xy, rng: grid.plan(tuple(xy))
        elif replanner == "random":
            self._replan = RandomRoutePlanner(
                World(), goal[:2], goal_yaw=goal[2], seed=values["seed"]
            )
        elif replanner == "shifting":
            resolution = int(values["source"][5:-2]) / 100.0
            self._replan = ShiftingGridPlanner(
                World(), resolution, goal[:2], goal_yaw=goal[2], seed=values["seed"]
            )
        elif factory is not None:
            self._replan = factory()
        else:
            self._replan = RouteReplanner(self.poses)
        self.rng = np.random.default_rng(values["seed"])
        self.sent = 0
        self._next_ns = self.start_ns
        self.goal_reached = False

    @property
    def goal(self) -> np.ndarray:
        return self.poses[-1]

    def axle(self, robot) -> np.ndarray:
        return np.array(
            [robot.x - self.d * math.cos(robot.theta), robot.y - self.d * math.sin(robot.theta)]
        )

    def sample(self, t_ns: int, robot) -> Send | None:
        """The robot's state at robot time t_ns: a plan to send now, or None."""
        at_goal = (
            float(np.hypot(*(self.axle(robot) - self.goal[:2]))) <= self.goal_tolerance
            and abs(robot.v) <= REST_SPEED
            and abs(robot.omega) <= REST_SPEED
        )
        if at_goal and self.sent:
            self.goal_reached = True
            return None
        if t_ns < self._next_ns or (self.sent and self.mode == "once"):
            return None
        self._next_ns += self.period_ns
        if self._next_ns <= t_ns:  # robot time jumped: the next period from now
            self._next_ns = t_ns + self.period_ns
        if self.sent == 0 or self.mode == "resend":
            poses = self.poses
        else:
            poses = np.asarray(self._replan(self.axle(robot), self.rng), dtype=float)
        self.sent += 1
        return Send(poses, self.sent - 1)
