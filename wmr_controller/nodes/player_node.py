"""``player``: replay a bag's raw messages to their topics on the recorded schedule.

Run: ``player BAG --rate 2.0`` or ``player --ros-args -p bag:=BAG -p rate:=2.0``. What it
plays, with what QoS and how it ends is decided in ``recording/player_plan.py``; when it
starts in ``recording/player_wait.py`` (by default: once the subscribers the graph shows are
matched); the schedule in ``recording/playback.py``. This node wires them to rclpy.
"""

import sys
import time

from rclpy.duration import Duration
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from wmr_controller.common.constants import NS
from wmr_controller.common.errors import ConfigError
from wmr_controller.nodes.main import one_line, run_node, wants_help
from wmr_controller.nodes.messages import message_class
from wmr_controller.nodes.qos import graph_subscribers, profile, topic_match
from wmr_controller.nodes.ros_args import refuse_unknown
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.recording import playback, player_args, player_plan, player_wait
from wmr_controller.recording.bag_reader import BagReader, BagReadError
from wmr_controller.runtime.recording_params import player_spec

WAIT_POLL_S = 0.02  # graph and match counts are sampled this often while waiting
_CLOCK = "/clock (publish_clock)"  # key of the player's own /clock in per-topic tables


def _installed(type_name: str) -> bool:
    try:
        return bool(type_name) and message_class(type_name) is not None
    except LookupError:  # UnknownMessageTypeError: not a 'package/msg/Type' name
        return False


class PlayerNode(Node):
    """Creates one publisher per played topic, then ``run()`` plays the bag."""

    spec = staticmethod(player_spec)

    def __init__(self, **node_kwargs):
        super().__init__("player", **node_kwargs)
        self.params = DeclaredParameters(self, player_spec())
        refuse_unknown(self, node_kwargs.get("parameter_overrides", ()))
        v = self.params.values
        self.bag_path = v["bag"]
        self.rate = 0.0 if v["fast"] else v["rate"]
        self.clock_period_ns = int(NS / v["clock_frequency"])
        self.wait_timeout_s, self.ack_timeout_s = v["wait_timeout"], v["ack_timeout"]
        self.start_delay_s, self.realtime_priority = v["start_delay"], v["realtime_priority"]
        self.exit_code = player_plan.EXIT_PLAYED
        try:
            remaps = playback.parse_remaps(e for e in v["remap"] if e)
        except ValueError as exc:
            raise ConfigError(f"remap: {exc}") from None
        self.wait = player_wait.WaitRequirement(
            v["wait_for_subscribers"], player_wait.parse_node_names(v["wait_for_nodes"])
        )
        if not self.bag_path:
            raise BagReadError("parameter 'bag' (bag folder or .mcap file) is required")
        self.reader = BagReader(self.bag_path, on_warning=self.get_logger().warning)
        damage: list[str] = []  # a bag with not one readable message is an error, said once
        self.reader.on_warning, say = damage.append, self.reader.on_warning
        try:
            first = next(iter(self.reader), None)
        finally:
            self.reader.on_warning = say
        if first is None:
            self.reader.close()
            raise BagReadError(damage[0] if damage else f"{self.bag_path}: no message to play")
        self.stats = playback.TimingStats()
        self.stop_requested = False
        self.wait_failure: str | None = None  # why the player did not start, if it did not
        self.published_by_topic: dict[str, int] = {}  # bag topic -> messages published
        self.report: dict[str, dict] = {}  # published topic -> player_plan.TopicReport fields
        only = {t for t in v["topics"] if t}
        self.plan = self._create_publishers(only, remaps, v["publish_clock"])
        self.skipped_topics = self.plan.skipped
        problem = player_plan.refusal(self.plan, only, self.bag_path)
        if problem:
            self.reader.close()
            raise BagReadError(problem)
        self._clock_publisher = None
        if v["publish_clock"]:
            self._clock_publisher = self.create_publisher(Clock, "/clock", 10)

    def _create_publishers(self, only, remaps, publish_clock) -> player_plan.TopicPlan:
        topics = self.reader.topics()
        plan = player_plan.plan_topics(
            [
                player_plan.BagTopic(
                    name, info.type_name, info.message_encoding, info.message_count,
                    _installed(info.type_name), info.metadata.get("offered_qos_profiles", ""),
                )
                for name, info in topics.items()
            ],
            only, remaps, publish_clock,
        )  # fmt: skip
        self.publishers_by_topic: dict[str, object] = {}
        for topic, target in list(plan.played.items()):
            info = topics[topic]
            qos = player_plan.offered_qos(
                info.metadata.get("offered_qos_profiles", ""), info.message_count
            )
            try:
                self.publishers_by_topic[topic] = self.create_publisher(
                    message_class(info.type_name),
                    target,
                    profile(qos.reliable, qos.latched, qos.depth),
                )
            except (InvalidTopicNameException, RuntimeError) as exc:  # a hostile name
                plan.skip(topic, f"cannot publish on {target!r}: {one_line(exc)}")
        for topic, reason in plan.skipped.items():
            self.get_logger().warning(f"skipping {topic!r}: {reason}")
        return plan

    def _played_publishers(self) -> dict[str, object]:
        """Bag topic (or _CLOCK) -> publisher, for every played topic."""
        played = dict(self.publishers_by_topic)
        if self._clock_publisher is not None and played:
            played[_CLOCK] = self._clock_publisher
        return played

    def topic_matches(self) -> list[player_wait.TopicMatch]:
        """The match state of every played topic, as ``player_wait`` wants it."""
        return [topic_match(self, publisher) for publisher in self._played_publishers().values()]

    def wait_for_subscribers(self) -> bool:
        """Block until ``self.wait`` is met (True), or until ``wait_timeout`` passed or a stop
        was requested (False, ``wait_failure`` says what was missing)."""
        if not self.wait.waits:
            return True
        waiter = player_wait.Waiter(self.wait)
        start = time.monotonic()
        while True:
            matches = self.topic_matches()
            missing = waiter.missing(matches, time.monotonic())
            if not missing:
                self.get_logger().info(
                    f"subscribers matched after {time.monotonic() - start:.2f} s: playing"
                )
                return True
            stopped = self.stop_requested or self._stopping()
            if stopped or time.monotonic() - start >= self.wait_timeout_s:
                self.wait_failure = self._wait_failure(stopped, missing, matches)
                return False
            time.sleep(WAIT_POLL_S)

    def _wait_failure(self, stopped: bool, missing, matches) -> str:
        why = "stopped" if stopped else f"none within {self.wait_timeout_s} s"
        publishers = self._played_publishers().values()
        notes = [  # the played topics short of matched subscriptions, as remapped
            player_wait.graph_note(m.topic, m.matched, *graph_subscribers(self, publisher))
            for publisher, m in zip(publishers, matches, strict=True)
            if m.matched < max(1, self.wait.min_subscribers, len(m.subscriber_nodes))
        ]
        text = f"not played, subscribers missing ({why}): " + "; ".join(missing)
        return text + (f" [{'; '.join(notes)}]" if notes else "")

    def _playable(self):
        played = (m for m in self.reader if m.topic in self.publishers_by_topic)
        if self._clock_publisher is None:
            return played
        return playback.with_clock_ticks(played, self.clock_period_ns)

    def _publish(self, message) -> None:
        if isinstance(message, playback.ClockTick):
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(message.log_time_ns, NS)
            self._clock_publisher.publish(clock)
            topic = _CLOCK
        else:
            topic = message.topic
            self.publishers_by_topic[topic].publish(message.data)
        self.published_by_topic[topic] = self.published_by_topic.get(topic, 0) + 1

    def run(self, should_stop=lambda: False) -> playback.TimingStats:
        """Wait for subscribers, then play the whole bag (blocking); returns the timing
        statistics and sets ``exit_code`` (recording/player_plan.py)."""
        try:
            return self._run(should_stop)
        finally:
            self.reader.close()

    def _run(self, should_stop) -> playback.TimingStats:
        playback.reduce_timer_slack()
        stop = self._stopping = lambda: self.stop_requested or should_stop()  # noqa: E731
        if not self.wait_for_subscribers():
            hint = "" if self._stopping() else f"; {player_wait.timeout_hint(self.wait)}"
            print(f"player: {self.wait_failure}{hint}", file=sys.stderr)
            self.exit_code = player_plan.EXIT_NOT_PLAYED
            return self.stats
        if self.start_delay_s > 0:
            playback.wait_until(
                time.perf_counter_ns() + int(self.start_delay_s * NS), should_stop=stop
            )
        played = self._played_publishers()
        matched = {topic: p.get_subscription_count() for topic, p in played.items()}
        with playback.RealtimePriority(self.realtime_priority) as priority:
            if priority.error:
                self.get_logger().warning(f"realtime_priority not applied: {priority.error}")
            self.stats = playback.play(self._playable(), self._publish, self.rate, should_stop=stop)
        deadline = time.monotonic() + self.ack_timeout_s  # shared by all topics
        reports = {}
        for topic, publisher in played.items():
            remaining = Duration(seconds=max(0.0, deadline - time.monotonic()))
            reports[publisher.topic_name] = player_plan.TopicReport(
                self.published_by_topic.get(topic, 0),
                matched[topic],
                publisher.wait_for_all_acked(remaining),
            )
        self.report = {topic: vars(entry) for topic, entry in reports.items()}
        s, log = self.stats.summary(), self.get_logger()
        log.info(
            f"played {s['messages']} messages on {len(played)} topics; timing error "
            f"p50 {s['p50_us']:.0f} us, p99 {s['p99_us']:.0f} us, max {s['max_us']:.0f} us"
        )
        for acknowledged, line in player_plan.report_lines(reports, self.ack_timeout_s):
            (log.info if acknowledged else log.warning)(line)
        self.exit_code, line = player_plan.ending(reports, self.ack_timeout_s)
        if line:
            print(line, file=sys.stderr)
        return self.stats


def main(args=None) -> int:
    """``ros2 bag play``'s flags (``player BAG --rate 2``) become the player's parameters."""
    argv = list(args if args is not None else sys.argv)
    if not wants_help(argv):
        end = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
        try:
            translated = player_args.to_ros_args(argv[1:end])
        except ConfigError as exc:
            print(f"player: {exc}", file=sys.stderr)
            return player_plan.EXIT_BAD_INPUT
        argv = argv[:1] + (["--ros-args", *translated, "--"] if translated else []) + argv[end:]
    return run_node(PlayerNode, argv)


if __name__ == "__main__":
    sys.exit(main())
