"""``player``: replay a bag's raw messages to their topics on the recorded schedule.

Run: ``player --ros-args -p bag:=bag_run1 -p rate:=2.0 -p remap:="['/odom:=/odom_replay']"``.
Publishers offer the recorded durability/reliability (so /desired_path stays latched). It
plays once every topic it will publish has matched its subscribers (``wait_for_subscribers``
per topic, and/or the nodes in ``wait_for_nodes``; see ``player_wait``), or exits 1 when they
do not come within ``wait_timeout``. At the end it waits (``ack_timeout``) until reliable
subscribers acknowledged everything and reports, per topic, the messages published and the
subscriptions matched. A damaged bag plays what is recoverable, with a warning.
"""

import signal
import sys
import time

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.duration import Duration
from rclpy.exceptions import InvalidTopicNameException, ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from wmr_sim.node_main import init_or_report, one_line

from . import playback, player_wait, qos_profiles
from .bag_reader import BagReader, BagReadError
from .recorder_node import message_class, serves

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

    def __init__(self, **node_kwargs):
        super().__init__("player", **node_kwargs)
        p = ParameterType
        self.bag_path = self._declare("bag", "", p.PARAMETER_STRING, "Bag folder or .mcap file.")
        self.rate = self._declare("rate", 1.0, p.PARAMETER_DOUBLE, "Speed factor; 0 = fast.")
        fast = self._declare("fast", False, p.PARAMETER_BOOL, "Play as fast as possible.")
        self.publish_clock = self._declare(
            "publish_clock", False, p.PARAMETER_BOOL, "Publish /clock from the bag's log times."
        )
        clock_frequency = self._declare(
            "clock_frequency", 100.0, p.PARAMETER_DOUBLE, "/clock rate, Hz."
        )
        # Declared by type only: an empty-list default would make them byte arrays.
        untyped = Parameter.Type.STRING_ARRAY
        only = self._declare("topics", untyped, p.PARAMETER_STRING_ARRAY, "Topics (all).") or []
        remap_entries = (
            self._declare("remap", untyped, p.PARAMETER_STRING_ARRAY, "Renames 'from:=to'.") or []
        )
        min_subscribers = self._declare(
            "wait_for_subscribers",
            1,
            p.PARAMETER_INTEGER,
            "Play once every published topic has matched this many subscriptions; 0 = no wait.",
        )
        node_entries = (
            self._declare(
                "wait_for_nodes",
                untyped,
                p.PARAMETER_STRING_ARRAY,
                "Also wait until these nodes' subscriptions on the played topics are matched.",
            )
            or []
        )
        self.wait_timeout_s = self._declare(
            "wait_timeout", 5.0, p.PARAMETER_DOUBLE, "Give up waiting (exit 1) after this, s."
        )
        self.ack_timeout_s = self._declare(
            "ack_timeout",
            30.0,
            p.PARAMETER_DOUBLE,
            "At the end, wait this long at most for reliable subscribers to acknowledge, s.",
        )
        self.start_delay_s = self._declare(
            "start_delay", 0.0, p.PARAMETER_DOUBLE, "Extra wait once subscribers matched, s."
        )
        self.realtime_priority = self._declare(
            "realtime_priority",
            0,
            p.PARAMETER_INTEGER,
            "SCHED_FIFO priority (1-99) while playing, for sub-ms timing; 0 = off.",
        )
        limits = (
            ("rate", self.rate, 0.0, 1e3),
            ("clock_frequency", clock_frequency, 1e-3, 1e6),
            ("start_delay", self.start_delay_s, 0.0, 3600.0),
            ("realtime_priority", self.realtime_priority, 0, 99),
            ("wait_for_subscribers", min_subscribers, 0, 1000),
            ("wait_timeout", self.wait_timeout_s, 0.0, 3600.0),
            ("ack_timeout", self.ack_timeout_s, 0.0, 3600.0),
        )
        for name, value, lo, hi in limits:
            if not lo <= value <= hi:  # False for NaN
                raise ValueError(f"{name}: must be in [{lo:g}, {hi:g}], got {value!r}")
        if 0.0 < self.rate < 1e-3:
            raise ValueError(f"rate: must be 0 (as fast as possible) or >= 0.001, got {self.rate}")
        self.clock_period_ns = int(1e9 / clock_frequency)
        if fast:
            self.rate = 0.0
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
        self.stats = playback.TimingStats()
        self.stop_requested = False
        self.publishers_by_topic: dict[str, object] = {}
        self.skipped_topics: dict[str, str] = {}  # topic -> why it is not played
        self.wait_failure: str | None = None  # why the player did not start, if it did not
        self.published_by_topic: dict[str, int] = {}  # bag topic -> messages published
        # published topic -> messages published, subscriptions matched at the start, acknowledged
        self.report: dict[str, dict] = {}
        self._qos_by_topic: dict[str, QoSProfile] = {}
        self._messages_by_topic: dict[str, int] = {}
        self._create_publishers()
        self._clock_publisher = None
        if self.publish_clock:
            self._clock_publisher = self.create_publisher(Clock, "/clock", 10)
            self._qos_by_topic[_CLOCK] = QoSProfile(depth=10)

    def _declare(self, name, default, kind, description):
        # read once at start: a later change could not take effect, so it is refused
        descriptor = ParameterDescriptor(type=kind, description=description, read_only=True)
        return self.declare_parameter(name, default, descriptor).value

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
                    self._qos_by_topic[topic] = qos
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
        """The match state of every played topic, as ``player_wait`` wants it."""
        matches = []
        for topic, publisher in self._played_publishers().items():
            nodes = []
            if self.wait.nodes:
                offered = self._qos_by_topic[topic]
                for info in self.get_subscriptions_info_by_topic(publisher.topic_name):
                    # reliability and durability decide a match here (deadline, liveliness
                    # are never set by the player)
                    if serves(offered, info.qos_profile):
                        nodes.append(
                            player_wait.fully_qualified(info.node_name, info.node_namespace)
                        )
            matches.append(
                player_wait.TopicMatch(
                    publisher.topic_name, publisher.get_subscription_count(), tuple(nodes)
                )
            )
        return matches

    def wait_for_subscribers(self) -> bool:
        """Block until ``self.wait`` is met (True), or until ``wait_timeout`` passed or a stop
        was requested (False, ``wait_failure`` says what was missing)."""
        if not self.wait.waits:
            return True
        start = time.monotonic()
        deadline = start + self.wait_timeout_s
        while True:
            missing = player_wait.unmet(self.wait, self.topic_matches())
            if not missing:
                self.get_logger().info(
                    f"subscribers matched after {time.monotonic() - start:.2f} s: playing"
                )
                return True
            if self.stop_requested or time.monotonic() >= deadline:
                why = "stopped" if self.stop_requested else f"none within {self.wait_timeout_s} s"
                self.wait_failure = f"not played, subscribers missing ({why}): " + "; ".join(
                    missing
                )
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
            clock.clock.sec, clock.clock.nanosec = divmod(message.log_time_ns, 1_000_000_000)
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

    def run(self) -> playback.TimingStats:
        """Wait for subscribers, then play the whole bag (blocking); returns the timing
        statistics. When the subscribers did not come, nothing is played and
        ``wait_failure`` says why."""
        playback.reduce_timer_slack()
        if not self.wait_for_subscribers():
            return self.stats
        if self.start_delay_s > 0:
            playback.wait_until(
                time.perf_counter_ns() + int(self.start_delay_s * 1e9),
                should_stop=lambda: self.stop_requested,
            )
        matched_at_start = {
            topic: publisher.get_subscription_count()
            for topic, publisher in self._played_publishers().items()
        }
        with playback.RealtimePriority(self.realtime_priority) as priority:
            if priority.error:
                self.get_logger().warning(f"realtime_priority not applied: {priority.error}")
            self.stats = playback.play(
                self._playable(), self._publish, self.rate, should_stop=lambda: self.stop_requested
            )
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
        return self.stats


_CLOCK = "/clock (publish_clock)"  # key of the player's own /clock in per-topic tables


class _ClockTick:
    __slots__ = ("log_time_ns",)

    def __init__(self, log_time_ns: int):
        self.log_time_ns = log_time_ns


def main(args=None) -> int:
    if not init_or_report("player", args):
        return 1
    node = None
    try:
        node = PlayerNode()
        damage: list[str] = []  # a bag with not one readable message is an error, said once
        node.reader.on_warning, say = damage.append, node.reader.on_warning
        try:
            first = next(iter(node.reader), None)
        finally:
            node.reader.on_warning = say
        if first is None:
            raise BagReadError(damage[0] if damage else f"{node.bag_path}: no message to play")
    except (BagReadError, ParameterException, ValueError) as exc:
        print(f"player: {one_line(exc)}", file=sys.stderr)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        return 1

    def request_stop(_signum, _frame):
        node.stop_requested = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    unacknowledged: list[str] = []
    try:
        node.run()
        unacknowledged = [t for t, entry in node.report.items() if not entry["acknowledged"]]
        if node.wait_failure:
            print(f"player: {node.wait_failure}", file=sys.stderr)
        elif unacknowledged:
            print(
                f"player: played, but not acknowledged by every subscriber within "
                f"{node.ack_timeout_s} s (messages may be lost): {', '.join(unacknowledged)}",
                file=sys.stderr,
            )
    finally:
        node.reader.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 1 if node.wait_failure else 2 if unacknowledged else 0


if __name__ == "__main__":
    sys.exit(main())
