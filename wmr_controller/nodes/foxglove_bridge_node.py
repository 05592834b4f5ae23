"""``foxglove_bridge``: the robot's topics, live, over the Foxglove WebSocket protocol.

Run: ``foxglove_bridge`` then connect Foxglove to ws://localhost:8765. Every topic of the
contract is subscribed raw (QoS matched to its publishers, as the recorder does) and its CDR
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

from wmr_controller.common.topics import CONTRACT_TOPICS
from wmr_controller.nodes.main import one_line, run_node
from wmr_controller.nodes.messages import message_class
from wmr_controller.nodes.qos import contract_subscription_qos as contract_qos
from wmr_controller.nodes.qos import publishers_on, serves
from wmr_controller.nodes.recorder_node import request_qos
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.recording import schemas
from wmr_controller.runtime.live_bridge import (
    CLOCK_TOPIC,
    LiveBridgeError,
    LiveServer,
    PublishPolicy,
    bridge_spec,
    channel_spec,
    is_loopback,
)

DISCOVERY_PERIOD_S = 0.25
SUBSCRIPTION_DEPTH = 1000  # as the recorder: rides out a stall at high rates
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
        self.subscriptions_by_topic: dict[str, object] = {}
        self.pending_topics = list(self.requested_names)
        self._provisional: dict[str, str] = {}
        log = self.get_logger()
        mode = "read-only" if not self.policy.enabled else f"clients may publish {client_topics}"
        log.info(f"serving {self.server.url} ({mode}); connect Foxglove to it")
        if not is_loopback(v["address"]):
            log.warning(
                f"listening on {v['address']}: every host that reaches this machine can "
                "see the robot's topics"
            )
        self._subscribe_contract_topics()
        self._discovery_timer = self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        if self.policy.enabled:  # the EventsExecutor has no guard conditions: poll the queue
            self._client_timer = self.create_timer(
                CLIENT_POLL_PERIOD_S, self.server.process_client_requests
            )
        self._discover()

    # ---- ROS -> clients
    def _subscribe_contract_topics(self) -> None:
        """Contract topics at once with the contract QoS, so a lockstep run's first messages
        are not missed; rematched to the publishers' QoS once they are seen."""
        for topic in list(self.pending_topics):
            name = self.requested_names.get(topic, topic)
            if name not in CONTRACT_TOPICS:
                continue
            self.pending_topics.remove(topic)
            if self._subscribe(topic, CONTRACT_TOPICS[name], contract_qos(name)):
                self._provisional[topic] = CONTRACT_TOPICS[name]

    def _discover(self) -> None:
        """Subscribe topics that got a publisher, rematch provisional QoS, watch /clock."""
        if self.policy.clock_seen is None and publishers_on(self, CLOCK_TOPIC) > 0:
            self._clock_seen("a /clock publisher on the graph")
        for topic, type_name in list(self._provisional.items()):
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            if not offered:
                continue
            sub = self.subscriptions_by_topic[topic]
            if not all(serves(q, sub.qos_profile) for q in offered):
                self.destroy_subscription(sub)
                self._subscribe(topic, type_name, request_qos(offered))
                self.get_logger().info(f"{topic}: QoS matched to its publishers")
            del self._provisional[topic]
        if not self.pending_topics:
            return
        graph = dict(self.get_topic_names_and_types())
        for topic in list(self.pending_topics):
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            if topic not in graph or not offered:
                continue
            self.pending_topics.remove(topic)
            self._subscribe(topic, graph[topic][0], request_qos(offered))

    def _subscribe(self, topic: str, type_name: str, qos: QoSProfile) -> bool:
        message_type = message_class(type_name)
        if message_type is None:
            self.get_logger().warning(f"not serving {topic}: type {type_name} is not installed")
            return False
        latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        try:
            forward = self.server.add_channel(channel_spec(topic, type_name, latched))
        except schemas.UnknownMessageTypeError as exc:
            self.get_logger().warning(f"not serving {topic}: {exc}")
            return False
        now_ns = self._now_ns
        if topic == CLOCK_TOPIC:

            def on_message(data: bytes) -> None:
                forward(data, now_ns())
                if self.policy.clock_seen is None:
                    self._clock_seen("a /clock message received")

        else:

            def on_message(data: bytes) -> None:
                forward(data, now_ns())

        self.subscriptions_by_topic[topic] = self.create_subscription(
            message_type, topic, on_message, qos, raw=True
        )
        if topic not in self._provisional:
            self.get_logger().info(f"serving {topic} [{forward.spec.type_name}]")
        return True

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
