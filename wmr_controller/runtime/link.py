"""What the ``link`` relay does to each message, without ROS: seeded drop, delay, jitter,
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
import math
import random
from dataclasses import dataclass, field, fields

from wmr_controller.common.errors import ConfigError

NS = 1_000_000_000
JITTER_DISTRIBUTIONS = ("uniform", "gaussian")
RATES = ("drop_rate", "duplicate_rate", "reorder_rate")


@dataclass
class LinkSettings:
    delay: float = 0.0  # minimum latency [s]
    jitter: float = 0.0  # scale of the extra latency [s]
    jitter_distribution: str = "uniform"
    drop_rate: float = 0.0
    duplicate_rate: float = 0.0
    reorder_rate: float = 0.0

    def __post_init__(self):
        for name in ("delay", "jitter", *RATES):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"link.{name}: expected a number, got {value!r}")
            if not math.isfinite(value) or value < 0.0:
                raise ConfigError(f"link.{name}: must be finite and >= 0, got {value}")
            if name in RATES and value > 1.0:
                raise ConfigError(f"link.{name}: must be in [0, 1], got {value}")
        if self.jitter_distribution not in JITTER_DISTRIBUTIONS:
            raise ConfigError(
                f"link.jitter_distribution: unknown {self.jitter_distribution!r} "
                f"(expected one of: {', '.join(JITTER_DISTRIBUTIONS)})"
            )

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
