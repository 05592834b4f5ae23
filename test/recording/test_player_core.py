"""The player's pure core: which topics it plays, the AUTO wait, ros2 bag play's flags, its
exit policy (recording/player_plan.py, player_wait.py, player_args.py, playback.py)."""

import pytest

from wmr_controller.common.errors import ConfigError
from wmr_controller.recording import playback, player_args, player_plan, player_wait
from wmr_controller.recording.player_plan import BagTopic, TopicReport

BEST_EFFORT = "- history: keep_last\n  depth: 5\n  reliability: best_effort\n  durability: volatile"
LATCHED = "- history: keep_last\n  depth: 1\n  reliability: reliable\n  durability: transient_local"


def topic(name, count=3, encoding="cdr", installed=True, qos=""):
    return BagTopic(name, "std_msgs/msg/String", encoding, count, installed, qos)


def test_every_topic_with_messages_is_played_and_each_other_has_a_reason():
    topics = [
        topic("/a"),
        topic("/b", encoding="json"),
        topic("/c", installed=False),
        topic("/d", count=0),
        topic("/clock"),
    ]
    plan = player_plan.plan_topics(topics, set(), {"/a": "/a2"}, publish_clock=True)
    assert plan.played == {"/a": "/a2"}
    assert plan.skipped == {
        "/b": "message encoding 'json' cannot be published (only cdr)",
        "/c": "message type std_msgs/msg/String is not installed",
        "/d": "no message in the bag",
        "/clock": "publish_clock is set: the player publishes /clock itself",
    }
    assert player_plan.refusal(plan, set(), "bag") is None


def test_nothing_playable_or_a_requested_topic_missing_is_refused_in_one_line():
    wrong_format = [topic("/topic", encoding="wrong_format"), topic("/rosout", encoding="x")]
    plan = player_plan.plan_topics(wrong_format, set(), {}, False)
    line = player_plan.refusal(plan, set(), "wrong_rmw_test")
    assert line.startswith("wrong_rmw_test: nothing to play (/rosout: message encoding 'x'")
    assert "\n" not in line
    plan = player_plan.plan_topics([topic("/a"), topic("/b", installed=False)], {"/b", "/z"}, {}, 0)
    line = player_plan.refusal(plan, {"/b", "/z"}, "bag")
    assert line == (
        "bag: topics /b, /z cannot be played: /b: message type std_msgs/msg/String is not "
        "installed; /z: not in the bag"
    )
    playable = player_plan.plan_topics([topic("/a")], {"/a"}, {}, False)
    assert player_plan.refusal(playable, {"/a"}, "bag") is None


def test_offered_qos_follows_the_recorded_publishers():
    assert player_plan.offered_qos("", 5) == player_plan.OfferedQos(True, False, 1000)
    assert player_plan.offered_qos(BEST_EFFORT, 50_000) == player_plan.OfferedQos(
        False, False, 10_000
    )
    assert player_plan.offered_qos(LATCHED, 2000) == player_plan.OfferedQos(True, True, 2000)
    mixed = BEST_EFFORT + "\n" + LATCHED
    assert player_plan.offered_qos(mixed, 1) == player_plan.OfferedQos(True, False, 1000)


def test_exit_policy():
    acked = {"/a": TopicReport(3, 1, True)}
    assert player_plan.ending(acked, 30.0) == (0, None)
    code, line = player_plan.ending({**acked, "/b": TopicReport(3, 2, False)}, 1.5)
    assert code == player_plan.EXIT_NOT_ACKNOWLEDGED == 3
    assert line == (
        "player: played, but not acknowledged by every subscriber within 1.5 s (messages may "
        "be lost): /b"
    )
    lines = player_plan.report_lines({"/b": TopicReport(3, 2, False)}, 1.5)
    assert lines == [
        (False, "/b: published 3, 2 subscriptions matched, NOT all acknowledged in 1.5 s")
    ]


def match(topic, matched, *nodes):
    return player_wait.TopicMatch(topic, matched, tuple(nodes))


def test_auto_waits_for_somebody_then_for_what_the_graph_shows():
    auto = player_wait.WaitRequirement()
    assert auto.min_subscribers == player_wait.AUTO and auto.waits
    unmet = player_wait.unmet
    assert unmet(auto, [match("/topic", 0), match("/rosout", 0)]) == [player_wait.NOBODY]
    # a subscriber on /topic: /rosout, which nobody subscribes to, does not hold the start
    assert unmet(auto, [match("/topic", 0, "/listener"), match("/rosout", 0)]) == ["/topic has 0/1"]
    assert unmet(auto, [match("/topic", 1, "/listener"), match("/rosout", 0)]) == []
    assert unmet(auto, [match("/a", 1, "/l", "/m"), match("/b", 1, "/l")]) == ["/a has 1/2"]
    # given explicitly, the old meanings hold: N per played topic
    assert unmet(player_wait.WaitRequirement(1), [match("/a", 1), match("/b", 0)]) == ["/b has 0/1"]
    assert not player_wait.WaitRequirement(0).waits


def test_auto_plays_once_the_graph_stayed_the_same_for_the_settle_time():
    waiter = player_wait.Waiter(player_wait.WaitRequirement(), settle_s=0.5)
    one = [match("/a", 1, "/l"), match("/b", 0)]
    assert waiter.missing(one, 10.0) == ["the graph's subscriptions are still changing"]
    assert waiter.missing(one, 10.4) == ["the graph's subscriptions are still changing"]
    # the same subscriber's second subscription shows up: unmatched, and the clock restarts
    two = [match("/a", 1, "/l"), match("/b", 0, "/l")]
    assert waiter.missing(two, 10.45) == ["/b has 0/1"]
    two_matched = [match("/a", 1, "/l"), match("/b", 1, "/l")]
    assert waiter.missing(two_matched, 10.9) == ["the graph's subscriptions are still changing"]
    assert waiter.missing(two_matched, 10.96) == []
    counted = player_wait.Waiter(player_wait.WaitRequirement(1))
    assert counted.missing([match("/a", 1)], 0.0) == []  # N given: no settling


def test_a_timed_out_wait_names_the_parameter_to_change():
    assert "wait_for_subscribers:=0" in player_wait.timeout_hint(player_wait.WaitRequirement())
    named = player_wait.WaitRequirement(0, ("ct_controller",))
    assert "wait_for_nodes" in player_wait.timeout_hint(named)


@pytest.mark.parametrize(
    "own, params",
    [
        (["bag_run1"], ["-p", "bag:='bag_run1'"]),
        (["my bag's", "--rate", "2"], ["-p", "bag:='my bag''s'", "-p", "rate:=2.0"]),
        (["b", "-r", "0.5", "--topics", "/odom", "/clock"],
         ["-p", "bag:='b'", "-p", "rate:=0.5", "-p", "topics:=['/odom', '/clock']"]),
        (["b", "--remap", "/a:=/b"], ["-p", "bag:='b'", "-p", "remap:=['/a:=/b']"]),
        (["--rate=3", "b"], ["-p", "bag:='b'", "-p", "rate:=3.0"]),
        (["b", "--clock"], ["-p", "bag:='b'", "-p", "publish_clock:=true"]),
        (["b", "--clock", "50", "-d", "1"],
         ["-p", "bag:='b'", "-p", "publish_clock:=true", "-p", "clock_frequency:=50.0",
          "-p", "start_delay:=1.0"]),
        ([], []),
    ],
)  # fmt: skip
def test_ros2_bag_play_flags_become_parameters(own, params):
    assert player_args.to_ros_args(own) == params


@pytest.mark.parametrize(
    "own, message",
    [
        (["b", "--loop"], "--loop: the player plays a bag once (there is no loop parameter)"),
        (["b", "-l"], "-l: the player plays a bag once"),
        (["b", "--start-paused"], "--start-paused: the player cannot pause"),
        (["b", "--rate", "fast"], "--rate: expected a number, got 'fast'"),
        (["b", "--rate"], "--rate needs a value (the parameter rate)"),
        (["b", "--qos-profile-overrides-path", "f"], "--qos-profile-overrides-path: not an option"),
        (["a", "b"], "b: one bag only"),
    ],
)
def test_ros2_bag_play_flags_without_an_equivalent_are_refused(own, message):
    with pytest.raises(ConfigError, match="^" + message.replace("(", r"\(").replace(")", r"\)")):
        player_args.to_ros_args(own)


def test_clock_ticks_come_before_the_messages_they_stamp():
    class M:
        def __init__(self, t):
            self.log_time_ns = t

    ticks = list(playback.with_clock_ticks([M(0), M(5), M(10), M(25)], 10))
    kinds = [(type(x).__name__, x.log_time_ns) for x in ticks]
    assert kinds == [
        ("ClockTick", 0), ("M", 0), ("M", 5), ("ClockTick", 10), ("M", 10),
        ("ClockTick", 25), ("M", 25),
    ]  # fmt: skip
