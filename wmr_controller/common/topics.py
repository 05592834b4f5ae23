"""The project's topic contract: names, message types, QoS, who publishes and who listens.

Every node and tool takes its topic names from here (all remappable with ``--ros-args -r``);
docs/nodes.md's topic table is generated from ``CONTRACT``.
"""

from __future__ import annotations

from typing import NamedTuple


class Topic(NamedTuple):
    name: str
    type_name: str
    flow: str  # publisher -> subscribers
    reliable: bool = True
    latched: bool = False  # transient local durability
    depth: int = 10
    recorded: bool = True  # the recorder's default topics


DESIRED_TRAJECTORY = "/desired_trajectory"
DESIRED_PATH = "/desired_path"
PLAN = "/plan"
PLAN_STATUS = "/plan_status"
ODOM = "/odom"
JOINT_STATES = "/joint_states"
WHEEL_COMMANDS = "/wheel_effort_controller/commands"
TRACKING_ERROR = "/tracking_error"
PARAMETER_ESTIMATE = "/parameter_estimate"
CLOCK = "/clock"
LOCKSTEP_ACK = "/lockstep/ack"

# History depth of each of the recorder's subscriptions (keep last): deep enough to ride out a
# chunk compression stall at >10k msg/s, and bound of how far a lockstep run may run ahead of
# the recorder (plant_sim's lockstep.recorder_lag) and of path_publisher (its lockstep.lag: its
# /odom subscription has this depth then)
RECORDER_DEPTH = 1000
# The most samples such a reader may lag and still take every message: the sample just
# published and one of ordering between topics are in its history too
MAX_LAG_SAMPLES = RECORDER_DEPTH - 2

# /desired_trajectory and /tracking_error: the joints are the paper's coordinates q of the CG
JOINT_NAMES = ["x", "y", "theta"]
# Most points a /desired_trajectory window may hold: 2 s every 20 ms is 102; more only costs time
MAX_WINDOW_POINTS = 10_000
# Largest |value| accepted in an input (m, rad, m/s, rad/s, m/s^2): no robot's state, yet
# small enough that no product in a law (gains <= 1e6, squared speeds) comes near overflow.
MAX_INPUT_MAGNITUDE = 1e9


def command_label(controller: str, t_ns: int, period_ns: int | None = None) -> str:
    """The label a controller puts on its answer to sample t_ns (layout.dim[0].label of
    /wheel_effort_controller/commands): ``<node name>@<t ns>``, and ``/<T ns>`` when it says
    its sample period T (docs/nodes.md: the plant refuses a command off its sample grid)."""
    if period_ns is None:
        return f"{controller}@{t_ns}"
    return f"{controller}@{t_ns}/{period_ns}"


def read_command_label(label: str) -> tuple[str, int | None, int | None]:
    """(source, sample ns, sample period ns or None) of a command label; ('', None, None)
    for an unlabelled command."""
    source, _, stamp = label.rpartition("@")
    stamp, slash, period = stamp.partition("/")
    if not source or not stamp.lstrip("-").isdigit() or (slash and not period.isdigit()):
        return "", None, None
    return source, int(stamp), int(period) if slash else None


def parse_command_label(label: str) -> tuple[str, int | None]:
    """(source, sample ns) of a command label; ('', None) for an unlabelled command."""
    source, t_ns, _ = read_command_label(label)
    return source, t_ns


CONTRACT: dict[str, Topic] = {
    t.name: t
    for t in (
        Topic(
            DESIRED_TRAJECTORY,
            "trajectory_msgs/msg/JointTrajectory",
            "path_publisher -> ct_controller",
            latched=True,
            depth=1,
        ),
        Topic(
            DESIRED_PATH, "nav_msgs/msg/Path", "path_publisher -> displays", latched=True, depth=1
        ),
        Topic(PLAN, "nav_msgs/msg/Path", "a planner (Nav2) -> path_publisher"),
        Topic(
            PLAN_STATUS,
            "diagnostic_msgs/msg/DiagnosticStatus",
            "path_publisher -> the planner (nav_client): the answer to each plan",
            depth=100,
        ),
        Topic(ODOM, "nav_msgs/msg/Odometry", "plant_sim -> ct_controller"),
        Topic(JOINT_STATES, "sensor_msgs/msg/JointState", "plant_sim -> anyone"),
        Topic(WHEEL_COMMANDS, "std_msgs/msg/Float64MultiArray", "ct_controller -> plant_sim"),
        Topic(TRACKING_ERROR, "sensor_msgs/msg/JointState", "ct_controller -> anyone"),
        Topic(
            PARAMETER_ESTIMATE,
            "sensor_msgs/msg/JointState",
            "ct_controller (adaptive_ct) -> anyone",
        ),
        Topic(CLOCK, "rosgraph_msgs/msg/Clock", "plant_sim (fast, lockstep) -> all"),
        Topic(
            LOCKSTEP_ACK,
            "sensor_msgs/msg/TimeReference",
            "lockstep participants -> plant_sim",
            depth=100,
            recorded=False,
        ),
    )
}
CONTRACT_TOPICS: dict[str, str] = {name: t.type_name for name, t in CONTRACT.items()}
RECORDED_TOPICS: tuple[str, ...] = tuple(name for name, t in CONTRACT.items() if t.recorded)

# Topics whose publishers are latched (transient local durability) by contract.
TRANSIENT_LOCAL_TOPICS: frozenset[str] = frozenset(n for n, t in CONTRACT.items() if t.latched)
# Topics that may come from best-effort publishers elsewhere (a simulator's /clock).
BEST_EFFORT_TOPICS: frozenset[str] = frozenset({CLOCK})
