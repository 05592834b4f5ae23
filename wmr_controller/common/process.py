"""The end of a process whose work is done: out without the interpreter's teardown."""

from __future__ import annotations

import ctypes
import faulthandler
import os
import sys
import threading
from collections.abc import Callable
from pathlib import Path

PROGRAM_ENV = "WMR_PROGRAM"  # the program the user started, for the processes it forks


def program_name() -> str | None:
    """The program the user started: ``PROGRAM_ENV`` as a parent set it for the processes it
    forks (a local cluster's fork server), else this process's own; None for ``python -c``."""
    if os.environ.get(PROGRAM_ENV):
        return os.environ[PROGRAM_ENV]
    return Path(sys.argv[0]).stem if sys.argv and sys.argv[0] not in ("", "-c") else None


def exit_without_teardown(code: int) -> None:
    """Flush Python's and C's output streams, then ``os._exit(code)``.

    For a process that has released what it holds itself (a node: its node destroyed, which
    deletes its DDS participant, and rclpy shut down; a report: its files written and closed):
    the interpreter's teardown then only frees memory, and costs a node 0.11 s of its exit
    (docs/performance.md). Exit handlers (``atexit``) do not run: not for a process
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
NATIVE_EXIT_AFTER_DUMP_S = 0.2  # then its exit, once faulthandler has written the stacks

_SIGEV_THREAD, _CLOCK_MONOTONIC = 2, 1  # <signal.h>, <time.h> (Linux)


class _SigEvent(ctypes.Structure):  # struct sigevent, Linux (64 bytes)
    _fields_ = [
        ("sigev_value", ctypes.c_void_p),  # union sigval: the exit code, passed to the function
        ("sigev_signo", ctypes.c_int),
        ("sigev_notify", ctypes.c_int),
        ("sigev_notify_function", ctypes.c_void_p),
        ("sigev_notify_attributes", ctypes.c_void_p),
        ("_pad", ctypes.c_int * 8),
    ]


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("it_interval", _Timespec), ("it_value", _Timespec)]


class NativeExitTimer:
    """A POSIX timer whose expiry calls ``_exit(code)`` in a thread of its own (SIGEV_THREAD):
    no Python runs, so it ends a process whose main thread holds the GIL for ever, with the
    code it was given. ``armed`` is False where it cannot be made (no glibc timer_create)."""

    def __init__(self, seconds: float, code: int):
        self.armed = False
        self._timer = ctypes.c_void_p()
        try:
            libc = ctypes.CDLL(None)
            self._delete = libc.timer_delete
            event = _SigEvent(sigev_value=code, sigev_notify=_SIGEV_THREAD)
            event.sigev_notify_function = ctypes.cast(libc._exit, ctypes.c_void_p).value
            if libc.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(self._timer)):
                return
            whole = int(seconds)
            spec = _Itimerspec(it_value=_Timespec(whole, int((seconds - whole) * 1e9)))
            self.armed = libc.timer_settime(self._timer, 0, ctypes.byref(spec), None) == 0
        except (AttributeError, OSError):  # not glibc: the caller falls back
            return

    def cancel(self) -> None:
        if self.armed:
            self._delete(self._timer)
            self.armed = False


class TeardownGuard:
    """exit_unless_cancelled's timers; ``cancel()`` once the teardown is over."""

    def __init__(self, timer: threading.Timer, native: NativeExitTimer):
        self.timer = timer
        self.native = native

    def cancel(self) -> None:
        self.timer.cancel()
        self.native.cancel()
        faulthandler.cancel_dump_traceback_later()


def exit_unless_cancelled(seconds: float, code: Callable[[], int], what: str) -> TeardownGuard:
    """Started daemon timers: unless cancelled within ``seconds``, write on stderr that
    ``what`` did not finish, with the stack of every thread, then ``exit_without_teardown(code())``.

    For the last step of a process whose results are written (a node's teardown: DDS deletes
    its participant), which must not keep the process from ending with its own code. A
    teardown stuck while it holds the GIL (rmw_fastrtps's participant deletion spinning in
    Fast DDS's ``set_listener`` while a discovery callback waits for its lock: one player
    exit in 49 here) lets no Python timer run: ``GIL_HELD_SLACK_S`` later faulthandler's C
    thread dumps the stacks, and a native timer then exits with the code ``code()`` had when
    the guard was set (with 1 where no native timer can be made: faulthandler's own exit).
    """

    def expire():
        print(f"{what} did not finish within {seconds:g} s: exiting without it", file=sys.stderr)
        faulthandler.dump_traceback(all_threads=True)
        exit_without_teardown(code())

    timer = threading.Timer(seconds, expire)
    timer.daemon = True
    timer.start()
    backstop = seconds + GIL_HELD_SLACK_S
    native = NativeExitTimer(backstop + NATIVE_EXIT_AFTER_DUMP_S, code())
    faulthandler.dump_traceback_later(backstop, exit=not native.armed)
    return TeardownGuard(timer, native)
