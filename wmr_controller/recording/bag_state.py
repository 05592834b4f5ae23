"""What a bag says happened to it: being written, closed, and the verdict of its run.

- While a ``BagWriter`` writes a folder it holds ``recorder.lock`` there (an ``flock``). The
  kernel drops the lock with the process, however it ends, so ``lock_state`` tells a bag in
  use (the lock is held) from one whose writer died without closing it (the file is there,
  unlocked). A clean close removes the file.
- The verdict is kept in ``metadata.yaml`` ``custom_data`` (``run_verdict``,
  ``run_verdict_reason``) and, as rosbag2 keeps its metadata, in the MCAP file's ``rosbag2``
  metadata record: ``recording`` while the bag is written, then ``complete`` (the run ended
  as planned), ``interrupted`` (stopped early: what ran is all there), ``contaminated`` (a
  foreign publisher wrote a topic of the run) or ``cut`` (the writer did not close the bag;
  ``bag_reindex`` made it whole but its end is lost).
- ``condition`` judges a bag for a tool that computes from it: the verdict, or ``truncated``
  when a file did not read to its end, ``in use`` and ``not closed`` from the lock. Tools
  refuse a bag whose condition is not ``usable`` unless told to take it partial.
"""

from __future__ import annotations

import fcntl
import os
from dataclasses import dataclass
from pathlib import Path

from .bag_metadata import read_metadata_file
from .errors import BagWriteError, PartialBagError

LOCK_FILE_NAME = "recorder.lock"
VERDICT_KEY, REASON_KEY = "run_verdict", "run_verdict_reason"
RECORDING, COMPLETE, INTERRUPTED = "recording", "complete", "interrupted"
CONTAMINATED, CUT = "contaminated", "cut"
VERDICTS = (COMPLETE, INTERRUPTED, CONTAMINATED, CUT)
TRUNCATED, IN_USE, NOT_CLOSED, UNKNOWN = "truncated", "in use", "not closed", "not recorded"
# What a tool may compute from without --allow-partial: everything that is there is right
USABLE = frozenset({COMPLETE, INTERRUPTED, UNKNOWN})
ALLOW_PARTIAL_HINT = "--allow-partial to use what it holds"


@dataclass(frozen=True)
class Verdict:
    """A run's verdict (one of VERDICTS, or RECORDING) and why, in a short phrase."""

    verdict: str
    reason: str = ""

    def text(self) -> str:
        return self.verdict + (f" ({self.reason})" if self.reason else "")


def with_verdict(custom_data: dict[str, str], verdict: Verdict) -> dict[str, str]:
    """``custom_data`` with ``verdict`` in it (the reason key only when there is one)."""
    out = {k: v for k, v in custom_data.items() if k not in (VERDICT_KEY, REASON_KEY)}
    out[VERDICT_KEY] = verdict.verdict
    if verdict.reason:
        out[REASON_KEY] = verdict.reason
    return out


def verdict_of(custom_data) -> Verdict | None:
    """The verdict ``custom_data`` holds, or None (a bag another tool wrote)."""
    if not isinstance(custom_data, dict) or VERDICT_KEY not in custom_data:
        return None
    return Verdict(str(custom_data[VERDICT_KEY]), str(custom_data.get(REASON_KEY) or ""))


def worst(first: Verdict, second: Verdict) -> Verdict:
    """Of two verdicts the one a reader must hear (cut, contaminated, interrupted, complete),
    the other's reason kept after it."""
    order = (CUT, CONTAMINATED, INTERRUPTED, COMPLETE, RECORDING)
    rank = {name: i for i, name in enumerate(order)}
    a, b = sorted((first, second), key=lambda v: rank.get(v.verdict, -1))
    reasons = [a.reason] + ([b.text()] if b.verdict not in (COMPLETE, a.verdict) else [])
    return Verdict(a.verdict, "; ".join(r for r in reasons if r))


# ---- the recorder's verdict ------------------------------------------------------------------
RUN_STATUSES = {"completed": COMPLETE, "failed": INTERRUPTED, "interrupted": INTERRUPTED}


def read_run_status(path: str) -> str | None:
    """The first word of the run's status file (run_closed_loop writes ``completed``,
    ``failed`` or ``interrupted`` there before it stops the recorder), or None."""
    if not path:
        return None
    try:
        words = Path(path).read_text(errors="replace").split()
    except OSError:
        return None
    return words[0] if words and words[0] in RUN_STATUSES else None


def foreign_publishers(publishers_seen: dict[str, set[str]]) -> str:
    """'' or, for each topic that more than one node published, 'TOPIC by A, B' (a topic of
    the run has one publisher: a second one wrote into it)."""
    return "; ".join(
        f"{topic} published by {', '.join(sorted(nodes))}"
        for topic, nodes in sorted(publishers_seen.items())
        if len(nodes) > 1
    )


class PublisherLedger:
    """The publishers a recorder saw on each contract topic, by endpoint: an endpoint whose
    node rmw had not named yet (a short run, a node already gone) counts as one publisher, and
    takes its node's name once the graph gives it."""

    UNNAMED = "an unnamed node"
    UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # rmw's name for an endpoint's node not (yet) known

    def __init__(self):
        self._endpoints: dict[str, dict[bytes, str]] = {}  # topic -> endpoint gid -> node

    def note(self, topic: str, endpoints) -> None:
        """``endpoints``: (gid, node namespace, node name) of the topic's publishers now."""
        seen = self._endpoints.setdefault(topic, {})
        for gid, namespace, name in endpoints:
            gid = bytes(gid)
            if name != self.UNKNOWN_NODE:
                seen[gid] = f"{namespace.rstrip('/')}/{name}"
            elif gid not in seen:
                seen[gid] = self.UNNAMED

    def nodes(self) -> dict[str, set[str]]:
        """Topic -> the publishing nodes (an unnamed endpoint as one more, with its gid)."""
        return {
            topic: {
                node if node != self.UNNAMED else f"{node} ({gid.hex()[:8]})"
                for gid, node in seen.items()
            }
            for topic, seen in self._endpoints.items()
        }


def recorder_verdict(
    failure: str | None, run_status: str | None, publishers_seen: dict[str, set[str]]
) -> Verdict:
    """The verdict a recorder closes its bag with: interrupted by its own failure or by its
    run's (``run_status``), else complete; contaminated above either when a topic had a
    second publisher."""
    if failure:
        verdict = Verdict(INTERRUPTED, failure)
    elif run_status is not None and RUN_STATUSES[run_status] != COMPLETE:
        verdict = Verdict(INTERRUPTED, f"the run {run_status}")
    else:
        verdict = Verdict(COMPLETE)
    foreign = foreign_publishers(publishers_seen)
    return worst(Verdict(CONTAMINATED, foreign), verdict) if foreign else verdict


# ---- the writer's lock ------------------------------------------------------------------------
class BagLock:
    """The lock a writer holds on its bag folder; ``release()`` at a clean close."""

    def __init__(self, folder: Path):
        self.path = Path(folder) / LOCK_FILE_NAME
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            fcntl.flock(self._fd, fcntl.LOCK_EX)
            os.write(self._fd, f"{os.getpid()}\n".encode())
        except OSError as exc:
            raise BagWriteError(f"cannot create {self.path}: {exc.strerror}") from None

    def release(self) -> None:
        """Remove the lock file, then let the lock go (nobody sees it unlocked on the way)."""
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        finally:
            os.close(self._fd)
            self._fd = None


def lock_state(folder) -> tuple[str, str] | None:
    """(IN_USE or NOT_CLOSED, why) from ``folder``'s lock file; None when there is none."""
    path = Path(folder) / LOCK_FILE_NAME
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.read(fd, 32).decode(errors="replace").strip() or "?"
            return IN_USE, f"being recorded (process {pid} holds {LOCK_FILE_NAME})"
        return NOT_CLOSED, "its recorder ended without closing it (bag_reindex makes it whole)"
    finally:
        os.close(fd)


# ---- a bag judged for a tool ----------------------------------------------------------------
@dataclass(frozen=True)
class Condition:
    """How a bag is, for a tool that computes from it (``state`` is a verdict, TRUNCATED,
    IN_USE, NOT_CLOSED or UNKNOWN)."""

    state: str
    reason: str = ""

    @property
    def usable(self) -> bool:
        return self.state in USABLE

    def line(self) -> str:
        return f"bag verdict: {self.state}" + (f" ({self.reason})" if self.reason else "")


def condition(path, incomplete: list[str] = ()) -> Condition:
    """The condition of the bag at ``path`` (a folder or an .mcap file); ``incomplete``: the
    reader's warnings about files that did not read to their end."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    locked = lock_state(folder)
    if locked is not None:
        return Condition(*locked)
    if incomplete:
        return Condition(TRUNCATED, incomplete[0])
    verdict = None
    if path.is_dir():
        try:
            verdict = verdict_of(read_metadata_file(path).get("custom_data"))
        except (ValueError, OSError):
            verdict = None
    if verdict is None:
        return Condition(UNKNOWN)
    if verdict.verdict == RECORDING:  # never closed, yet nobody holds it: a crash
        return Condition(NOT_CLOSED, "its metadata.yaml still says recording")
    return Condition(verdict.verdict, verdict.reason)


def require_usable(condition: Condition, bag, allow_partial: bool) -> Condition:
    """``condition``, or PartialBagError (one line naming the bag and its verdict) for a bag
    a tool must not compute from unless ``allow_partial``."""
    if not (condition.usable or allow_partial):
        raise PartialBagError(f"{bag}: {condition.line()}: {ALLOW_PARTIAL_HINT}")
    return condition
