"""Stop signals (common/stop.py) and the bounded teardown (common/process.py), in processes of
their own: a node's launcher catches SIGINT/SIGTERM before it imports anything of ROS, the
handler only records, SIGUSR1 writes every thread's stack, and a teardown that hangs ends the
process with its own code."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import fresh_domain_id

REPO = Path(__file__).resolve().parents[2]
INSTALL = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller"
NODES = ("path_publisher", "ct_controller", "plant_sim", "recorder", "player")
IGNORE_SIGINT = "import signal\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"  # as bash's `&`


def python(program: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", program], capture_output=True, text=True, timeout=60, **kwargs
    )


def test_the_handler_records_the_first_signal_and_nothing_else():
    program = IGNORE_SIGINT + (
        "import os, signal\n"
        "from wmr_controller.common.stop import STOP, catch_stop_signals\n"
        "assert not STOP.requested\n"
        "catch_stop_signals()\n"
        "os.kill(os.getpid(), signal.SIGINT)\n"  # ignored on entry: caught now
        "os.kill(os.getpid(), signal.SIGTERM)\n"
        "print(STOP.requested, STOP.signum == signal.SIGINT)\n"
    )
    proc = python(program)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True", "True"]


def test_sigusr1_writes_every_threads_stack_and_the_process_runs_on():
    program = (
        "import os, signal, threading, time\n"
        "from wmr_controller.common.stop import catch_stop_signals\n"
        "catch_stop_signals()\n"
        "threading.Thread(target=time.sleep, args=(30,), daemon=True).start()\n"
        "os.kill(os.getpid(), signal.SIGUSR1)\n"
        "print('still running')\n"
    )
    proc = python(program)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "still running"
    assert proc.stderr.count("most recent call first") == 2  # the main thread and the sleeper


@pytest.mark.skipif(not (INSTALL / "plant_sim").exists(), reason="no colcon install")
@pytest.mark.parametrize("node", NODES)
def test_a_nodes_launcher_catches_the_stop_signals_before_it_imports_rclpy(node):
    """Run as a script runs a background job (SIGINT ignored): when rclpy is first imported,
    SIGINT and SIGTERM already have the recording handler, so a stop sent while the node
    starts is not lost."""
    spy = IGNORE_SIGINT + (
        "import runpy, signal, sys\n"
        "class Spy:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'rclpy' and not hasattr(self, 'seen'):\n"
        "            self.seen = [type(signal.getsignal(s)).__name__\n"
        "                         for s in (signal.SIGINT, signal.SIGTERM)]\n"
        "            print(*self.seen)\n"
        "sys.meta_path.insert(0, Spy())\n"
        f"sys.argv = [{str(INSTALL / node)!r}, '--help']\n"
        "runpy.run_path(sys.argv[0], run_name='__main__')\n"
    )
    proc = python(spy)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0] == "StopRequest StopRequest"


@pytest.mark.skipif(not (INSTALL / "plant_sim").exists(), reason="no colcon install")
def test_a_node_told_to_stop_while_it_imports_exits_0_without_starting():
    """SIGTERM as soon as the launcher caught it (/proc's SigCgt), long before the node is
    up: the node ends with 0 and never logs its start."""
    proc = subprocess.Popen(
        [str(INSTALL / "path_publisher")],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
        env=dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id())),
    )
    term_bit = 1 << (signal.SIGTERM - 1)
    try:
        while proc.poll() is None and not caught_signals(proc.pid) & term_bit:
            pass
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0, out
    assert "reference, windows" not in out  # the node was never created


def caught_signals(pid: int) -> int:
    """The mask of the signals a process has a handler for (0 once it is gone)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return 0
    return int(next(x for x in status.splitlines() if x.startswith("SigCgt:")).split()[1], 16)


STUCK = """
import time
from wmr_controller.common.process import exit_unless_cancelled
timer = exit_unless_cancelled({seconds}, lambda: {code}, "the teardown")
{work}
print("finished")
"""


def test_a_teardown_that_hangs_ends_the_process_with_its_code_and_its_stacks():
    proc = python(STUCK.format(seconds=0.2, code=7, work="time.sleep(50)"))
    assert proc.returncode == 7
    assert "finished" not in proc.stdout
    assert proc.stderr.startswith("the teardown did not finish within 0.2 s: exiting without it")
    assert "most recent call first" in proc.stderr


@pytest.mark.parametrize("code", [7, 0])
def test_a_teardown_stuck_holding_the_gil_still_ends_the_process_with_its_code(code):
    # a C call that never releases the GIL (a regex that backtracks for ever: rmw's deletion
    # of a participant deadlocked with a discovery thread, as seen, holds it the same way)
    work = 're.match(r"(a+)+$", "a" * 64 + "b")'
    proc = python("import re\n" + STUCK.format(seconds=0.2, code=code, work=work))
    assert proc.returncode == code  # the native timer's exit, after faulthandler's stacks
    assert "finished" not in proc.stdout
    assert "Timeout (0:00:01.200000)!" in proc.stderr and "most recent call first" in proc.stderr


def test_a_teardown_that_finishes_in_time_is_not_touched():
    proc = python(STUCK.format(seconds=30, code=7, work="timer.cancel()"))
    assert proc.returncode == 0
    assert proc.stdout.strip() == "finished" and proc.stderr == ""


def test_the_native_exit_timers_event_has_the_kernels_size():
    """struct sigevent is 64 bytes on Linux: a wrong layout would pass the wrong function or
    code to the timer's thread."""
    import ctypes  # noqa: PLC0415

    from wmr_controller.common.process import _SigEvent  # noqa: PLC0415

    assert ctypes.sizeof(_SigEvent) == 64


FLOOD = r"""
import os, signal, threading, time
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from wmr_controller.common.stop import catch_stop_signals
stop = catch_stop_signals()
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)  # as run_node
node = rclpy.create_node("flood")
def work():  # longer than the timer's period: the executor is never idle
    end = time.perf_counter() + 50e-6
    while time.perf_counter() < end:
        pass
node.create_timer(1e-6, work)
executor = EventsExecutor()
executor.add_node(node)
done = Future()
stop.on_stop(lambda: done.set_result(None))
stop.on_stop(lambda: os.write(1, b"second action\n"))  # one write: no interleaving
threading.Timer(1.0, os.kill, (os.getpid(), signal.{signal})).start()
start = time.monotonic()
executor.spin_until_future_complete(done, timeout_sec=0.05)
seconds = time.monotonic() - start
os.write(1, f"returned {{seconds:.3f}} {{stop.signum == signal.{signal}}}\n".encode())
stop.on_stop(lambda: os.write(1, b"after the stop: at once\n"))
os._exit(0)
"""


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_on_stop_acts_at_the_signal_while_a_timer_floods_the_executor(sig):
    """A 1 us timer whose callback takes 50 us never lets the EventsExecutor return from a
    spin by its timeout; the stop action, in its own thread woken by the signal's C handler,
    completes the future the spin waits on, so it returns right after the signal."""
    proc = python(
        FLOOD.format(signal=sig), env=dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    )
    assert proc.returncode == 0, proc.stderr
    second, returned, after = proc.stdout.splitlines()
    assert second == "second action" and after == "after the stop: at once"
    word, seconds, right_signal = returned.split()
    assert word == "returned" and right_signal == "True"
    # held by the flood well past its 50 ms timeout (the premise), back right after the signal
    assert 0.5 <= float(seconds) <= 2.0, seconds
