"""When may the player start? Its subscribers, counted per published topic: no ROS here.

The node samples, for each topic it will publish, how many subscriptions its publisher has
matched and which nodes the graph shows with a QoS-compatible subscription on that topic
(``TopicMatch``); ``unmet`` says what is still missing, so the node plays once it is empty.

The requirements (``WaitRequirement``):

- ``min_subscribers`` AUTO (the default): somebody subscribes to at least one played topic,
  and every played topic that has subscriptions on the graph has matched each of them; a
  topic nobody subscribes to is played without waiting. ``Waiter`` adds that the graph's
  subscriptions stay the same for ``SETTLE_S`` before it plays, so the other subscriptions
  of a subscriber that is still starting are waited for too.
- ``min_subscribers`` N >= 1: every published topic has matched at least N subscriptions
  (0 = do not count).
- ``nodes``: each named node (``name`` or fully qualified ``/ns/name``) has a compatible
  subscription on at least one published topic, and on each such topic the publisher has
  matched every compatible subscription the graph shows (the graph cannot say which
  subscription was matched, so all of them must be: a conservative test).

A publisher that has matched a reliable subscription delivers every message it publishes
from then on (retransmitting until acknowledged), so matching is the condition to wait for.
"""

from dataclasses import dataclass

AUTO = -1  # wait_for_subscribers: the subscribers the graph shows (see the module docstring)
SETTLE_S = 0.5  # AUTO: the graph's subscriptions unchanged this long before playing
NOBODY = "nobody subscribes to any played topic"


@dataclass(frozen=True)
class WaitRequirement:
    min_subscribers: int = AUTO
    nodes: tuple[str, ...] = ()

    @property
    def waits(self) -> bool:
        return self.min_subscribers != 0 or bool(self.nodes)


@dataclass(frozen=True)
class TopicMatch:
    """One published topic: matched subscription count and compatible subscriber nodes."""

    topic: str
    matched: int
    subscriber_nodes: tuple[str, ...] = ()  # fully qualified, one entry per subscription


def fully_qualified(name: str, namespace: str) -> str:
    """``('listener', '/robot')`` -> ``'/robot/listener'``; ``('a', '/')`` -> ``'/a'``."""
    return f"{namespace.rstrip('/')}/{name}"


def _is(node: str, wanted: str) -> bool:
    return node == wanted if wanted.startswith("/") else node.rsplit("/", 1)[-1] == wanted


def unmet(requirement: WaitRequirement, matches: list[TopicMatch]) -> list[str]:
    """What is still missing, one short phrase each; empty when the player may start."""
    missing = []
    if requirement.min_subscribers == AUTO:
        missing += _unmet_auto(matches)
    if requirement.min_subscribers > 0:
        for m in matches:
            if m.matched < requirement.min_subscribers:
                missing.append(f"{m.topic} has {m.matched}/{requirement.min_subscribers}")
    for wanted in requirement.nodes:
        topics = [m for m in matches if any(_is(n, wanted) for n in m.subscriber_nodes)]
        if not topics:
            missing.append(f"node {wanted} subscribes to none of the topics")
            continue
        for m in topics:
            if m.matched < len(m.subscriber_nodes):
                missing.append(
                    f"{m.topic} has {m.matched}/{len(m.subscriber_nodes)} (node {wanted})"
                )
    return missing


def _unmet_auto(matches: list[TopicMatch]) -> list[str]:
    if not any(m.matched or m.subscriber_nodes for m in matches):
        return [NOBODY]
    return [
        f"{m.topic} has {m.matched}/{len(m.subscriber_nodes)}"
        for m in matches
        if m.matched < len(m.subscriber_nodes)
    ]


class Waiter:
    """``unmet`` over time: with AUTO, also until the graph's subscriptions on the played
    topics have not changed for ``settle_s`` (``now_s``: a monotonic clock)."""

    def __init__(self, requirement: WaitRequirement, settle_s: float = SETTLE_S):
        self.requirement, self.settle_s = requirement, settle_s
        self._seen: tuple | None = None
        self._since = 0.0

    def missing(self, matches: list[TopicMatch], now_s: float) -> list[str]:
        missing = unmet(self.requirement, matches)
        if self.requirement.min_subscribers != AUTO:
            return missing
        seen = tuple((m.topic, tuple(sorted(m.subscriber_nodes))) for m in matches)
        if seen != self._seen:
            self._seen, self._since = seen, now_s
        if not missing and now_s - self._since < self.settle_s:
            return ["the graph's subscriptions are still changing"]
        return missing


def timeout_hint(requirement: WaitRequirement) -> str:
    """What to change when the wait timed out: the parameters that decide it."""
    if requirement.nodes:
        return "check wait_for_nodes, or a longer wait_timeout"
    return "wait_for_subscribers:=0 plays without them, or a longer wait_timeout"


def graph_note(topic: str, matched: int, compatible: list[str], incompatible: list[str]) -> str:
    """How the graph sees a played topic short of matched subscriptions (``matched`` by the
    publisher): the subscriber nodes it shows, QoS-compatible with the player's publisher or
    not, so a failed wait says whether nobody subscribed, the QoS did not fit, or DDS had not
    matched a subscription the graph already shows."""
    if not compatible and not incompatible:
        return f"{topic}: no subscription on the graph"
    parts = [*compatible, *(f"{n} (QoS incompatible)" for n in incompatible)]
    note = f"{topic}: the graph shows {', '.join(parts)}"
    unmatched = len(compatible) - matched
    return note + (f" ({unmatched} compatible, not matched)" if unmatched > 0 else "")


def parse_node_names(entries) -> tuple[str, ...]:
    """Non-empty node names, stripped; ValueError naming an entry that is not a node name."""
    names = []
    for entry in entries:
        name = str(entry).strip()
        if not name:
            continue
        base = name.rstrip("/").rsplit("/", 1)[-1]
        if not base or not all(c.isalnum() or c == "_" for c in base) or base[0].isdigit():
            raise ValueError(f"wait_for_nodes: {entry!r} is not a node name")
        names.append(name)
    return tuple(names)
