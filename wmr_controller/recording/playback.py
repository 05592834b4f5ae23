"""Playback scheduling, topic filter and remapping: no ROS, so it can be tested alone.

``play`` publishes each message at ``start + (log_time - first_log_time) / rate`` on a
monotonic clock: it sleeps until shortly before the target and spin-waits the last
stretch, which keeps the error well under a millisecond on an idle machine. The error
(publish call time minus target) of every message is kept in ``TimingStats``.
"""

import os
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from wmr_controller.common.constants import NS

# Spin-wait this long before each target instead of sleeping. Short: on a busy machine a
# long spin uses up the time slice and gets the process preempted at the worst moment.
SPIN_TAIL_NS = 200_000
MAX_SLEEP_S = 0.1  # sleep in slices so a stop request is seen promptly
READ_AHEAD = 4096  # messages read ahead while waiting
READ_AHEAD_MARGIN_NS = 4_000_000  # only read ahead while the next target is this far off


def parse_remaps(entries: Iterable[str]) -> dict[str, str]:
    """``['/a:=/b', ...]`` -> ``{'/a': '/b'}``; ValueError naming a malformed entry."""
    remaps: dict[str, str] = {}
    for entry in entries:
        source, separator, target = entry.partition(":=")
        if not separator or not source.strip() or not target.strip():
            raise ValueError(f"remap entry {entry!r} is not of the form 'from:=to'")
        remaps[source.strip()] = target.strip()
    return remaps


@dataclass
class TimingStats:
    """Publish-time error (ns) of each scheduled message: actual minus target."""

    errors_ns: list[int] = field(default_factory=list)
    published: int = 0

    def percentile_ns(self, q: float) -> int:
        if not self.errors_ns:
            return 0
        ordered = sorted(self.errors_ns)
        return ordered[min(len(ordered) - 1, int(q / 100.0 * len(ordered)))]

    def summary(self) -> dict[str, float]:
        """p50 / p99 / max error in microseconds."""
        return {
            "messages": self.published,
            "p50_us": self.percentile_ns(50) / 1e3,
            "p99_us": self.percentile_ns(99) / 1e3,
            "max_us": (max(self.errors_ns) if self.errors_ns else 0) / 1e3,
        }


def reduce_timer_slack() -> None:
    """Ask Linux for 1 us timer slack (default 50 us) so sleeps end closer to their target."""
    try:
        import ctypes

        ctypes.CDLL(None).prctl(29, 1000, 0, 0, 0)  # PR_SET_TIMERSLACK
    except (OSError, AttributeError):
        pass


class RealtimePriority:
    """Context manager: run the calling thread SCHED_FIFO at ``priority`` (1-99), then
    restore its previous policy. ``priority`` 0 does nothing. ``error`` tells why it could
    not be applied (for example missing CAP_SYS_NICE)."""

    def __init__(self, priority: int):
        self.priority, self.error, self._previous = int(priority), None, None

    def __enter__(self):
        if self.priority > 0:
            try:
                self._previous = (os.sched_getscheduler(0), os.sched_getparam(0))
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(min(self.priority, 99)))
            except (OSError, AttributeError) as exc:
                self._previous, self.error = None, str(exc)
        return self

    def __exit__(self, *exc_info):
        if self._previous is not None:
            os.sched_setscheduler(0, *self._previous)


def wait_until(target_ns: int, now_ns=time.perf_counter_ns, should_stop=lambda: False) -> bool:
    """Block until ``now_ns() >= target_ns``; False if ``should_stop()`` turned true first."""
    while True:
        remaining = target_ns - now_ns()
        if remaining <= SPIN_TAIL_NS:
            break
        if should_stop():
            return False
        time.sleep(min((remaining - SPIN_TAIL_NS) / NS, MAX_SLEEP_S))
    while now_ns() < target_ns:
        pass
    return True


class ClockTick:
    """A /clock message to publish before the bag message of the same log time."""

    __slots__ = ("log_time_ns",)

    def __init__(self, log_time_ns: int):
        self.log_time_ns = log_time_ns


def with_clock_ticks(messages: Iterable, period_ns: int):
    """``messages`` with a ClockTick before the first and then before each message at least
    ``period_ns`` of log time after the last tick (publish_clock)."""
    next_tick_ns = None
    for message in messages:
        if next_tick_ns is None or message.log_time_ns >= next_tick_ns:
            next_tick_ns = message.log_time_ns + period_ns
            yield ClockTick(message.log_time_ns)
        yield message


def play(
    messages: Iterable,
    publish: Callable[[object], None],
    rate: float = 1.0,
    should_stop: Callable[[], bool] = lambda: False,
    now_ns: Callable[[], int] = time.perf_counter_ns,
) -> TimingStats:
    """Call ``publish(message)`` for each message (anything with ``log_time_ns``) on time.

    ``rate`` scales bag time (2.0 = twice as fast); ``rate <= 0`` publishes as fast as
    possible. Time spent waiting is used to read ahead (up to READ_AHEAD messages), so an
    occasional slow read (a chunk being inflated) does not make a message late. Returns the
    timing statistics; stops early when ``should_stop()`` is true.
    """
    stats = TimingStats()
    source = iter(messages)
    ahead: deque = deque()
    start_ns = first_log_ns = None
    while True:
        if not ahead:
            message = next(source, None)
            if message is None:
                break
            ahead.append(message)
        message = ahead.popleft()
        if should_stop():
            break
        if rate > 0:
            if start_ns is None:
                start_ns, first_log_ns = now_ns(), message.log_time_ns
            target = start_ns + int((message.log_time_ns - first_log_ns) / rate)
            while len(ahead) < READ_AHEAD and target - now_ns() > READ_AHEAD_MARGIN_NS:
                following = next(source, None)
                if following is None:
                    break
                ahead.append(following)
            if not wait_until(target, now_ns, should_stop):
                break
            stats.errors_ns.append(now_ns() - target)
        publish(message)
        stats.published += 1
    return stats
