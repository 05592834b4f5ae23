"""What the ``lossy_link`` relay does to each message, without ROS: seeded drop, delay, jitter,
duplicate and reorder decisions, and the queue of messages waiting for their release time.

Per offered message, in this order (the random draws are made for every message, used or not,
so message i's decisions depend only on the seed, i and the rates):

- dropped with probability ``drop_rate`` (nothing else happens to it);
- released at ``now + delay + extra`` where ``extra`` >= 0 is the jitter: ``uniform``:
  extra ~ U(0, jitter); ``gaussian``: extra = |N(0, jitter^2)| (half-normal, mean
  jitter sqrt(2/pi)). ``delay`` is thus the minimum latency. Messages are released in order of
  release time, so a jitter larger than the inter-arrival time also reorders;
- duplicated with probability ``duplicate_rate``: a second copy with its own jitter draw;
- held with probability ``reorder_rate``: not scheduled until the next message that passes,
  then released right after it (the pair is swapped). A message that releases a held one is
  never held itself, so swaps are of neighbours. A held message waits however long the next
  passing message takes (through a total outage too).

Times are integer nanoseconds on whatever monotonic clock the caller uses.
"""

from __future__ import annotations

import heapq
import random
from dataclasses import dataclass, field, fields, replace

from wmr_controller.common.constants import NS
from wmr_controller.common.params import NodeSpec, choice, double, integer_param, string

JITTER_DISTRIBUTIONS = ("uniform", "gaussian")
RATES = ("drop_rate", "duplicate_rate", "reorder_rate")
SETTINGS = ("delay", "jitter", "jitter_distribution", *RATES)


@dataclass
class LinkSettings:
    delay: float = 0.0  # minimum latency [s]
    jitter: float = 0.0  # scale of the extra latency [s]
    jitter_distribution: str = "uniform"
    drop_rate: float = 0.0
    duplicate_rate: float = 0.0
    reorder_rate: float = 0.0

    def __post_init__(self):
        spec = link_spec().by_name
        for name in SETTINGS:
            checked = replace(spec[name], name=f"link.{name}").check(getattr(self, name))
            object.__setattr__(self, name, checked)

    def replaced(self, **changes) -> LinkSettings:
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(changes)
        return LinkSettings(**values)


@dataclass
class LinkCounts:
    offered: int = 0
    dropped: int = 0
    duplicated: int = 0
    held: int = 0
    released: int = 0


@dataclass(order=True)
class _Pending:
    release_ns: int
    seq: int
    message: object = field(compare=False)


class LinkCore:
    """``offer(message, now_ns)`` each arriving message; ``release(now_ns)`` returns those due."""

    def __init__(self, settings: LinkSettings, seed: int = 0):
        self.settings = settings
        self.rng = random.Random(seed)
        self.counts = LinkCounts()
        self._queue: list[_Pending] = []
        self._held: object | None = None
        self._has_held = False
        self._seq = 0

    def configure(self, **changes) -> None:
        """New settings (validated as a whole) from the next offered message on."""
        self.settings = self.settings.replaced(**changes)

    def _extra_ns(self, u: float, g: float) -> int:
        s = self.settings
        extra = s.jitter * u if s.jitter_distribution == "uniform" else abs(s.jitter * g)
        return int(round((s.delay + extra) * NS))

    def _schedule(self, message, release_ns: int) -> None:
        heapq.heappush(self._queue, _Pending(release_ns, self._seq, message))
        self._seq += 1

    def offer(self, message, now_ns: int) -> None:
        s, rng = self.settings, self.rng
        u_drop, u_dup, u_hold = rng.random(), rng.random(), rng.random()
        u1, g1, u2, g2 = rng.random(), rng.gauss(0.0, 1.0), rng.random(), rng.gauss(0.0, 1.0)
        self.counts.offered += 1
        if u_drop < s.drop_rate:
            self.counts.dropped += 1
            return
        release_ns = now_ns + self._extra_ns(u1, g1)
        if self._has_held:  # this one passes and takes the held one with it, right after
            self._schedule(message, release_ns)
            self._schedule(self._held, release_ns)
            self._held, self._has_held = None, False
        elif u_hold < s.reorder_rate:
            self._held, self._has_held = message, True
            self.counts.held += 1
        else:
            self._schedule(message, release_ns)
        if u_dup < s.duplicate_rate:
            self.counts.duplicated += 1
            self._schedule(message, now_ns + self._extra_ns(u2, g2))

    def release(self, now_ns: int) -> list:
        """The messages whose release time is <= now_ns, in release order."""
        out = []
        while self._queue and self._queue[0].release_ns <= now_ns:
            out.append(heapq.heappop(self._queue).message)
        self.counts.released += len(out)
        return out

    def next_release_ns(self) -> int | None:
        return self._queue[0].release_ns if self._queue else None

    @property
    def pending(self) -> int:
        """Messages queued for release (a held message is not counted)."""
        return len(self._queue)


def link_spec() -> NodeSpec:
    """``lossy_link``'s parameters."""
    rate = "Probability that a message is {} (0 to 1)"
    return NodeSpec(
        "lossy_link",
        "A lossy, late relay from input_topic to output_topic (serialized bytes, seeded "
        "decisions), for fault tests.",
        (
            string("input_topic", "/link_in", "Topic relayed from", read_only=True),
            string("output_topic", "/link_out", "Topic relayed to", read_only=True),
            string(
                "message_type",
                "std_msgs/msg/Float64MultiArray",
                "Type of both topics, pkg/msg/Type",
                read_only=True,
            ),
            double("delay", 0.0, "Minimum latency added to each message", "s", 0.0, 60.0),
            double("jitter", 0.0, "Scale of the random extra latency", "s", 0.0, 60.0),
            choice(
                "jitter_distribution",
                "uniform",
                JITTER_DISTRIBUTIONS,
                "Extra latency: uniform U(0, jitter) or gaussian |N(0, jitter^2)|",
            ),
            double("drop_rate", 0.0, rate.format("dropped"), "", 0.0, 1.0),
            double("duplicate_rate", 0.0, rate.format("sent twice"), "", 0.0, 1.0),
            double("reorder_rate", 0.0, rate.format("held until after the next one"), "", 0.0, 1.0),
            integer_param("seed", 0, "Seed of the random decisions", "", 0, 2**31 - 1, True),
            double(
                "poll_period", 0.001, "Release timer period while messages wait", "s", 1e-4, 1.0
            ),
            integer_param("qos_depth", 10, "History depth of both sides", "", 1, 10000, True),
        ),
        example="lossy_link --ros-args -p input_topic:=/odom_raw -p output_topic:=/odom "
        "-p message_type:=nav_msgs/msg/Odometry -p drop_rate:=0.2",
    )
