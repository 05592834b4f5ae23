"""A stop asked by SIGINT, SIGTERM or SIGHUP, caught from a process's first line on."""

from __future__ import annotations

import faulthandler
import os
import signal
import threading
from collections.abc import Callable

# SIGHUP: the terminal closed; a node stops as on Ctrl-C (its bag closed, its metrics written)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
STACKS_SIGNAL = signal.SIGUSR1  # every thread's Python stack on stderr (a stop that hangs)


class StopRequest:
    """The handler of the stop signals: it only records the first one.

    A handler runs in the main thread between two bytecodes of whatever that thread is doing;
    one that took a lock (completing an rclpy Future does) could interrupt the holder of that
    very lock and wait for it for ever. The node's loop polls ``requested`` instead, and
    ``on_stop`` runs what must happen at once in a thread of its own.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self._actions: list[Callable[[], object]] = []
        self._lock = threading.Lock()  # between threads only: the handler never takes it
        self._watching = self._fired = False

    def __call__(self, signum: int, _frame=None) -> None:
        if self.signum is None:
            self.signum = signum

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def on_stop(self, action: Callable[[], object]) -> None:
        """Run ``action()`` once, in a thread of its own, at the first stop signal (at once if
        it ran for one already). The first call must come from the main thread, after
        ``catch_stop_signals``.

        The signal's C-level handler writes the signal's number into a pipe
        (``signal.set_wakeup_fd``) the thread waits on, so the action runs when the signal
        arrives whatever the main thread does: rclpy's EventsExecutor, given a timer it cannot
        keep up with, never returns from a spin, and Python's own handler only records."""
        with self._lock:
            run_now = self._fired
            if not run_now:
                self._actions.append(action)
            if not self._watching:
                self._watching = True
                self._watch()
        if run_now:
            action()

    def _watch(self) -> None:
        read_end, write_end = os.pipe()
        os.set_blocking(write_end, False)  # set_wakeup_fd requires it: a full pipe drops bytes
        signal.set_wakeup_fd(write_end, warn_on_full_buffer=False)
        stops = {int(s) for s in STOP_SIGNALS}

        def watch() -> None:
            # a signal caught before the pipe existed is in ``signum`` already: no wait
            while self.signum is None:
                numbers = [n for n in os.read(read_end, 64) if n in stops]
                if numbers and self.signum is None:
                    self.signum = numbers[0]
            with self._lock:
                self._fired, actions, self._actions = True, self._actions, []
            for action in actions:
                action()

        threading.Thread(target=watch, name="stop_signal", daemon=True).start()


STOP = StopRequest()


def catch_stop_signals() -> StopRequest:
    """Make ``STOP`` the handler of SIGINT, SIGTERM and SIGHUP (again: a signal already
    recorded is kept). A node's launcher calls it before its imports: a script's background
    job starts with SIGINT ignored, and a Ctrl-C while the node was still starting was lost
    (the node ran on until the script killed it). SIGUSR1 then writes the stack of every
    thread on stderr: what scripts/run_closed_loop.sh asks of a node that has not stopped
    before it kills it."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, STOP)
    faulthandler.register(STACKS_SIGNAL, all_threads=True)
    return STOP
