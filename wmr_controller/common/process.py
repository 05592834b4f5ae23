"""The end of a process whose work is done: out without the interpreter's teardown."""

from __future__ import annotations

import ctypes
import faulthandler
import os
import sys
import threading
from collections.abc import Callable


def exit_without_teardown(code: int) -> None:
    """Flush Python's and C's output streams, then ``os._exit(code)``.

    For a process that has released what it holds itself (a node: its node destroyed, which
    deletes its DDS participant, and rclpy shut down; a report: its files written and closed):
    the interpreter's teardown then only frees memory, and costs a node 0.11 s of its exit
    (docs/performance.md, Round 8). Exit handlers (``atexit``) do not run: not for a process
    that relies on them.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):  # closed or replaced: nothing to flush
            pass
    try:
        ctypes.CDLL(None).fflush(None)  # rcutils' log lines when it writes to a buffered stdout
    except (AttributeError, OSError):
        pass
    os._exit(code)


GIL_HELD_SLACK_S = 1.0  # the C-level backstop fires this long after the Python timer would


class TeardownGuard:
    """exit_unless_cancelled's two timers; ``cancel()`` once the teardown is over."""

    def __init__(self, timer: threading.Timer):
        self.timer = timer

    def cancel(self) -> None:
        self.timer.cancel()
        faulthandler.cancel_dump_traceback_later()


def exit_unless_cancelled(seconds: float, code: Callable[[], int], what: str) -> TeardownGuard:
    """Started daemon timers: unless cancelled within ``seconds``, write on stderr that
    ``what`` did not finish, with the stack of every thread, then ``exit_without_teardown(code())``.

    For the last step of a process whose results are written (a node's teardown: DDS deletes
    its participant), which must not keep the process from ending with its own code. A
    teardown stuck while it holds the GIL (rmw_fastrtps's participant deletion spinning in
    Fast DDS's ``set_listener`` while a discovery callback waits for its lock: one player
    exit in 49 here) lets no Python timer run: faulthandler's C thread then dumps the stacks
    and exits with 1, ``GIL_HELD_SLACK_S`` later.
    """

    def expire():
        print(f"{what} did not finish within {seconds:g} s: exiting without it", file=sys.stderr)
        faulthandler.dump_traceback(all_threads=True)
        exit_without_teardown(code())

    timer = threading.Timer(seconds, expire)
    timer.daemon = True
    timer.start()
    faulthandler.dump_traceback_later(seconds + GIL_HELD_SLACK_S, exit=True)
    return TeardownGuard(timer)
