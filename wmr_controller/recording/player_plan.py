"""The player's decisions, without ROS: which topics it plays, with what QoS, how it ends.

- ``plan_topics``: every topic of the bag with messages, after the ``topics`` filter and
  ``remap``, unless it cannot be published (a type that is not installed, an encoding that
  is not CDR); each skipped topic keeps its reason. ``refusal`` says why the player must not
  start: nothing playable, or a topic named in ``topics`` that is not played.
- ``offered_qos``: the publishers offer what the recorded publishers offered.
- ``ending``: the exit code and the last line from what was played and acknowledged.

Exit codes: 0 played and acknowledged; 1 not played, its subscribers missing; 2 bad
parameters or nothing to play (no bag, no playable topic, a requested topic not playable);
3 played but not acknowledged by every subscriber.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from . import qos_profiles

EXIT_PLAYED, EXIT_NOT_PLAYED, EXIT_BAD_INPUT, EXIT_NOT_ACKNOWLEDGED = 0, 1, 2, 3
PUBLISHABLE_ENCODINGS = frozenset({"cdr"})  # what rclpy publishes raw
PUBLISHER_DEPTH = 1000  # KEEP_LAST history of each publisher: what a slow subscriber can lag...
MAX_PUBLISHER_DEPTH = 10_000  # ...raised to a topic's message count, up to this
CLOCK = "/clock"


@dataclass(frozen=True)
class BagTopic:
    """A topic as the bag holds it; ``installed``: its message type can be published here."""

    name: str
    type_name: str
    encoding: str
    message_count: int
    installed: bool
    offered_qos_profiles: str = ""  # the channel's offered_qos_profiles text


@dataclass
class TopicPlan:
    """Bag topic -> the name it is published on, and bag topic -> why it is not played."""

    played: dict[str, str] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)

    def skip(self, topic: str, reason: str) -> None:
        self.played.pop(topic, None)
        self.skipped[topic] = reason


def plan_topics(
    topics: list[BagTopic], only: set[str], remaps: dict[str, str], publish_clock: bool
) -> TopicPlan:
    """What the player plays of ``topics`` (see the module docstring)."""
    plan = TopicPlan()
    for t in topics:
        if only and t.name not in only:
            continue
        if publish_clock and t.name == CLOCK:
            plan.skip(t.name, "publish_clock is set: the player publishes /clock itself")
        elif t.encoding not in PUBLISHABLE_ENCODINGS:
            only_cdr = ", ".join(sorted(PUBLISHABLE_ENCODINGS))
            why = f"message encoding {t.encoding!r} cannot be published (only {only_cdr})"
            plan.skip(t.name, why)
        elif not t.installed:
            plan.skip(t.name, f"message type {t.type_name or '?'} is not installed")
        elif t.message_count == 0:
            plan.skip(t.name, "no message in the bag")
        else:
            plan.played[t.name] = remaps.get(t.name, t.name)
    for name in sorted(only - {t.name for t in topics}):
        plan.skipped[name] = "not in the bag"
    return plan


def refusal(plan: TopicPlan, only: set[str], bag: str) -> str | None:
    """Why the player must not start with ``plan`` (one line), or None."""
    missing = sorted(only & set(plan.skipped))
    if missing:
        return f"{bag}: topics {', '.join(missing)} cannot be played: " + "; ".join(
            f"{t}: {plan.skipped[t]}" for t in missing
        )
    if not plan.played:
        why = "; ".join(f"{t}: {r}" for t, r in sorted(plan.skipped.items())) or "no topic"
        return f"{bag}: nothing to play ({why})"
    return None


@dataclass(frozen=True)
class OfferedQos:
    """What a player publisher offers: reliable unless every recorded publisher was best
    effort, transient local only if all were; a KEEP_LAST history of ``depth``."""

    reliable: bool
    latched: bool
    depth: int


def offered_qos(offered_qos_profiles: str, message_count: int) -> OfferedQos:
    """The history holds the topic's messages (at least PUBLISHER_DEPTH, at most
    MAX_PUBLISHER_DEPTH), so a subscriber that falls behind gets them retransmitted instead
    of losing the oldest."""
    try:
        offered = qos_profiles.parse_qos_profiles(offered_qos_profiles)
    except ValueError:
        offered = []
    best_effort = bool(offered) and all(p.reliability == "best_effort" for p in offered)
    latched = bool(offered) and all(p.durability == "transient_local" for p in offered)
    depth = min(max(PUBLISHER_DEPTH, message_count), MAX_PUBLISHER_DEPTH)
    return OfferedQos(not best_effort, latched, depth)


@dataclass(frozen=True)
class TopicReport:
    """One published topic at the end: messages published, subscriptions matched when
    playing started, whether every reliable one acknowledged everything."""

    published: int
    matched: int
    acknowledged: bool


def report_lines(report: dict[str, TopicReport], ack_timeout_s: float) -> list[tuple[bool, str]]:
    """(all acknowledged, line) per published topic, for the log."""
    lines = []
    for topic, entry in report.items():
        line = f"{topic}: published {entry.published}, {entry.matched} subscriptions matched"
        if not entry.acknowledged:
            line += f", NOT all acknowledged in {ack_timeout_s} s"
        lines.append((entry.acknowledged, line))
    return lines


def ending(report: dict[str, TopicReport], ack_timeout_s: float) -> tuple[int, str | None]:
    """(exit code, the line for stderr or None) once the bag was played."""
    unacknowledged = [t for t, entry in report.items() if not entry.acknowledged]
    if unacknowledged:
        return EXIT_NOT_ACKNOWLEDGED, (
            f"player: played, but not acknowledged by every subscriber within "
            f"{ack_timeout_s} s (messages may be lost): {', '.join(unacknowledged)}"
        )
    return EXIT_PLAYED, None
