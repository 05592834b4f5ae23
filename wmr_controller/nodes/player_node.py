"""``player``: replay a bag's raw messages to their topics on the recorded schedule.

Run: ``player --ros-args -p bag:=bag_run1 -p rate:=2.0 -p remap:="['/odom:=/odom_replay']"``.
Publishers offer the recorded durability/reliability (so /desired_path stays latched). It
plays once every topic it will publish has matched its subscribers (``wait_for_subscribers``
per topic, and/or the nodes in ``wait_for_nodes``; see ``player_wait``), or exits 1 when they
do not come within ``wait_timeout``. At the end it waits (``ack_timeout``) until reliable
subscribers acknowledged everything and reports, per topic, the messages published and the
subscriptions matched; exit 3 when some did not acknowledge, 2 for a bad parameter or an
unusable bag. A damaged bag plays what is recoverable, with a warning.
"""

import sys
import time

from rclpy.duration import Duration
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from wmr_controller.common.constants import NS
from wmr_controller.nodes.main import one_line, run_node
from wmr_controller.nodes.messages import message_class
from wmr_controller.nodes.qos import graph_subscribers, topic_match
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.recording import playback, player_wait, qos_profiles
from wmr_controller.recording.bag_reader import BagReader, BagReadError
from wmr_controller.runtime.recording_params import player_spec

PUBLISHER_DEPTH = 1000  # KEEP_LAST history of each publisher: what a slow subscriber can lag...
MAX_PUBLISHER_DEPTH = 10_000  # ...raised to a topic's message count, up to this
PUBLISHABLE_ENCODINGS = frozenset({"cdr"})  # what rclpy publishes raw
WAIT_POLL_S = 0.02  # graph and match counts are sampled this often while waiting


def publisher_qos(channel_metadata: dict[str, str], message_count: int = 0) -> QoSProfile:
    """Offer what the recorded publishers offered: reliable unless all were best effort,
    transient local only if all were. The history holds the topic's messages (at least
    PUBLISHER_DEPTH, at most MAX_PUBLISHER_DEPTH), so that a subscriber that falls behind
    gets them retransmitted instead of losing the oldest."""
    try:
        offered = qos_profiles.parse_qos_profiles(channel_metadata.get("offered_qos_profiles", ""))
    except ValueError:
        offered = []
    best_effort = bool(offered) and all(p.reliability == "best_effort" for p in offered)
    latched = bool(offered) and all(p.durability == "transient_local" for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=min(max(PUBLISHER_DEPTH, message_count), MAX_PUBLISHER_DEPTH),
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class PlayerNode(Node):
    """Creates one publisher per played topic, then ``run()`` plays the bag."""

    spec = staticmethod(player_spec)

    def __init__(self, **node_kwargs):
        super().__init__("player", **node_kwargs)
        self.params = DeclaredParameters(self, player_spec())
        v = self.params.values
        self.bag_path = v["bag"]
        self.rate = 0.0 if v["fast"] else v["rate"]
        self.publish_clock = v["publish_clock"]
        self.clock_period_ns = int(NS / v["clock_frequency"])
        only, remap_entries = v["topics"], v["remap"]
        min_subscribers, node_entries = v["wait_for_subscribers"], v["wait_for_nodes"]
        self.wait_timeout_s, self.ack_timeout_s = v["wait_timeout"], v["ack_timeout"]
        self.start_delay_s, self.realtime_priority = v["start_delay"], v["realtime_priority"]
        self.exit_code = 0
        try:
            self.remaps = playback.parse_remaps(e for e in remap_entries if e)
        except ValueError as exc:
            self.get_logger().warning(f"ignoring remap: {exc}")
            self.remaps = {}
        self.wait = player_wait.WaitRequirement(
            min_subscribers, player_wait.parse_node_names(node_entries)
        )
        self.topic_filter = {t for t in only if t}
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
        self.publishers_by_topic: dict[str, object] = {}
        self.skipped_topics: dict[str, str] = {}  # topic -> why it is not played
        self.wait_failure: str | None = None  # why the player did not start, if it did not
        self.published_by_topic: dict[str, int] = {}  # bag topic -> messages published
        # published topic -> messages published, subscriptions matched at the start, acknowledged
        self.report: dict[str, dict] = {}
        self._messages_by_topic: dict[str, int] = {}
        self._create_publishers()
        self._clock_publisher = None
        if self.publish_clock:
            self._clock_publisher = self.create_publisher(Clock, "/clock", 10)

    def _create_publishers(self) -> None:
        for topic, info in self.reader.topics().items():
            if self.topic_filter and topic not in self.topic_filter:
                continue
            if self.publish_clock and topic == "/clock":
                self.get_logger().warning("publish_clock is set: not replaying the bag's /clock")
                continue
            try:
                message_type = message_class(info.type_name) if info.type_name else None
            except LookupError:  # UnknownMessageTypeError: not a 'package/msg/Type' name
                message_type = None
            target = self.remaps.get(topic, topic)
            reason = f"message type {info.type_name or '?'} is not installed"
            if info.message_encoding not in PUBLISHABLE_ENCODINGS:
                reason = (
                    f"message encoding {info.message_encoding!r} cannot be published "
                    f"(only {', '.join(sorted(PUBLISHABLE_ENCODINGS))})"
                )
            elif message_type is not None:
                qos = publisher_qos(info.metadata, info.message_count)
                try:
                    self.publishers_by_topic[topic] = self.create_publisher(
                        message_type, target, qos
                    )
                    self._messages_by_topic[topic] = info.message_count
                    continue
                except (InvalidTopicNameException, RuntimeError) as exc:  # a hostile name
                    reason = f"cannot publish on {target!r}: {one_line(exc)}"
            self.skipped_topics[topic] = reason
            self.get_logger().warning(f"skipping {topic!r}: {reason}")

    def _played_publishers(self) -> dict[str, object]:
        """Bag topic (or _CLOCK) -> publisher, for the topics that have messages to play."""
        played = {
            topic: publisher
            for topic, publisher in self.publishers_by_topic.items()
            if self._messages_by_topic.get(topic, 1) > 0
        }
        if self._clock_publisher is not None and played:
            played[_CLOCK] = self._clock_publisher
        return played

    def topic_matches(self) -> list[player_wait.TopicMatch]:
        """The match state of every played topic, as ``player_wait`` wants it (the graph's
        subscribers only when nodes are waited for)."""
        return [
            topic_match(self, publisher, bool(self.wait.nodes))
            for publisher in self._played_publishers().values()
        ]

    def wait_for_subscribers(self) -> bool:
        """Block until ``self.wait`` is met (True), or until ``wait_timeout`` passed or a stop
        was requested (False, ``wait_failure`` says what was missing)."""
        if not self.wait.waits:
            return True
        start = time.monotonic()
        deadline = start + self.wait_timeout_s
        while True:
            matches = self.topic_matches()
            missing = player_wait.unmet(self.wait, matches)
            if not missing:
                self.get_logger().info(
                    f"subscribers matched after {time.monotonic() - start:.2f} s: playing"
                )
                return True
            stopped = self.stop_requested or self._stopping()
            if stopped or time.monotonic() >= deadline:
                why = "stopped" if stopped else f"none within {self.wait_timeout_s} s"
                notes = [  # the played topics short of matched subscriptions, as remapped
                    player_wait.graph_note(m.topic, m.matched, *graph_subscribers(self, publisher))
                    for publisher, m in zip(
                        self._played_publishers().values(), matches, strict=True
                    )
                    if m.matched < max(1, self.wait.min_subscribers)
                ]
                self.wait_failure = f"not played, subscribers missing ({why}): " + "; ".join(
                    missing
                )
                if notes:
                    self.wait_failure += f" [{'; '.join(notes)}]"
                return False
            time.sleep(WAIT_POLL_S)

    def _playable(self):
        next_clock_ns = None
        for message in self.reader:
            publisher = self.publishers_by_topic.get(message.topic)
            if publisher is None:
                continue
            if self._clock_publisher is not None and (
                next_clock_ns is None or message.log_time_ns >= next_clock_ns
            ):
                next_clock_ns = message.log_time_ns + self.clock_period_ns
                yield _ClockTick(message.log_time_ns)
            yield message

    def _publish(self, message) -> None:
        if isinstance(message, _ClockTick):
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(message.log_time_ns, NS)
            self._clock_publisher.publish(clock)
            topic = _CLOCK
        else:
            topic = message.topic
            self.publishers_by_topic[topic].publish(message.data)
        self.published_by_topic[topic] = self.published_by_topic.get(topic, 0) + 1

    def _wait_for_acks(self) -> dict[str, bool]:
        """Bag topic -> whether every matched reliable subscription acknowledged everything
        within ``ack_timeout`` (shared by all topics)."""
        deadline = time.monotonic() + self.ack_timeout_s
        acknowledged = {}
        for topic, publisher in self._played_publishers().items():
            remaining = max(0.0, deadline - time.monotonic())
            acknowledged[topic] = publisher.wait_for_all_acked(Duration(seconds=remaining))
        return acknowledged

    def run(self, should_stop=lambda: False) -> playback.TimingStats:
        """Wait for subscribers, then play the whole bag (blocking); returns the timing
        statistics and sets ``exit_code``: 1 when the subscribers did not come (nothing is
        played, ``wait_failure`` says why), 3 when some did not acknowledge everything."""
        try:
            return self._run(should_stop)
        finally:
            self.reader.close()

    def _run(self, should_stop) -> playback.TimingStats:
        playback.reduce_timer_slack()
        stop = self._stopping = lambda: self.stop_requested or should_stop()  # noqa: E731
        if not self.wait_for_subscribers():
            print(f"player: {self.wait_failure}", file=sys.stderr)
            self.exit_code = 1
            return self.stats
        if self.start_delay_s > 0:
            playback.wait_until(
                time.perf_counter_ns() + int(self.start_delay_s * NS), should_stop=stop
            )
        matched_at_start = {
            topic: publisher.get_subscription_count()
            for topic, publisher in self._played_publishers().items()
        }
        with playback.RealtimePriority(self.realtime_priority) as priority:
            if priority.error:
                self.get_logger().warning(f"realtime_priority not applied: {priority.error}")
            self.stats = playback.play(self._playable(), self._publish, self.rate, should_stop=stop)
        acknowledged = self._wait_for_acks()
        played = self._played_publishers()
        for topic, publisher in played.items():
            self.report[publisher.topic_name] = {
                "published": self.published_by_topic.get(topic, 0),
                "matched": matched_at_start[topic],
                "acknowledged": acknowledged[topic],
            }
        s = self.stats.summary()
        self.get_logger().info(
            f"played {s['messages']} messages on {len(played)} topics; timing error "
            f"p50 {s['p50_us']:.0f} us, p99 {s['p99_us']:.0f} us, max {s['max_us']:.0f} us"
        )
        for topic, entry in self.report.items():
            line = (
                f"{topic}: published {entry['published']}, {entry['matched']} subscriptions matched"
            )
            if entry["acknowledged"]:
                self.get_logger().info(line)
            else:
                self.get_logger().warning(f"{line}, NOT all acknowledged in {self.ack_timeout_s} s")
        unacknowledged = [t for t, entry in self.report.items() if not entry["acknowledged"]]
        if unacknowledged:
            print(
                f"player: played, but not acknowledged by every subscriber within "
                f"{self.ack_timeout_s} s (messages may be lost): {', '.join(unacknowledged)}",
                file=sys.stderr,
            )
            self.exit_code = 3
        return self.stats


_CLOCK = "/clock (publish_clock)"  # key of the player's own /clock in per-topic tables


class _ClockTick:
    __slots__ = ("log_time_ns",)

    def __init__(self, log_time_ns: int):
        self.log_time_ns = log_time_ns


def main(args=None) -> int:
    return run_node(PlayerNode, args)


if __name__ == "__main__":
    sys.exit(main())
