"""rclpy QoS profiles of the topic contract (wmr_controller.common.topics), and the graph
queries the nodes' readiness rests on."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from wmr_controller.common.topics import BEST_EFFORT_TOPICS, CONTRACT
from wmr_controller.recording.player_wait import TopicMatch, WaitRequirement, fully_qualified, unmet


def contract_qos(topic: str) -> QoSProfile:
    """The QoS the contract gives ``topic`` (its default name)."""
    t = CONTRACT[topic]
    return QoSProfile(
        depth=t.depth,
        reliability=ReliabilityPolicy.RELIABLE if t.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if t.latched else DurabilityPolicy.VOLATILE,
    )


def contract_subscription_qos(topic: str, depth: int = 10) -> QoSProfile:
    """What a recorder-like subscriber asks of a contract topic before it has seen its
    publishers: reliable (best effort for /clock, which a simulator may offer so), transient
    local for the latched topics, ``depth``; rematched to the publishers once seen."""
    t = CONTRACT[topic]
    best_effort = topic in BEST_EFFORT_TOPICS
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if t.latched else DurabilityPolicy.VOLATILE,
    )


def matched_both_ways(publisher, subscriptions) -> bool:
    """``publisher`` counts a reader and each of ``subscriptions`` (the in-process readers of
    its topic) counts a writer. A writer counts a reader before the reader knows the writer,
    and a reliable volatile reader drops what arrives in between: only both sides matched
    make a publication certain to arrive."""
    readers = [s for s in subscriptions if s.topic_name == publisher.topic_name]
    return (
        publisher.get_subscription_count() > 0
        and bool(readers)
        and all(s.get_publisher_count() > 0 for s in readers)
    )


def serves(offered: QoSProfile, requested: QoSProfile) -> bool:
    """Whether a publisher offering ``offered`` matches a subscription requesting
    ``requested`` (DDS request-offered rules for reliability and durability)."""
    if requested.reliability == ReliabilityPolicy.RELIABLE and (
        offered.reliability == ReliabilityPolicy.BEST_EFFORT
    ):
        return False
    return not (
        requested.durability == DurabilityPolicy.TRANSIENT_LOCAL
        and offered.durability == DurabilityPolicy.VOLATILE
    )


def graph_subscribers(node, publisher) -> tuple[list[str], list[str]]:
    """The nodes ``node``'s graph shows subscribing to ``publisher``'s topic, fully qualified,
    one entry per subscription: (QoS-compatible with the publisher, incompatible). Reliability
    and durability decide a match here (deadline and liveliness are never set by our nodes)."""
    compatible, incompatible = [], []
    for info in node.get_subscriptions_info_by_topic(publisher.topic_name):
        side = compatible if serves(publisher.qos_profile, info.qos_profile) else incompatible
        side.append(fully_qualified(info.node_name, info.node_namespace))
    return compatible, incompatible


def topic_match(node, publisher, with_subscribers: bool = True) -> TopicMatch:
    """``publisher``'s match state as recording/player_wait.py judges it: the subscriptions it
    has matched and (``with_subscribers``) the compatible ones the graph shows."""
    nodes = tuple(graph_subscribers(node, publisher)[0]) if with_subscribers else ()
    return TopicMatch(publisher.topic_name, publisher.get_subscription_count(), nodes)


def readers_unmatched(node, publishers, readers) -> list[str]:
    """What keeps the nodes ``readers`` (``name`` or ``/ns/name``) from being matched readers
    of ``publishers`` (``node``'s), by the player's rule (recording/player_wait.py): each
    subscribes to at least one of their topics on the graph, and on each such topic the
    publisher has matched every QoS-compatible subscription the graph shows. Empty: they are,
    so nothing published from now on is lost to them (a writer sends to matched readers only)."""
    if not readers:
        return []
    matches = [topic_match(node, publisher) for publisher in publishers]
    return unmet(WaitRequirement(0, tuple(readers)), matches)


def publishers_on(node, topic: str) -> int:
    """Publishers of ``topic`` as ``node``'s remap rules name it: rclpy's count_publishers
    does not remap, so a loop remapped to ``/robot1/odom`` would never see its plant."""
    return node.count_publishers(node.resolve_topic_name(topic))
