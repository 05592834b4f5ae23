"""thread_priority / lock_memory (ct_controller, plant_sim): SCHED_FIFO for every thread of the
node's process when the machine grants it; one warning, and a normally scheduled node, when
it does not. nice (recorder, path_publisher): every thread niced. cpu_affinity (every node of
the loop): every thread on those CPUs."""

import os
import shutil
import time

import pytest

pytest.importorskip("rclpy")


def wait_for_log(log_path, text, timeout=60.0) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        content = log_path.read_text(errors="replace") if log_path.exists() else ""
        if text in content:
            return content
        time.sleep(0.1)
    raise AssertionError(f"{text!r} never logged: {content[-500:]}")


@pytest.mark.timeout(120)
def test_granted_priority_reaches_every_thread(processes):
    proc = processes.start("ct_controller", "-p", "thread_priority:=10", "-p", "lock_memory:=true")
    log = wait_for_log(processes.logs["ct_controller"], "memory locked")
    assert "SCHED_FIFO priority 10 for all threads" in log
    threads = os.listdir(f"/proc/{proc.pid}/task")
    assert len(threads) > 1  # rclpy and the DDS threads
    assert all(os.sched_getscheduler(int(t)) == os.SCHED_FIFO for t in threads)
    assert all(os.sched_getparam(int(t)).sched_priority == 10 for t in threads)
    status = open(f"/proc/{proc.pid}/status").read()
    assert "VmLck:" in status and int(status.split("VmLck:")[1].split()[0]) > 0


CAP_IPC_LOCK, CAP_SYS_NICE = 14, 23  # <linux/capability.h>


def effective_caps(pid="self") -> int:
    status = open(f"/proc/{pid}/status").read()
    return int(status.split("CapEff:")[1].split()[0], 16)


def without_scheduling_privileges() -> tuple[str, ...]:
    """A command prefix that runs a node without what SCHED_FIFO and mlockall need: no
    CAP_SYS_NICE nor CAP_IPC_LOCK (dropped from the bounding and inheritable sets when this
    process has them, as root does), RLIMIT_RTPRIO and RLIMIT_MEMLOCK 0. The node keeps its
    user, so it reads any checkout this process can (a clone in a folder of mode 0700: another
    user could not even open the executable)."""
    if shutil.which("prlimit") is None:
        pytest.skip("needs prlimit (util-linux) to run the node with RLIMIT_RTPRIO 0")
    prefix = ("prlimit", "--rtprio=0", "--memlock=0", "--")
    if effective_caps() & (1 << CAP_SYS_NICE | 1 << CAP_IPC_LOCK):
        if shutil.which("setpriv") is None:
            pytest.skip("this process has CAP_SYS_NICE: needs setpriv to run the node without")
        drop = "-sys_nice,-ipc_lock"
        prefix = ("setpriv", f"--bounding-set={drop}", f"--inh-caps={drop}", *prefix)
    return prefix


@pytest.mark.timeout(120)
def test_refused_priority_is_one_warning_and_the_node_runs_on(processes):
    proc = processes.start(
        "ct_controller",
        "-p",
        "thread_priority:=10",
        "-p",
        "lock_memory:=true",
        prefix=without_scheduling_privileges(),
    )
    log = wait_for_log(processes.logs["ct_controller"], "lock_memory not applied")
    assert not effective_caps(proc.pid) & (1 << CAP_SYS_NICE | 1 << CAP_IPC_LOCK)  # the premise
    assert log.count("thread_priority 10 not applied") == 1
    assert "zero torque" in wait_for_log(processes.logs["ct_controller"], "zero torque")
    assert proc.poll() is None  # still running, normally scheduled
    threads = os.listdir(f"/proc/{proc.pid}/task")
    assert all(os.sched_getscheduler(int(t)) == os.SCHED_OTHER for t in threads)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("node", ["recorder", "path_publisher"])
def test_nice_reaches_every_thread_without_privileges(processes, node):
    """A node off the critical path (``nice``: the recorder, the path publisher with its
    lockstep lag): every thread's nice value raised by that much from the one it started
    with, which any user may do."""
    start = os.getpriority(os.PRIO_PROCESS, 0)  # the node inherits this process's
    proc = processes.start(node, "-p", "nice:=7")
    log = wait_for_log(processes.logs[node], "nice +7 for all threads")
    assert "not applied" not in log
    threads = os.listdir(f"/proc/{proc.pid}/task")
    assert len(threads) > 1  # rclpy and the DDS threads
    assert all(os.getpriority(os.PRIO_PROCESS, int(t)) == min(19, start + 7) for t in threads)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("node", ["plant_sim", "recorder"])
def test_cpu_affinity_reaches_every_thread(processes, node):
    """``cpu_affinity`` (every node of the loop): all the process's threads, the DDS ones
    too, on those CPUs only, which any user may ask for a CPU it has."""
    cpu = max(os.sched_getaffinity(0))  # one this process may use
    proc = processes.start(node, "-p", f"cpu_affinity:=[{cpu}]")
    log = wait_for_log(processes.logs[node], f"cpu_affinity [{cpu}] for all threads")
    assert "not applied" not in log
    threads = os.listdir(f"/proc/{proc.pid}/task")
    assert len(threads) > 1  # rclpy and the DDS threads
    assert all(os.sched_getaffinity(int(t)) == {cpu} for t in threads)


@pytest.mark.timeout(120)
def test_a_cpu_the_process_may_not_use_is_one_warning_and_the_node_runs_on(processes):
    available = os.sched_getaffinity(0)
    absent = max(available) + 1
    proc = processes.start("ct_controller", "-p", f"cpu_affinity:=[{absent}]")
    log = wait_for_log(processes.logs["ct_controller"], "zero torque")
    assert log.count(f"cpu_affinity [{absent}] not applied: CPU {absent} is not available") == 1
    assert proc.poll() is None  # still running, where it started
    threads = os.listdir(f"/proc/{proc.pid}/task")
    assert all(os.sched_getaffinity(int(t)) == available for t in threads)
