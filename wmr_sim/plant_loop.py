"""What ``plant_sim`` decides, without ROS: the clock modes, the start of robot time, the
rival publishers, step and duration, the end of the run and its report.

Robot time is integer ns; wall time is read from the ``wall_ns`` clock given (a monotonic
clock in the node, virtual time in wmr_sim/virtual_loop.py), the node's own clock from
``clock_ns`` (realtime only). Each method returns what the shell must do, in order: a
``Sample`` to publish, a ``Note`` to warn (throttled), ``START`` (robot time may start), an
``End`` (the run is over: its result and its report lines).

- ``realtime``: robot time is the node's clock. Each tick advances the robot to it and
  publishes; a command acts from its arrival (the robot is advanced to that instant first).
- ``fast``: robot time is the plant's own, one ``sample_period`` per tick (every
  sample_period / real_time_factor of wall time).
- ``lockstep``: t_k is published, then the controller's answer and every participant are
  waited for (plant.Lockstep), the command is held over [t_k, t_k + T), robot time advances.

Before t = 0 (``watch_start``, on the graph as plain data) robot time waits for every
participant and for the plant's own publishers to be matched, then ``lockstep_settle``; past
``lockstep.start_timeout`` the run ends naming what it waited for. In realtime and fast a
labelled command (``<node>@<t ns>/<T ns>``, common/topics.py) is refused when it is not on the
plant's sample grid: another sample period, or (fast, with command_stamps) a sample instant
that is not one of the plant's (the controller is not on the plant's /clock).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

from wmr_controller.common import topics
from wmr_controller.common.angles import yaw_quaternion
from wmr_controller.common.constants import NS
from wmr_controller.common.topics import read_command_label
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameters
from wmr_controller.runtime.lockstep import READY
from wmr_controller.runtime.tick_stats import COMMAND_AGE_LOG, ROUND_TRIP_LOG, LatencyStats
from wmr_sim.plant import UNNAMED, Lockstep, PlantSimulator, rival_publishers
from wmr_sim.plant_params import STATE_UNITS

STALL_WARNING = 1.0  # s of waiting for a sample's answers before the first "waiting for" note
START = "start"  # robot time may start now (watch_start)
TWO_SOURCES_S = 1.0  # s: commands from two sources within this are "at once"


class Sample(NamedTuple):  # a tuple: one is built at every sample
    """The robot at robot time ``t_ns``, as /odom, /clock and /joint_states carry it."""

    t_ns: int
    state: tuple  # x, y, theta, v, omega, phi_left, phi_right (Plant.values)
    orientation: tuple  # (x, y, z, w) of the yaw theta
    twist: tuple  # (vx, vy, wz) of the CG in base_link (DiffDriveModel.body_twist)


class Note(NamedTuple):
    """A warning for the node's ThrottledWarnings: its kind, text and cause."""

    kind: str
    text: str
    cause: str | None = None


class End(NamedTuple):
    """The run is over: ``result`` the robot time it ended at (None: it failed) and the
    report's lines, (level, text) with level ``info``, ``warning`` or ``error``."""

    result: int | None
    lines: tuple


@dataclass(frozen=True)
class StartGraph:
    """What the plant sees of the graph before t = 0."""

    nodes: frozenset  # node names on the graph
    odom_readers: int  # matched subscriptions of the plant's /odom
    commanders: int  # publishers of the command topic
    unread: tuple = ()  # what keeps the recorder from reading all the plant publishes
    odom_topic: str = topics.ODOM
    commands_topic: str = topics.WHEEL_COMMANDS


@dataclass(frozen=True)
class RivalGraph:
    """Who publishes on the plant's topics, each endpoint by its node's own name."""

    commands_topic: str
    commanders: tuple  # (namespace, node name) of each publisher of the commands
    publishers: dict  # topic the plant owns -> node names of its publishers
    owners: dict  # that topic -> the nodes that may publish it


def _counts(counts: dict) -> str:
    return ", ".join(f"{n} from {who}" for who, n in sorted(counts.items()))


class PlantLoop:
    """The plant's run: its simulator (``sim``), its lockstep handshake (``handshake``) and
    what it has done. ``values``: plant_sim's parameter values (wmr_sim/plant_params.py)."""

    def __init__(self, values: dict, clock_ns: Callable[[], int], wall_ns: Callable[[], int]):
        v = values
        self.mode = v["clock_mode"]
        self.period_ns = int(round(v["sample_period"] * NS))
        self.controller = v["lockstep.controller"]
        recorder = v["lockstep.recorder"]
        # a recording participant reads all we publish, matched, before t = 0 (nothing lost)
        self.readers = (recorder,) if recorder in v["lockstep.participants"] else ()
        self.sim = PlantSimulator(
            DiffDriveModel(robot_from_parameters(v)),
            RobotState(*(v[f"initial_state.{n}"] for n in STATE_UNITS)),
            v["integration_step"],
            v["command_timeout"],
        )
        self.handshake = Lockstep(
            self.controller,
            tuple(v["lockstep.participants"]),
            v["lockstep.timeout"],
            v["lockstep.start_timeout"],
            v["lockstep_settle"],
            # the recorder does not affect the result: it may lag (plant_params.RECORDER_LAG)
            lag={recorder: v["lockstep.recorder_lag"] * self.period_ns},
        )
        self.tick_period = {
            "fast": v["sample_period"] / v["real_time_factor"],
            "realtime": v["sample_period"],
        }.get(self.mode)  # s between ticks (fast: of wall time), None in lockstep
        self._clock_ns, self._wall_ns = clock_ns, wall_ns
        self.configure(v)
        self.created_s = wall_ns() / NS
        self.started = self.finished = False
        self.start_ns = 0
        self.failure: str | None = None
        self.exit_code = 0
        self.samples_published = 0
        # lockstep: an /odom's publication to the taking of the command answering it (rclpy's
        # EventsExecutor gives no message info, so not the command's source time: this round
        # trip bounds that latency from above); realtime: each stamped command's age, taken
        self.round_trip, self.command_age = LatencyStats(), LatencyStats()
        self.off_grid: dict[str, int] = {}  # source -> commands refused off the sample grid
        self._odom_sent_ns = 0
        self._sources: dict[str, float] = {}  # realtime, fast: source -> wall s last seen

    def configure(self, values: dict) -> None:
        """The parameters that may change while the plant runs."""
        self.duration_ns = int(round(values["duration"] * NS))
        self.command_stamps = values["command_stamps"]
        self.min_odom_subscribers = values["min_odom_subscribers"]

    def _wall(self) -> float:
        return self._wall_ns() / NS

    # ---- before t = 0 ---------------------------------------------------------------------
    def watch_start(self, graph: StartGraph) -> list:
        """[START] once robot time may start, [End] once it never will, else []."""
        now, need = self._wall(), self.min_odom_subscribers
        if self.mode != "lockstep":  # robot time does not wait for them later
            # on the graph is enough unless a recorder takes part: then it is enough for the
            # recorder only (it reads ours, matched), and the others say "ready" once it reads
            # what they write (nodes/lockstep.py StartAnnouncer)
            for name in self.handshake.not_ready():
                if name in graph.nodes and (not self.readers or name in self.readers):
                    self.handshake.participant_ready(name)
        matched = graph.odom_readers >= need and graph.commanders >= 1 and not graph.unread
        if self.handshake.start_due(now, matched):
            return [START]
        if not self.handshake.start_overdue(now):
            return []
        waiting = [*self.handshake.not_ready(), *graph.unread]
        if graph.odom_readers < need:
            waiting.append(
                f"{need} matched subscribers on {graph.odom_topic} ({graph.odom_readers} so far)"
            )
        if graph.commanders < 1:
            waiting.append(f"a publisher of {graph.commands_topic}")
        return [self.fail(f"{self.mode}: never got ready: {', '.join(waiting)} (start_timeout)")]

    def start(self) -> list:
        """Robot time starts: [the sample of t = 0]."""
        self.started = True
        if self.mode == "realtime":
            self.sim.time_ns = self._clock_ns()
        self.start_ns = self.sim.time_ns
        return self.sample()

    def start_text(self) -> str:
        return (
            f"robot time starts: {len(self.handshake.participants)} participants ready, "
            f"{self._wall() - self.created_s:.2f} s after start-up"
        )

    # ---- samples --------------------------------------------------------------------------
    def duration_reached(self) -> bool:
        d = self.duration_ns
        return d > 0 and self.sim.time_ns - self.start_ns >= d

    def sample(self) -> list:
        """[the Sample of now] (and, out of lockstep, [End] once the duration is reached)."""
        t_ns, state, last = self.sim.time_ns, self.sim.plant.values, self.duration_reached()
        if self.mode == "lockstep":  # after the last sample every participant is waited for
            self.handshake.published(t_ns, self._wall(), last)
        twist = self.sim.model.body_twist(state[3], state[4])
        self.samples_published += 1
        out = [Sample(t_ns, state, yaw_quaternion(state[2]), twist)]
        if last and self.mode != "lockstep":
            out.append(self.finish())
        return out

    def odom_sent(self) -> None:
        """The sample's /odom goes out now (the lockstep round trip starts)."""
        self._odom_sent_ns = self._wall_ns()

    def joints(self, sample: Sample) -> tuple:
        """(angles, rates, applied efforts) of the two wheels at the sample, for /joint_states."""
        _, _, _, v, omega, left, right = sample.state
        model = self.sim.model
        return (left, right), model.wheel_rates(v, omega), self.sim.applied_command(sample.t_ns)

    def tick(self) -> list:
        """The realtime or fast timer: advance (to the clock, or one period) and sample."""
        if self.finished:
            return []
        now = self._clock_ns() if self.mode == "realtime" else self.sim.time_ns + self.period_ns
        self.sim.advance_to(now)
        return self.sample()

    def step(self) -> list:
        """Lockstep: once the current sample is complete, the next one (or the End)."""
        if not self.started or self.finished or not self.handshake.complete():
            return []
        if self.duration_reached():
            return [self.finish()]
        self.sim.advance_to(self.sim.time_ns + self.period_ns)
        return self.sample()

    # ---- inputs ---------------------------------------------------------------------------
    def command(self, label: str, values) -> list:
        """A wheel-effort command with its label: taken or refused ([Note] saying why)."""
        if self.mode == "lockstep":
            return self._lockstep_command(label, values)
        if self.mode == "fast":
            now = self.sim.time_ns
        else:
            now = self._clock_ns()
            if self.started:
                self.sim.advance_to(now)  # the old command held up to this instant
            else:
                self.sim.time_ns = now  # robot time has not started: the robot does not move
        source, stamp_ns, period_ns = read_command_label(label)
        out = self._note_source(source)
        off = self._off_grid(source, stamp_ns, period_ns)
        if off:
            self.off_grid[source] = self.off_grid.get(source, 0) + 1
            return [*out, Note("off_grid_command", f"command refused: {off}", source)]
        if not self.command_stamps:
            stamp_ns = None
        reason = self.sim.set_command(values, now, source, stamp_ns)
        if reason is None:
            if stamp_ns is not None and self.mode == "realtime":
                self.command_age.add(stamp_ns, now)
        elif self.sim.check_command(values):
            out.append(Note("bad_command", f"command refused: {reason}"))
        else:  # late or out of order (PlantSimulator.check_stamp)
            out.append(Note("stale_command", f"command refused: {reason}", source))
        return out

    def _off_grid(self, source: str, stamp_ns: int | None, period_ns: int | None) -> str | None:
        """Why a labelled command is not on the plant's sample grid, or None."""
        own = self.period_ns / NS
        if period_ns is not None and period_ns != self.period_ns:
            return (
                f"{source} samples every {period_ns / NS:g} s, plant_sim every {own:g} s "
                "(sample_period): the loop has one sample period"
            )
        if (
            self.mode == "fast"
            and self.command_stamps
            and stamp_ns is not None
            and (stamp_ns - self.start_ns) % self.period_ns
        ):
            return (
                f"{source}'s sample instant t = {stamp_ns / NS:.9f} s is off plant_sim's sample "
                f"grid (every {own:g} s of its /clock): {source} is not on that clock"
            )
        return None

    def _note_source(self, source: str) -> list:
        """Realtime and fast take any publisher's command, as ros2_control does; two
        publishing at once is worth a warning (the last one wins each time)."""
        source = source or "an unlabelled publisher"
        now = self._wall()
        sources = self._sources
        others = [s for s, t in sources.items() if s != source and now - t < TWO_SOURCES_S]
        sources[source] = now
        if not others:
            return []
        return [
            Note(
                "two_command_sources",
                f"commands from {source} and {others[0]} at once: each overrides the other",
                "/".join(sorted((source, others[0]))),
            )
        ]

    def _lockstep_command(self, label: str, values) -> list:
        taken_ns = self._wall_ns()
        refused_from = self.handshake.command(label)
        if refused_from is not None:
            text = (
                f"lockstep: refused a command from {refused_from}: not {self.controller}'s "
                "answer to the current sample"
            )
            return [Note("foreign_command", text, refused_from)]
        self.round_trip.add(self._odom_sent_ns, taken_ns)
        out = []
        if self.sim.set_command(values, self.sim.time_ns):
            out.append(Note("bad_command", "command refused: malformed (zero torque)"))
            self.sim.drop_command()  # the controller answered, badly: this sample gets zero
        return out + self.step()

    def ack(self, kind: str, source: str, allowed_ns: int) -> list:
        """A participant's acknowledgement (nodes/lockstep.py): "ready" or "allow"."""
        if kind == READY:
            self.handshake.participant_ready(source, allowed_ns)
            return []
        self.handshake.acknowledged(source, allowed_ns)
        return self.step() if self.mode == "lockstep" else []

    # ---- the watch ------------------------------------------------------------------------
    def watch_run(self) -> list:
        """Lockstep after t = 0: a stalled sample is noted, then ends the run."""
        if self.mode != "lockstep" or not self.started or self.finished:
            return []
        stall = self.handshake.stall(self._wall())
        if stall and stall.final:
            return [self.fail(stall.text())]
        if stall and stall.waited > STALL_WARNING:
            return [Note("lockstep_stall", stall.text(), ",".join(stall.missing))]
        return []

    def owners(self, own: str, odom_topic: str, clock_topic: str | None) -> dict:
        """The topics only the plant publishes (and, in lockstep, the loop's reference, only
        its path publisher), each with the nodes that may."""
        allowed = {odom_topic: {own}}
        if clock_topic is not None:
            allowed[clock_topic] = {own}
        if self.mode == "lockstep":
            allowed[topics.DESIRED_TRAJECTORY] = set(self.handshake.allowing()) | {own}
        return allowed

    def judge_graph(self, graph: RivalGraph) -> list:
        """Another publisher of the commands is noted (lockstep refuses its commands); a
        rival on a topic the plant owns is noted, and ends a lockstep run: another run on the
        same ROS_DOMAIN_ID would corrupt this one."""
        lockstep = self.mode == "lockstep"
        others = sorted(
            {
                f"{ns.rstrip('/')}/{name}"
                for ns, name in graph.commanders
                if name not in (self.controller, UNNAMED)  # UNNAMED: see rival_publishers
            }
        )
        out = []
        if others:
            text = f"{graph.commands_topic} also has publishers {', '.join(others)}"
            out.append(
                Note(
                    "foreign_publishers",
                    text + " (refused in lockstep)" * lockstep,
                    ",".join(others),
                )
            )
        for topic, names in graph.publishers.items():
            rivals = rival_publishers(list(names), graph.owners[topic])
            if rivals and lockstep and not self.finished:
                return out + [
                    self.fail(
                        f"lockstep: {', '.join(rivals)} also publishes {topic}: another run on "
                        "this ROS_DOMAIN_ID would corrupt this one"
                    )
                ]
            if rivals:
                out.append(
                    Note("rival_publishers", f"{', '.join(rivals)} also publishes {topic}", topic)
                )
        controllers = sum(name == self.controller for _, name in graph.commanders)
        if lockstep and self.started and not self.finished and controllers > 1:
            out.append(
                self.fail(
                    f"lockstep: {controllers} nodes named {self.controller} publish commands: "
                    "a configuration error (one controller per loop)"
                )
            )
        return out

    # ---- the end --------------------------------------------------------------------------
    def finish(self) -> End:
        """The duration is reached: the End with what the run counted."""
        self.finished = True
        lines = [("info", f"finished at t = {(self.sim.time_ns - self.start_ns) / NS:.3f} s")]
        for kind, stats in ((ROUND_TRIP_LOG, self.round_trip), (COMMAND_AGE_LOG, self.command_age)):
            if stats.values_s:
                lines.append(("info", f"{kind} {stats.text()}"))
        if self.sim.stale:
            text = f"refused stamped commands, late or out of order: {_counts(self.sim.stale)}"
            lines.append(("warning", text))
        if self.off_grid:
            text = f"refused commands off the sample grid: {_counts(self.off_grid)}"
            lines.append(("warning", text))
        if self.handshake.refused:
            lines.append(
                ("warning", f"lockstep: refused commands: {_counts(self.handshake.refused)}")
            )
        return End(self.sim.time_ns, tuple(lines))

    def fail(self, reason: str) -> End:
        """The run cannot go on: exit code 3 and the reason."""
        self.failure, self.exit_code, self.finished = reason, 3, True
        return End(None, (("error", reason),))
