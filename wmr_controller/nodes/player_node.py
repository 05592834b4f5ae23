"""``player``: replay a bag's raw messages to their topics on the recorded schedule.

Run: ``player --ros-args -p bag:=bag_run1 -p rate:=2.0 -p remap:="['/odom:=/odom_replay']"``.
Publishers offer the recorded durability/reliability (so /desired_path stays latched). The
node exits when the bag is played; a damaged bag plays what is recoverable, with a warning.
"""

import sys
import time

from rclpy.duration import Duration
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from wmr_controller.nodes.main import one_line, run_node
from wmr_controller.nodes.messages import message_class
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.recording import playback, qos_profiles
from wmr_controller.recording.bag_reader import BagReader, BagReadError
from wmr_controller.runtime.recording_params import player_spec

PUBLISHER_DEPTH = 1000


def publisher_qos(channel_metadata: dict[str, str]) -> QoSProfile:
    """Offer what the recorded publishers offered: reliable unless all were best effort,
    transient local only if all were."""
    try:
        offered = qos_profiles.parse_qos_profiles(channel_metadata.get("offered_qos_profiles", ""))
    except ValueError:
        offered = []
    best_effort = bool(offered) and all(p.reliability == "best_effort" for p in offered)
    latched = bool(offered) and all(p.durability == "transient_local" for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=PUBLISHER_DEPTH,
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
        self.start_delay_s = v["start_delay"]
        self.realtime_priority = v["realtime_priority"]
        self.clock_period_ns = int(1e9 / v["clock_frequency"])
        remap_entries, only = v["remap"], v["topics"]
        try:
            self.remaps = playback.parse_remaps(e for e in remap_entries if e)
        except ValueError as exc:
            self.get_logger().warning(f"ignoring remap: {exc}")
            self.remaps = {}
        self.topic_filter = {t for t in only if t}
        if not self.bag_path:
            raise BagReadError("parameter 'bag' (bag folder or .mcap file) is required")
        damage: list[str] = []  # a bag with not one readable message is an error, said once
        if next(iter(BagReader(self.bag_path, on_warning=damage.append)), None) is None:
            raise BagReadError(damage[0] if damage else f"{self.bag_path}: no message to play")
        self.reader = BagReader(self.bag_path, on_warning=self.get_logger().warning)
        self.stats = playback.TimingStats()
        self.stop_requested = False
        self.publishers_by_topic: dict[str, object] = {}
        self.skipped_topics: dict[str, str] = {}  # topic -> why it is not played
        self._create_publishers()
        self._clock_publisher = (
            self.create_publisher(Clock, "/clock", 10) if self.publish_clock else None
        )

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
            if message_type is not None:
                try:
                    self.publishers_by_topic[topic] = self.create_publisher(
                        message_type, target, publisher_qos(info.metadata)
                    )
                    continue
                except (InvalidTopicNameException, RuntimeError) as exc:  # a hostile name
                    reason = f"cannot publish on {target!r}: {one_line(exc)}"
            self.skipped_topics[topic] = reason
            self.get_logger().warning(f"skipping {topic!r}: {reason}")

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
        else:
            self.publishers_by_topic[message.topic].publish(message.data)

    def run(self, should_stop=lambda: False) -> playback.TimingStats:
        """Play the whole bag (blocking), unless ``should_stop()`` or ``stop_requested``;
        returns the timing statistics."""
        stopping = lambda: self.stop_requested or should_stop()  # noqa: E731
        playback.reduce_timer_slack()
        if self.start_delay_s > 0:
            playback.wait_until(
                time.perf_counter_ns() + int(self.start_delay_s * 1e9),
                should_stop=stopping,
            )
        with playback.RealtimePriority(self.realtime_priority) as priority:
            if priority.error:
                self.get_logger().warning(f"realtime_priority not applied: {priority.error}")
            self.stats = playback.play(
                self._playable(), self._publish, self.rate, should_stop=stopping
            )
        for publisher in self.publishers_by_topic.values():
            publisher.wait_for_all_acked(Duration(seconds=0.5))
        s = self.stats.summary()
        self.get_logger().info(
            f"played {s['messages']} messages; timing error p50 {s['p50_us']:.0f} us, "
            f"p99 {s['p99_us']:.0f} us, max {s['max_us']:.0f} us"
        )
        return self.stats


class _ClockTick:
    __slots__ = ("log_time_ns",)

    def __init__(self, log_time_ns: int):
        self.log_time_ns = log_time_ns


def main(args=None) -> int:
    return run_node(PlayerNode, args)


if __name__ == "__main__":
    sys.exit(main())
