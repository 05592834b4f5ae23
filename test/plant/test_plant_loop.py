"""plant_sim's decisions without ROS (wmr_sim/plant_loop.py, ``PlantLoop``), on plain data and
a hand-driven clock: when robot time starts and when it never will, the clock modes' steps
against a PlantSimulator driven by hand, the lockstep handshake's effect on the steps, the
rival-publisher policy, the sample grid, the report."""

import math

import pytest

from wmr_controller.common.constants import NS
from wmr_controller.common.topics import command_label
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameters
from wmr_sim.plant import UNNAMED, PlantSimulator
from wmr_sim.plant_loop import STALL_WARNING, START, End, Note, PlantLoop, RivalGraph, StartGraph
from wmr_sim.plant_params import plant_spec

T = 20_000_000  # ns
PARTICIPANTS = ["ct_controller", "path_publisher"]


class Clocks:
    """The node's clock and the wall clock, both set by hand [ns]."""

    def __init__(self):
        self.ros, self.wall = 5 * NS, 0

    def wall_s(self, seconds: float) -> None:
        self.wall = int(round(seconds * NS))


def loop(mode="lockstep", **values) -> tuple[PlantLoop, Clocks]:
    v = plant_spec().defaults()
    v.update(clock_mode=mode, **{"lockstep.participants": PARTICIPANTS})
    v.update({k.replace("__", "."): x for k, x in values.items()})
    clocks = Clocks()
    return PlantLoop(plant_spec().validate(v), lambda: clocks.ros, lambda: clocks.wall), clocks


def graph(nodes=(), odom_readers=1, commanders=1, unread=()) -> StartGraph:
    return StartGraph(frozenset(nodes), odom_readers, commanders, tuple(unread))


def started(mode="lockstep", **values) -> tuple[PlantLoop, Clocks]:
    p, clocks = loop(mode, lockstep_settle=0.0, **values)
    for name in PARTICIPANTS:
        p.ack("ready", name, -1 if name == "path_publisher" else 0)
    assert p.watch_start(graph(PARTICIPANTS)) == [START]
    (sample,) = p.start()
    assert sample.t_ns == p.start_ns
    return p, clocks


def twin(p: PlantLoop) -> PlantSimulator:
    """A second simulator of the same robot and start, driven by hand."""
    v = plant_spec().defaults()
    return PlantSimulator(DiffDriveModel(robot_from_parameters(v)), RobotState(), 0.001, 0.5)


# ---- before t = 0 ---------------------------------------------------------------------------
def test_lockstep_starts_once_everyone_is_ready_and_matched_then_settled():
    p, clocks = loop("lockstep", lockstep_settle=0.3)
    assert p.watch_start(graph(PARTICIPANTS)) == []  # on the graph is not ready in lockstep
    p.ack("ready", "ct_controller", 0)
    p.ack("ready", "path_publisher", -1)
    clocks.wall_s(1.0)
    assert p.watch_start(graph(odom_readers=0)) == []  # /odom not matched yet
    clocks.wall_s(1.1)
    assert p.watch_start(graph()) == []  # all ready and matched: the settle starts
    clocks.wall_s(1.39)
    assert p.watch_start(graph()) == []
    clocks.wall_s(1.41)
    assert p.watch_start(graph()) == [START] and not p.started
    (sample,) = p.start()
    assert p.started and sample.t_ns == 0 and p.samples_published == 1
    assert p.handshake.current_ns == 0  # its answers are awaited


def test_a_start_that_never_comes_ends_naming_what_it_waited_for():
    p, clocks = loop("lockstep", lockstep__start_timeout=2.0, min_odom_subscribers=2)
    p.ack("ready", "path_publisher", -1)
    assert (
        p.watch_start(graph(odom_readers=1, commanders=0, unread=["recorder: no subscription"]))
        == []
    )
    clocks.wall_s(2.01)
    (end,) = p.watch_start(
        graph(odom_readers=1, commanders=0, unread=["recorder: no subscription"])
    )
    assert isinstance(end, End) and end.result is None and p.finished and p.exit_code == 3
    assert p.failure == (
        "lockstep: never got ready: ct_controller, recorder: no subscription, 2 matched "
        "subscribers on /odom (1 so far), a publisher of /wheel_effort_controller/commands "
        "(start_timeout)"
    )
    assert end.lines == (("error", p.failure),)


@pytest.mark.parametrize("mode", ["realtime", "fast"])
def test_realtime_and_fast_take_a_participant_on_the_graph_as_ready(mode):
    p, _ = loop(mode, lockstep_settle=0.0)
    assert p.watch_start(graph(["ct_controller"])) == []
    assert p.handshake.not_ready() == ("path_publisher",)
    assert p.watch_start(graph(PARTICIPANTS)) == [START]


def test_with_a_recorder_only_the_recorder_is_ready_by_being_on_the_graph():
    """The others say "ready" once the recorder reads what they write (StartAnnouncer)."""
    p, _ = loop("realtime", lockstep_settle=0.0, lockstep__participants=[*PARTICIPANTS, "recorder"])
    assert p.readers == ("recorder",)
    assert p.watch_start(graph([*PARTICIPANTS, "recorder"])) == []
    assert p.handshake.not_ready() == tuple(PARTICIPANTS)
    for name in PARTICIPANTS:
        p.ack("ready", name, 0)
    assert p.watch_start(graph([*PARTICIPANTS, "recorder"])) == [START]


# ---- the clock modes --------------------------------------------------------------------------
def test_fast_advances_one_sample_period_per_tick_whatever_the_clock():
    p, clocks = started("fast", duration=0.1)
    hand = twin(p)
    assert p.tick_period == pytest.approx(0.02 / 10.0)  # real_time_factor 10: wall s per tick
    assert p.command(command_label("ct_controller", 0, T), [1.0, -1.0]) == []
    hand.set_command([1.0, -1.0], 0)
    out = []
    for k in range(1, 6):
        clocks.ros += 123_456_789  # the node's clock plays no part
        out = p.tick()
        hand.advance_to(k * T)
        assert out[0].t_ns == k * T and out[0].state == hand.plant.values
    # the duration (0.1 s = 5 samples) is reached at the fifth: its sample, then the End
    assert isinstance(out[-1], End) and out[-1].result == 5 * T and p.finished
    assert out[-1].lines[0] == ("info", "finished at t = 0.100 s")
    assert p.tick() == [] and p.samples_published == 6


def test_realtime_advances_to_the_clock_and_a_command_acts_from_its_arrival():
    p, clocks = started("realtime")
    hand = twin(p)
    t0 = p.start_ns
    assert t0 == 5 * NS  # the node's clock at the start
    hand.time_ns = t0
    clocks.ros = t0 + 7_000_000  # a command 7 ms in: the robot goes there under the old one
    assert p.command(command_label("ct_controller", t0 + 6_000_000, T), [2.0, 2.0]) == []
    hand.advance_to(t0 + 7_000_000)
    hand.set_command([2.0, 2.0], t0 + 7_000_000)
    clocks.ros = t0 + 21_000_000  # a late tick: to the clock, not to k T
    (sample,) = p.tick()
    hand.advance_to(t0 + 21_000_000)
    assert sample.t_ns == t0 + 21_000_000 and sample.state == hand.plant.values
    assert p.command_age.values_s == [0.001]  # its stamp to its taking


def test_lockstep_advances_only_once_the_sample_is_complete():
    p, _ = started("lockstep", duration=0.04)
    assert p.step() == []  # t = 0: no answer yet
    assert p.command(command_label("ct_controller", 0, T), [1.0, 1.0]) == []  # path_publisher?
    (sample,) = p.ack("allow", "path_publisher", 0)
    assert sample.t_ns == T and p.sim.command == (1.0, 1.0)
    # an answer to another sample, or another source's: refused, counted, nothing moves
    (note,) = p.command(command_label("ct_controller", 0, T), [5.0, 5.0])
    assert note.kind == "foreign_command" and "not ct_controller's answer" in note.text
    (note,) = p.command("teleop@20000000", [5.0, 5.0])
    assert note.cause == "teleop" and p.handshake.refused == {"ct_controller": 1, "teleop": 1}
    p.ack("allow", "path_publisher", T)
    (note, sample) = p.command(command_label("ct_controller", T, T), [math.nan, 0.0])
    assert note.kind == "bad_command" and sample.t_ns == 2 * T  # this sample got zero torque
    assert p.sim.timed_out(p.sim.time_ns)
    # t = 0.04 s is the last sample: answered, it ends the run
    p.ack("allow", "path_publisher", 2 * T)
    (end,) = p.command(command_label("ct_controller", 2 * T, T), [0.0, 0.0])
    assert isinstance(end, End) and end.result == 2 * T
    assert (
        "warning",
        "lockstep: refused commands: 1 from ct_controller, 1 from teleop",
    ) in end.lines
    assert len(p.round_trip.values_s) == 3  # one per answer taken


def test_a_stalled_lockstep_sample_is_noted_then_ends_the_run():
    p, clocks = started("lockstep", lockstep__timeout=3.0)
    clocks.wall_s(STALL_WARNING - 0.01)
    assert p.watch_run() == []
    clocks.wall_s(STALL_WARNING + 0.01)
    (note,) = p.watch_run()
    assert note.kind == "lockstep_stall" and note.cause == "ct_controller,path_publisher"
    clocks.wall_s(3.01)
    (end,) = p.watch_run()
    assert end.result is None and p.exit_code == 3
    assert (
        p.failure
        == "lockstep: no answer from ct_controller, path_publisher for 3.0 s at t = 0.000 s"
    )
    assert p.watch_run() == []  # once


# ---- commands in realtime and fast ------------------------------------------------------------
def test_a_command_with_another_sample_period_is_refused_naming_both():
    p, clocks = started("realtime")
    (note,) = p.command(command_label("ct_controller", clocks.ros, 2 * T), [1.0, 1.0])
    assert note.kind == "off_grid_command" and note.cause == "ct_controller"
    assert note.text == (
        "command refused: ct_controller samples every 0.04 s, plant_sim every 0.02 s "
        "(sample_period): the loop has one sample period"
    )
    assert p.sim.accepted == 0 and p.off_grid == {"ct_controller": 1}
    assert p.command(command_label("ct_controller", clocks.ros, T), [1.0, 1.0]) == []
    assert p.command(f"teleop@{clocks.ros + 1}", [1.0, 1.0])[0].kind == "two_command_sources"
    assert p.sim.accepted == 2  # an unperiodic label: not judged by its period


@pytest.mark.parametrize("command_stamps", [True, False])
def test_fast_refuses_a_sample_instant_off_its_grid(command_stamps):
    """In fast the controller samples the plant's own /clock: each of its instants is one
    of the plant's k T; another is a controller on another clock (unless command_stamps is
    off: clocks not the plant's)."""
    p, _ = started("fast", command_stamps=command_stamps)
    p.tick()
    off = p.command(command_label("ct_controller", T + 1, T), [1.0, 1.0])
    assert bool(off) == command_stamps
    if command_stamps:
        assert "t = 0.020000001 s is off plant_sim's sample grid" in off[0].text
    assert p.command(command_label("ct_controller", 2 * T, T), [1.0, 1.0]) == []


def test_the_report_counts_what_was_refused():
    p, clocks = started("realtime", duration=0.02)
    p.command(command_label("ct_controller", clocks.ros, 3 * T), [1.0, 1.0])
    p.command(command_label("ct_controller", clocks.ros - NS, T), [1.0, 1.0])  # late
    clocks.ros += T
    (_, end) = p.tick()
    assert end.lines[1:] == (
        ("warning", "refused stamped commands, late or out of order: 1 from ct_controller"),
        ("warning", "refused commands off the sample grid: 1 from ct_controller"),
    )


# ---- the graph --------------------------------------------------------------------------------
def rivals(p, commanders=(), odom=("plant_sim",), trajectory=("path_publisher",)) -> RivalGraph:
    owners = p.owners("plant_sim", "/odom", "/clock" if p.mode != "realtime" else None)
    publishers = {"/odom": odom, "/clock": ("plant_sim",), "/desired_trajectory": trajectory}
    return RivalGraph(
        "/wheel_effort_controller/commands",
        tuple(commanders),
        {t: publishers[t] for t in owners},
        owners,
    )


def test_a_foreign_command_publisher_is_noted_and_a_rival_plant_ends_a_lockstep_run():
    p, _ = started("lockstep")
    commanders = [("/", "ct_controller"), ("/", UNNAMED), ("/robot2", "teleop")]
    (note,) = p.judge_graph(rivals(p, commanders))
    assert note == Note(
        "foreign_publishers",
        "/wheel_effort_controller/commands also has publishers /robot2/teleop (refused in "
        "lockstep)",
        "/robot2/teleop",
    )
    assert not p.finished
    (end,) = p.judge_graph(rivals(p, trajectory=("path_publisher", "path_publisher")))
    assert p.failure == (
        "lockstep: another path_publisher also publishes /desired_trajectory: another run on "
        "this ROS_DOMAIN_ID would corrupt this one"
    )


def test_out_of_lockstep_a_rival_is_only_noted():
    p, _ = started("realtime")
    (note,) = p.judge_graph(rivals(p, odom=("plant_sim", "plant_sim", UNNAMED)))
    assert note == Note("rival_publishers", "another plant_sim also publishes /odom", "/odom")
    assert "/desired_trajectory" not in p.owners("plant_sim", "/odom", None)
    assert not p.finished


def test_two_controllers_of_one_name_end_a_started_lockstep_run():
    p, _ = loop("lockstep")
    two = [("/", "ct_controller"), ("/", "ct_controller")]
    assert p.judge_graph(rivals(p, two)) == []  # before t = 0: not yet
    p, _ = started("lockstep")
    (end,) = p.judge_graph(rivals(p, two))
    assert "2 nodes named ct_controller publish commands" in p.failure and end.result is None
