"""rclpy QoS profiles of the topic contract (wmr_controller.common.topics), and the graph
queries the nodes' readiness rests on."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from wmr_controller.common.topics import BEST_EFFORT_TOPICS, CONTRACT
from wmr_controller.recording.player_wait import TopicMatch, WaitRequirement, fully_qualified, unmet
from wmr_controller.recording.qos_profiles import QosProfileRecord


def profile(reliable: bool, latched: bool, depth: int) -> QoSProfile:
    """KEEP_LAST ``depth``, reliable or best effort, transient local or volatile."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def contract_qos(topic: str) -> QoSProfile:
    """The QoS the contract gives ``topic`` (its default name)."""
    t = CONTRACT[topic]
    return profile(t.reliable, t.latched, t.depth)


def contract_subscription_qos(topic: str, depth: int = 10) -> QoSProfile:
    """What a recorder-like subscriber asks of a contract topic before it has seen its
    publishers: reliable (best effort for /clock, which a simulator may offer so), transient
    local for the latched topics, ``depth``; rematched to the publishers once seen."""
    return profile(topic not in BEST_EFFORT_TOPICS, CONTRACT[topic].latched, depth)


def request_qos(offered: list[QoSProfile], depth: int) -> QoSProfile:
    """What a subscriber asks of publishers offering ``offered`` (as rosbag2 does): reliable
    and transient local only when every one of them offers it; KEEP_LAST ``depth``."""
    reliable = bool(offered) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = bool(offered) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered
    )
    return profile(reliable, latched, depth)


def offered_record(qos: QoSProfile, contract_topic: str | None = None) -> QosProfileRecord:
    """A publisher's QoS as the graph reports it, as rosbag2 records it. Discovery does not
    carry the history: for a topic of the contract (``contract_topic``, its default name),
    whose publishers offer the contract's depth, that depth is recorded instead of
    rmw's 'unknown, 0'."""

    def name(policy) -> str:
        return str(getattr(policy, "name", policy)).lower()

    history, depth = name(qos.history), int(qos.depth)
    if qos.history == HistoryPolicy.UNKNOWN and contract_topic in CONTRACT:
        history, depth = "keep_last", CONTRACT[contract_topic].depth
    return QosProfileRecord(
        history=history,
        depth=depth,
        reliability=name(qos.reliability),
        durability=name(qos.durability),
        deadline_ns=qos.deadline.nanoseconds,
        lifespan_ns=qos.lifespan.nanoseconds,
        liveliness=name(qos.liveliness),
        liveliness_lease_duration_ns=qos.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions),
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
