"""``foxglove_bridge``: the robot's topics, live, over the Foxglove WebSocket protocol.

Run: ``foxglove_bridge`` then connect Foxglove to ws://localhost:8765. Every topic of the
contract is subscribed raw (QoS matched to its publishers, as the recorder does:
nodes/topic_discovery.py) and its CDR
bytes are forwarded unchanged, stamped with the receive time, on a channel whose ``ros2msg``
schema is the one the recorder writes into MCAP. Listens on 127.0.0.1 unless ``address`` is
given. Read-only unless ``client_publish`` is true; even then the wheel command topic is
only open with ``plant_clock_mode: realtime`` and while no /clock is seen (docs/live_view.md).
"""

from __future__ import annotations

import sys
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import deserialize_message

from wmr_controller.common.topics import RECORDER_DEPTH
from wmr_controller.nodes import topic_discovery
from wmr_controller.nodes.main import one_line, run_node
from wmr_controller.nodes.messages import message_class
from wmr_controller.nodes.qos import contract_subscription_qos as contract_qos
from wmr_controller.nodes.qos import publishers_on
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.recording import schemas
from wmr_controller.runtime.live_bridge_params import bridge_spec
from wmr_controller.runtime.live_channels import channel_spec
from wmr_controller.runtime.live_policy import CLOCK_TOPIC, PublishPolicy
from wmr_controller.runtime.live_server import LiveBridgeError, LiveServer, is_loopback

SUBSCRIPTION_DEPTH = RECORDER_DEPTH  # as the recorder: rides out a stall at high rates
CLIENT_PUBLISHER_DEPTH = 10
# Client requests are carried out on the executor thread, polled at this period [s].
CLIENT_POLL_PERIOD_S = 0.01


class FoxgloveBridgeNode(Node):
    """Raw subscriptions -> LiveServer forwarders; allowed client messages -> publishers."""

    spec = staticmethod(bridge_spec)

    def __init__(self, **node_kwargs):
        super().__init__("foxglove_bridge", **node_kwargs)
        self.params = DeclaredParameters(self, bridge_spec())
        v = self.params.values
        if v["address"].strip() == "":
            raise ValueError("address: must not be empty (127.0.0.1 for this machine only)")
        self.requested_names: dict[str, str] = {}  # graph name -> name asked for
        for topic in [t for t in v["topics"] if t]:
            try:
                self.requested_names[self.resolve_topic_name(topic)] = topic
            except RuntimeError as exc:  # rclpy's RCLError: an invalid topic name
                raise ValueError(f"topics: {topic!r} is not a valid topic name") from exc
        try:
            command_topic = self.resolve_topic_name(v["command_topic"])
            client_topics = [self.resolve_topic_name(t) for t in v["client_topics"] if t]
        except RuntimeError as exc:
            raise ValueError(f"command_topic/client_topics: invalid topic name ({exc})") from None
        self.policy = PublishPolicy(
            enabled=v["client_publish"],
            client_topics=client_topics,
            plant_clock_mode=v["plant_clock_mode"],
            command_topic=command_topic,
            clock_probe=lambda: publishers_on(self, CLOCK_TOPIC) > 0,
        )
        self._client_publishers: dict[str, object] = {}
        self._client_types: dict[str, type] = {}
        self.server = None
        try:
            self.server = LiveServer(
                v["address"],
                v["port"],
                self.policy,
                sink=self,
                message_backlog=v["message_backlog"],
                warn=self.get_logger().warning,
            )
        except LiveBridgeError:
            super().destroy_node()
            raise
        sim_time = self.get_parameter("use_sim_time").value
        clock = self.get_clock()
        self._now_ns = (lambda: clock.now().nanoseconds) if sim_time else time.time_ns
        log = self.get_logger()
        mode = "read-only" if not self.policy.enabled else f"clients may publish {client_topics}"
        log.info(f"serving {self.server.url} ({mode}); connect Foxglove to it")
        if not is_loopback(v["address"]):
            log.warning(
                f"listening on {v['address']}: every host that reaches this machine can "
                "see the robot's topics"
            )
        self.discovery = topic_discovery.TopicDiscovery(
            self, self.requested_names, self._subscribe, SUBSCRIPTION_DEPTH
        )
        self.subscriptions_by_topic = self.discovery.subscriptions
        self._discovery_timer = self.create_timer(topic_discovery.PERIOD_S, self._discover)
        self.discovery.start()
        if self.policy.enabled:  # the EventsExecutor has no guard conditions: poll the queue
            self._client_timer = self.create_timer(
                CLIENT_POLL_PERIOD_S, self.server.process_client_requests
            )
        self._discover()

    # ---- ROS -> clients
    def _discover(self) -> None:
        """Subscribe topics that got a publisher, rematch provisional QoS, watch /clock."""
        if self.policy.clock_seen is None and publishers_on(self, CLOCK_TOPIC) > 0:
            self._clock_seen("a /clock publisher on the graph")
        self.discovery.poll()

    def _subscribe(self, topic: str, type_name: str, qos: QoSProfile):
        """The raw subscription forwarding ``topic`` to its channel, or None (one warning)."""
        message_type = message_class(type_name)
        if message_type is None:
            self.get_logger().warning(f"not serving {topic}: type {type_name} is not installed")
            return None
        latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        try:
            forward = self.server.add_channel(channel_spec(topic, type_name, latched))
        except schemas.UnknownMessageTypeError as exc:
            self.get_logger().warning(f"not serving {topic}: {exc}")
            return None
        now_ns = self._now_ns
        if topic == CLOCK_TOPIC:

            def on_message(data: bytes) -> None:
                forward(data, now_ns())
                if self.policy.clock_seen is None:
                    self._clock_seen("a /clock message received")

        else:

            def on_message(data: bytes) -> None:
                forward(data, now_ns())

        if topic not in self.subscriptions_by_topic:  # (not a rematch)
            self.get_logger().info(f"serving {topic} [{forward.spec.type_name}]")
        return self.create_subscription(message_type, topic, on_message, qos, raw=True)

    def _clock_seen(self, how: str) -> None:
        if self.policy.note_clock(how):
            if self.policy.enabled:
                self.get_logger().info(f"{how}: {self.policy.command_topic} closed to clients")
            self.server.close_refused_topics()

    # ---- clients -> ROS (the sink of LiveServer, on this node's executor thread)
    def open(self, topic: str, type_name: str) -> str | None:
        message_type = message_class(type_name)
        if message_type is None:
            return f"{topic}: type {type_name} is not installed"
        on_graph = dict(self.get_topic_names_and_types()).get(topic, [])
        if on_graph and type_name not in on_graph:
            return f"{topic} is {on_graph[0]} on the graph, not {type_name}"
        qos = contract_qos(self.requested_names.get(topic, topic))
        qos.depth = CLIENT_PUBLISHER_DEPTH
        self._client_types[topic] = message_type
        self._client_publishers[topic] = self.create_publisher(message_type, topic, qos)
        self.get_logger().info(f"a client publishes on {topic} [{type_name}]")
        return None

    def publish(self, topic: str, data: bytes) -> str | None:
        publisher = self._client_publishers.get(topic)
        if publisher is None:
            return f"{topic}: no publisher"
        try:
            deserialize_message(data, self._client_types[topic])
        except Exception as exc:  # rclpy raises plain exceptions for bad CDR
            return f"{topic}: not a valid {publisher.msg_type.__name__} in CDR ({one_line(exc)})"
        publisher.publish(data)
        return None

    def close(self, topic: str) -> None:
        publisher = self._client_publishers.pop(topic, None)
        if publisher is not None:
            self.destroy_publisher(publisher)
            self.get_logger().info(f"no client publishes on {topic} any more")

    def destroy_node(self):
        if self.server is None:
            return super().destroy_node()
        self.server.stop()
        stats = self.server.stats
        self.get_logger().info(
            f"forwarded {stats.forwarded} messages; client messages: "
            f"{stats.client_messages_published} published, {stats.client_messages_refused} refused"
        )
        return super().destroy_node()


def main(args=None) -> int:
    return run_node(FoxgloveBridgeNode, args)


if __name__ == "__main__":
    sys.exit(main())
