"""Raw subscriptions to the topics a node asks for, as their publishers appear, with the QoS
matched to what those publishers offer, as rosbag2 does: the recorder's and the live bridge's.

A topic of the contract is subscribed at once with the contract's QoS (``provisional``), so
nothing a lockstep run publishes before graph discovery completes is missed; once its
publishers are seen, a subscription one of them cannot serve (a volatile /desired_path, a
best-effort /odom) is replaced by one matched to what they offer. Any other topic is
subscribed once a publisher is seen, with the type the graph gives it.
"""

from __future__ import annotations

from collections.abc import Callable

from wmr_controller.common.topics import CONTRACT_TOPICS
from wmr_controller.nodes.qos import contract_subscription_qos, request_qos, serves

PERIOD_S = 0.25  # how often the graph is looked at


class TopicDiscovery:
    """``requested``: graph name -> the name asked for (the contract knows that one).
    ``subscribe(topic, type_name, qos)`` makes the subscription and returns it, or None when
    it cannot. Call ``start()`` once, then ``poll()`` every PERIOD_S."""

    def __init__(
        self,
        node,
        requested: dict[str, str],
        subscribe: Callable[[str, str, object], object | None],
        depth: int,
    ):
        self.node, self.requested, self._subscribe = node, requested, subscribe
        self.depth = depth
        self.subscriptions: dict[str, object] = {}
        self.types: dict[str, str] = {}
        self.pending = [t for t in requested if requested[t] not in CONTRACT_TOPICS]
        self._provisional: set[str] = set()

    def start(self) -> None:
        """Subscribe the contract's topics at once, provisionally, then look at the graph."""
        for topic, name in self.requested.items():
            if name in CONTRACT_TOPICS:
                qos = contract_subscription_qos(name, self.depth)
                self._make(topic, CONTRACT_TOPICS[name], qos)
                self._provisional.add(topic)
        self.poll()

    def contract_name(self, topic: str) -> str:
        return self.requested.get(topic, topic)

    def offered(self, topic: str) -> list:
        """The QoS profiles of ``topic``'s publishers on the graph now."""
        return [info.qos_profile for info in self.node.get_publishers_info_by_topic(topic)]

    def _make(self, topic: str, type_name: str, qos) -> None:
        subscription = self._subscribe(topic, type_name, qos)
        if subscription is not None:
            self.subscriptions[topic], self.types[topic] = subscription, type_name

    def poll(self) -> None:
        """Rematch provisional subscriptions whose publishers appeared; subscribe the pending
        topics that have a publisher now."""
        for topic in list(self._provisional):
            offered = self.offered(topic)
            if not offered:
                continue
            self._provisional.discard(topic)
            subscription = self.subscriptions.get(topic)
            if subscription is None or all(serves(q, subscription.qos_profile) for q in offered):
                continue
            self.node.destroy_subscription(subscription)
            self._make(topic, self.types[topic], request_qos(offered, self.depth))
            self.node.get_logger().info(f"{topic}: QoS matched to its publishers")
        if not self.pending:
            return
        graph = dict(self.node.get_topic_names_and_types())
        for topic in list(self.pending):
            offered = self.offered(topic)
            if topic not in graph or not offered:
                continue
            self.pending.remove(topic)
            self._make(topic, graph[topic][0], request_qos(offered, self.depth))
