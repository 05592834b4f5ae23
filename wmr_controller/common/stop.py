"""A stop asked by SIGINT or SIGTERM, caught from a process's first line on."""

from __future__ import annotations

import faulthandler
import signal

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
STACKS_SIGNAL = signal.SIGUSR1  # every thread's Python stack on stderr (a stop that hangs)


class StopRequest:
    """The handler of the stop signals: it only records the first one.

    A handler runs in the main thread between two bytecodes of whatever that thread is doing;
    one that took a lock (completing an rclpy Future does) could interrupt the holder of that
    very lock and wait for it for ever. The node's loop polls ``requested`` instead.
    """

    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self, signum: int, _frame=None) -> None:
        if self.signum is None:
            self.signum = signum

    @property
    def requested(self) -> bool:
        return self.signum is not None


STOP = StopRequest()


def catch_stop_signals() -> StopRequest:
    """Make ``STOP`` the handler of SIGINT and SIGTERM (again: a signal already recorded is
    kept). A node's launcher calls it before its imports: a script's background job starts with
    SIGINT ignored, and a Ctrl-C while the node was still starting was lost (the node ran on
    until the script killed it). SIGUSR1 then writes the stack of every thread on stderr: what
    scripts/run_closed_loop.sh asks of a node that has not stopped before it kills it."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, STOP)
    faulthandler.register(STACKS_SIGNAL, all_threads=True)
    return STOP
