"""The plant's side of the lockstep handshake (wmr_sim/plant.py, ``Lockstep``), without ROS:
who holds robot time back at each sample, the recorder's bounded lag, the last sample."""

import pytest

from wmr_controller.common.topics import command_label
from wmr_controller.runtime.lockstep import AckThrottle
from wmr_sim.plant import UNNAMED, Lockstep, rival_publishers

T = 20_000_000  # ns, the sample period
PARTICIPANTS = ("ct_controller", "path_publisher", "recorder")


def handshake(lag_samples: int = 0) -> Lockstep:
    ls = Lockstep("ct_controller", PARTICIPANTS, timeout=3.0, start_timeout=30.0)
    ls.lag = {"recorder": lag_samples * T}
    for name in PARTICIPANTS:
        ls.participant_ready(name, -1 if name == "path_publisher" else 0)
    return ls


def run(ls: Lockstep, samples: int, recorder_acks: bool, last: int | None = None) -> int:
    """Drive the loop as the plant does: publish t_k, the controller and the path publisher
    answer it, the recorder acks it when ``recorder_acks``; the number of samples that were
    complete (robot time advanced past them) before one was held back."""
    for k in range(samples):
        t = k * T
        ls.published(t, wall_now=float(k), last=k == last)
        assert ls.command(command_label("ct_controller", t)) is None
        ls.acknowledged("path_publisher", t)
        if recorder_acks:
            ls.acknowledged("recorder", t)
        if not ls.complete():
            return k
    return samples


def test_without_lag_every_participant_holds_every_sample():
    ls = handshake(0)
    # the recorder acked t = 0 when it said ready: t_0 passes, t_1 waits for it
    assert run(ls, 10, recorder_acks=False) == 1
    assert ls.missing() == ("recorder",)
    ls.acknowledged("recorder", T)
    assert ls.complete()


@pytest.mark.parametrize("lag", [1, 5, 37])
def test_a_silent_recorder_is_run_ahead_of_by_exactly_its_lag(lag):
    ls = handshake(lag)
    # allowed through 0 at ready: t_k passes while k T - lag T <= 0
    assert run(ls, 10 * lag + 10, recorder_acks=False) == lag + 1
    assert ls.missing() == ("recorder",)
    assert ls.stall(wall_now=lag + 1 + 2.9) is not None  # waiting, not yet past the timeout
    assert not ls.stall(wall_now=lag + 1 + 2.9).final
    stall = ls.stall(wall_now=lag + 1 + 3.1)
    assert stall.final and stall.missing == ("recorder",) and stall.t_ns == (lag + 1) * T
    assert "recorder" in stall.text() and f"t = {(lag + 1) * T / 1e9:.3f} s" in stall.text()
    # the window's edge: finished through t_1 lets t_(lag+1) pass
    ls.acknowledged("recorder", T - 1)
    assert not ls.complete()
    ls.acknowledged("recorder", T)
    assert ls.complete()


def test_the_lag_is_the_recorders_only():
    ls = handshake(50)
    ls.published(0, 0.0)
    ls.command(command_label("ct_controller", 0))
    assert ls.missing() == ("path_publisher",)  # not even t = 0 before its /odom is handled
    ls.acknowledged("path_publisher", 0)
    assert ls.complete()
    ls.published(T, 1.0)
    ls.acknowledged("path_publisher", T)
    assert ls.missing() == ("ct_controller",)  # the controller's answer is always waited for


def test_the_last_sample_waits_for_the_recorder_through_it():
    ls = handshake(100)
    assert run(ls, 20, recorder_acks=False) == 20  # well inside the lag
    ls.published(20 * T, 20.0, last=True)
    ls.command(command_label("ct_controller", 20 * T))
    ls.acknowledged("path_publisher", 20 * T)
    assert ls.missing() == ("recorder",)
    ls.acknowledged("recorder", 19 * T)
    assert not ls.complete()
    ls.acknowledged("recorder", 20 * T)
    assert ls.complete()


def test_a_recorder_that_keeps_up_never_holds_robot_time():
    ls = handshake(3)
    assert run(ls, 200, recorder_acks=True, last=199) == 200


def test_acknowledgements_are_throttled_never_late_and_the_last_is_sent():
    """The recorder's AckThrottle: sends at most one per period, holds the newest in between,
    and the flush every period sends it: the plant sees each held robot time at most one
    period late, and the last one whatever happens after it."""
    period = 0.01
    throttle = AckThrottle(period)
    sent = []  # (wall, t_ns)
    wall, next_flush = 0.0, period
    for k in range(500):  # a sample every 0.7 ms of wall time, flush timer every period
        wall = k * 0.0007
        while next_flush <= wall:
            t = throttle.flush(next_flush)
            if t is not None:
                sent.append((next_flush, t))
            next_flush += period
        t = throttle.offer(k * T, wall)
        if t is not None:
            sent.append((wall, t))
    t = throttle.flush(next_flush)  # the flush after the last sample
    if t is not None:
        sent.append((next_flush, t))
    stamps = [t for _, t in sent]
    assert stamps == sorted(set(stamps)) and stamps[-1] == 499 * T  # in order, the last one too
    assert len(sent) <= 500 * 0.0007 / period * 2 + 2  # one per period, and a flush per period
    assert len(sent) >= 500 * 0.0007 / period  # but not fewer than one per period
    # every sample's robot time is covered by an ack sent within one period of the wall time
    # it was offered at
    for k in range(500):
        first = next(w for w, t in sent if t >= k * T)
        assert first - k * 0.0007 <= period + 1e-12


def test_a_zero_ack_period_sends_every_offer():
    throttle = AckThrottle(0.0)
    assert [throttle.offer(k * T, 0.0) for k in range(5)] == [k * T for k in range(5)]
    assert throttle.flush(0.0) is None


def test_complete_is_exactly_nothing_missing_in_any_order_of_events():
    """complete() (the fast check asked at every command and ack) equals ``not missing()``
    over random events: samples (some last), commands of any sample and source, acks."""
    import random  # noqa: PLC0415

    rng = random.Random(4)
    for lag in (0, 3):
        ls = handshake(lag)
        assert not ls.complete() and ls.current_ns is None
        for _ in range(3000):
            k = rng.randrange(40)
            event = rng.randrange(4)
            if event == 0:
                ls.published(k * T, wall_now=0.0, last=rng.random() < 0.1)
            elif event == 1:
                ls.command(command_label(rng.choice(("ct_controller", "other")), k * T))
            else:
                ls.acknowledged(rng.choice(PARTICIPANTS[1:]), k * T)
            assert ls.complete() == (ls.current_ns is not None and not ls.missing())


def test_a_rival_is_a_named_node_beside_the_owners_and_an_unnamed_endpoint_waits():
    owners = {"plant_sim", "path_publisher"}
    assert rival_publishers(["plant_sim", "path_publisher"], owners) == []
    # rmw names an endpoint's node only once that participant's node list has arrived
    assert rival_publishers(["plant_sim", UNNAMED, UNNAMED], owners) == []
    assert rival_publishers(["teleop", UNNAMED, "plant_sim", "teleop", "nav"], owners) == [
        "nav",
        "teleop",
    ]
    # another run's node of an owner's name: each owner publishes the topic once
    assert rival_publishers(["plant_sim", "path_publisher", "plant_sim"], owners) == [
        "another plant_sim"
    ]
    assert rival_publishers(["nav", "plant_sim", "nav", "plant_sim"], {"plant_sim"}) == [
        "another plant_sim",
        "nav",
    ]


def test_a_participant_not_ready_says_why_once_after_a_while():
    """Before t = 0 a node that is not ready says what it waits for once, NOT_READY_NOTE_S
    after it began waiting (with the wait's length and the latest reason), never again, and
    never once robot time has started."""
    from wmr_controller.runtime.lockstep import NOT_READY_NOTE_S, Participant  # noqa: PLC0415

    p = Participant("path_publisher", silence_timeout=6.0)
    assert p.not_ready(100.0, "a") is None
    assert p.not_ready(100.0 + NOT_READY_NOTE_S - 0.01, "a") is None
    note = p.not_ready(100.0 + NOT_READY_NOTE_S + 0.5, "node recorder subscribes to none")
    assert note == (
        f"not ready for t = 0 after {NOT_READY_NOTE_S + 0.5:.1f} s: "
        "node recorder subscribes to none"
    )
    assert p.not_ready(200.0, "b") is None  # once
    late = Participant("ct_controller", silence_timeout=6.0)
    late.not_ready(0.0, "a")
    late.sample(0, 1.0)  # robot time started: nothing to say
    assert late.not_ready(100.0, "a") is None
