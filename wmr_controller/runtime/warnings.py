"""Counted, throttled warnings of the node cores (pure: any logger)."""

from __future__ import annotations

import math
import time
from collections import defaultdict


class ThrottledWarnings:
    """Counts refusals per kind and logs each (kind, cause) at most once per ``period`` wall
    seconds: a new cause of the same kind (odometry gone stale after none had come) is
    logged at once, a repeated one is only counted."""

    def __init__(self, logger, period: float = 2.0):
        self.logger = logger
        self.period = period
        self.counts: dict[str, int] = defaultdict(int)
        self._last: dict[tuple[str, str | None], float] = {}

    def warn(self, kind: str, text: str, cause: str | None = None) -> None:
        self.counts[kind] += 1
        now = time.monotonic()
        key = (kind, cause)
        if now - self._last.get(key, -math.inf) >= self.period:
            self._last[key] = now
            self.logger.warning(f"{text} [{kind}: {self.counts[kind]} so far]")
