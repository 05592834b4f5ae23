"""Entry point shared by every node executable: init, spin, clean shutdown, one-line errors."""

from __future__ import annotations

import ctypes
import gc
import os
import re
import sys
import tempfile
import time

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from wmr_controller.common.errors import WmrError
from wmr_controller.common.process import exit_unless_cancelled
from wmr_controller.common.stop import catch_stop_signals


def make_executor(kind: str = "events", context=None):
    """EventsExecutor (default: it keeps up with floods) or the SingleThreadedExecutor."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor  # noqa: PLC0415

        return EventsExecutor(context=context)
    return rclpy.executors.SingleThreadedExecutor(context=context)


def one_line(exc: BaseException) -> str:
    """An exception's text on one line, without rcl's ``, at file.c:123`` source locations."""
    return " ".join(re.sub(r", at \S+:\d+", "", str(exc)).split())


DDS_PROFILE = "fastdds_profile.xml"  # in config/: a 0.25 s participant announcement period
DDS_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def use_dds_profile() -> None:
    """Make config/fastdds_profile.xml the Fast DDS default profile of this process, unless
    one is set already: a node is then discovered in well under a second after it starts,
    where Fast DDS's 3 s announcement period often made it 3 s (docs/performance.md)."""
    if any(os.environ.get(v) for v in DDS_PROFILE_VARIABLES):
        return
    from wmr_controller.common.paths import CONFIG_DIR  # noqa: PLC0415

    path = CONFIG_DIR / DDS_PROFILE
    if path.is_file():
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)


def init_or_report(prog: str, args=None) -> bool:
    """rclpy.init(args); on a command line or params file rcl refuses (bad YAML, a bad ``-p``)
    print one line ``prog: reason`` and return False. rcl also logs that failure itself on
    stderr: what it writes during init is held back and dropped on failure, kept otherwise."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
            error = None
        except RuntimeError as exc:  # rclpy's RCLError
            error = exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        if error is None:
            held.seek(0)
            sys.stderr.write(held.read().decode(errors="replace"))
            return True
    print(f"{prog}: {one_line(error)}", file=sys.stderr)
    return False


def _thread_ids() -> list[int]:
    """This process's threads (Linux schedules each on its own: the DDS threads too)."""
    return [int(tid) for tid in os.listdir("/proc/self/task")]


def apply_realtime_scheduling(node) -> None:
    """A node's ``thread_priority`` and ``lock_memory`` (if it has them): SCHED_FIFO for every
    thread of the process (the DDS threads too, created with the node), mlockall; its
    ``nice``: that much more for every thread; its ``cpu_affinity``: every thread on those
    CPUs. A refusal is one warning; the node runs on, normally scheduled."""
    params = getattr(node, "params", None)
    values = params.values if params is not None else {}
    priority, lock = values.get("thread_priority", 0), values.get("lock_memory", False)
    log = node.get_logger()
    cpus = values.get("cpu_affinity", [])
    if cpus:
        _apply_cpu_affinity(set(cpus), log)
    nice = values.get("nice", 0)
    if nice > 0:
        try:
            for tid in _thread_ids():
                value = min(19, os.getpriority(os.PRIO_PROCESS, tid) + nice)
                os.setpriority(os.PRIO_PROCESS, tid, value)
            log.info(f"nice +{nice} for all threads")
        except OSError as exc:
            log.warning(f"nice {nice} not applied: {exc}")
    if priority > 0:
        try:
            for tid in _thread_ids():
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            log.info(f"SCHED_FIFO priority {priority} for all threads")
        except (OSError, AttributeError, ValueError) as exc:
            log.warning(f"thread_priority {priority} not applied: {exc} (needs CAP_SYS_NICE)")
    if lock:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            error = os.strerror(ctypes.get_errno())
            log.warning(f"lock_memory not applied: {error} (needs CAP_IPC_LOCK)")
        else:
            log.info("memory locked")


def _apply_cpu_affinity(cpus: set[int], log) -> None:
    """Every thread of the process on ``cpus`` (threads started later inherit it), or one
    warning naming the CPUs this process may not use."""
    available = os.sched_getaffinity(0)
    missing = sorted(cpus - available)
    if missing:
        log.warning(
            f"cpu_affinity {sorted(cpus)} not applied: CPU {missing[0]} is not available to "
            f"this process (available: {sorted(available)})"
        )
        return
    try:
        for tid in _thread_ids():
            try:
                os.sched_setaffinity(tid, cpus)
            except ProcessLookupError:  # a thread that ended since it was listed
                continue
        log.info(f"cpu_affinity {sorted(cpus)} for all threads")
    except OSError as exc:
        log.warning(f"cpu_affinity {sorted(cpus)} not applied: {exc}")


MCL_CURRENT, MCL_FUTURE = 1, 2  # <sys/mman.h>
# the spin's slice: the node's end and a stop request are seen at its end at the latest
STOP_POLL_S = 0.05
TEARDOWN_S = 2.0  # the executor, the node and rclpy shut down: ~0.02 s (docs/performance.md)


def _drain(executor, node, seconds: float, idle_slices: int = 2) -> None:
    """Keep taking messages for up to ``seconds`` after the stop, until ``idle_slices``
    0.1 s waits in a row bring none (``node.last_message_wall`` unchanged): what was received
    but not yet taken on a loaded machine, and what the last samples sent, is still handled.
    One slice is not enough: a timer callback descheduled for 0.1 s looks like a wait. The
    node's timers are cancelled before (after the stop they have nothing to do): one firing
    every 50 ms woke each wait, no slice was ever idle, and every drain lasted ``seconds``."""
    deadline, quiet = time.monotonic() + seconds, 0
    while time.monotonic() < deadline and rclpy.ok() and quiet < idle_slices:
        before, waited = getattr(node, "last_message_wall", 0.0), time.monotonic()
        executor.spin_once(timeout_sec=0.1)
        idle = time.monotonic() - waited >= 0.09  # timed out: nothing at all was ready
        quiet = quiet + 1 if idle and getattr(node, "last_message_wall", 0.0) == before else 0


def wants_help(argv) -> bool:
    """-h/--help among the program's own arguments (those before ``--ros-args``)."""
    own = argv[1 : argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    return any(a in ("-h", "--help") for a in own)


def help_text(node_class, argv) -> str:
    """The node's --help: its spec's usage, parameters and example (nothing is started)."""
    executable = os.path.basename(argv[0]) if argv else node_class.__name__
    return node_class.spec().help_text(executable)


def run_node(
    node_class, args=None, on_exit=None, executor_kind: str = "events", drain: float = 0.0
) -> int:
    """Run one node until SIGINT, SIGTERM or SIGHUP, or until its ``done`` future completes
    (a node with a natural end, such as a plant with a duration); returns the exit code.

    EventsExecutor.spin() neither returns on shutdown nor lets Python signal handlers run
    while idle, so the executor spins in short slices until a stop is requested. A stop
    signal completes ``done`` from a thread of its own (common/stop.py ``on_stop``): the spin
    returns even when a callback never leaves the executor idle, and the node's timers are
    then cancelled before anything else.
    """
    name = node_class.spec().node  # errors start with it: "player: no .mcap file in ..."
    argv = list(args if args is not None else sys.argv)
    if wants_help(argv):
        print(help_text(node_class, argv))
        return 0
    stop = catch_stop_signals()  # caught already by the node's launcher (setup.py)
    if stop.requested:  # asked to stop while it imported: nothing to undo
        return 0
    use_dds_profile()
    if not init_or_report(name, argv):
        return 2
    try:
        node = node_class()
    # our own refusals (WmrError: a bad parameter, a bad file), the file system's, rclpy's and
    # rcl's (an RCLError is a RuntimeError: a bad topic name, a refused QoS; a ValueError: a
    # declaration rclpy refuses)
    except (WmrError, OSError, ParameterException, RuntimeError, ValueError) as exc:
        print(f"{name}: {one_line(exc)}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    apply_realtime_scheduling(node)
    # the node's end: its own (``done``, a Future the executor completes) or a stop signal,
    # whose thread completes it too (no rclpy call in a signal handler: common/stop.py)
    done = getattr(node, "done", None) or Future()
    stop.on_stop(lambda: done.done() or done.set_result(None))
    # WMR_EXECUTOR=single selects the SingleThreadedExecutor (for comparisons in bench/)
    executor = make_executor(os.environ.get("WMR_EXECUTOR", executor_kind))
    # The objects built so far live as long as the node: keep the cyclic GC off them, so its
    # pauses (a source of tick jitter) only ever scan what the callbacks allocate.
    gc.collect()
    gc.freeze()
    executor.add_node(node)
    try:
        if hasattr(node, "run"):  # a node with its own blocking work (the player)
            node.run(should_stop=lambda: stop.requested)
        else:
            while not stop.requested and not done.done() and rclpy.ok():
                executor.spin_until_future_complete(done, timeout_sec=STOP_POLL_S)
            for timer in list(node.timers):  # the flood of a timer it cannot keep ends here
                timer.cancel()
            _drain(executor, node, drain)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if on_exit is not None:
            on_exit(node)
        # what the node makes is written: a teardown stuck in DDS cannot change it, and must
        # not keep the node from ending with its code
        stuck = exit_unless_cancelled(
            TEARDOWN_S, lambda: getattr(node, "exit_code", 0), f"{name}: the teardown"
        )
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
        stuck.cancel()
    return getattr(node, "exit_code", 0)
