"""ROS 2 node figures, printed as JSON, each beside its baseline measured in the same run.

    python bench/bench_nodes.py [--quick] [--baseline REV] [--repeat N] [--only SECTION,...]
                                [--duration S]

Sections (``--only``): ``ceiling`` a bare rclpy ping-pong (Float64MultiArray round trips/s,
one process and two); ``lockstep`` the three nodes in lockstep (T = 20 ms, 1 ms RK4 steps,
figure-eight) in one process (real-time factor, wall and CPU us per sample: the CPU figure
is what a sample costs whatever else loads the machine) and as processes with the recorder
(factor and CPU of the four processes per sample, each and summed, with nothing else on the
loop's topics, and the round trip /odom to command the plant logs; then observed: the
odometry-to-command latency from the DDS source timestamps
of /odom t_k and of the command answering it, taken by a fifth process, which slows the loop,
again with that process niced 10, and with the plant and the controller on SCHED_FIFO);
``jitter`` the controller's tick jitter in realtime, idle and under a CPU hog on every core,
with and without ``thread_priority`` (SCHED_FIFO) and ``lock_memory``; ``startup`` each node from
process start to its first message, and ``scripts/run.sh`` (after set-up) for the 10 s
default scenario (``run_sh`` alone: only that, with where its seconds go); ``layouts`` (not
run by default) the four recorded processes alone with the CPU layout of a lockstep run, with
none, and with the plant and the controller on different CPUs, idle and beside a busy loop on
every core (this tree only).

``--baseline REV[,REV...]`` (e.g. ``main``, commits) exports each revision beside this one
(git archive, the same .venv, its own colcon install) and measures it alternately with the
working tree, ``--repeat`` times each (medians reported): the before/after of a change on a
shared machine. The ping-pong ceiling is the same code for both.
Targets (2-core machine): lockstep <= 200 us a sample in one process (>= 100x real time),
>= 50x across three processes with the recorder; latency p99 <= 973 us; tick jitter p99
<= 0.5 ms under the hog with SCHED_FIFO; each node's first message <= 1 s; run.sh <= 3 s.
The JSON ends with ``goals``: each target of the sections measured, this tree's figure, met.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import resource
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CMD = "/wheel_effort_controller/commands"
SCENARIO = {
    "controller": {
        "type": "pd_digital",
        "gains": {a: {"p": 2.0, "d": 1.0} for a in ("x", "y", "theta")},
        "sample_period": 0.02,
    },
    "trajectory": {"type": "figure_eight", "size": 2.0, "peak_speed": 0.5},
    "duration": 20.0,
}
TARGETS = {
    "lockstep_us_per_sample_one_process": 200,
    "lockstep_rtf_three_processes_recorded": 50,
    "lockstep_latency_p99_us": 973,
    "realtime_jitter_p99_ms_hog_fifo": 0.5,
    "first_message_s": 1.0,
    "run_sh_s": 3.0,
}


def _domains():
    lo, hi = (int(v) for v in os.environ.get("WMR_TEST_DOMAINS", "150-200").split("-"))
    k = [os.getpid()]

    def nxt() -> int:
        k[0] += 1
        return lo + k[0] % (hi - lo + 1)

    return nxt


next_domain = _domains()


# ---- trees: the working tree and a baseline revision -------------------------------------------
class Tree:
    """A source tree with its colcon install, run through the repository's .venv."""

    def __init__(self, root: Path, name: str):
        self.root, self.name = root, name
        self.lib = root / "install" / "wmr_controller" / "lib"
        self.exe = self.lib / "wmr_controller"
        self._env = None

    def env(self, **extra) -> dict:
        """This environment as the tree's scripts/env.sh makes it (from scratch: the other
        tree's paths and DDS profile removed)."""
        if self._env is None:
            base = {k: v for k, v in os.environ.items() if k not in TREE_VARIABLES}
            dump = subprocess.run(
                ["bash", "-c", f"source {self.root / 'scripts' / 'env.sh'} && env -0"],
                env=base,
                capture_output=True,
                check=True,
            ).stdout.decode()
            self._env = dict(item.split("=", 1) for item in dump.split("\0") if "=" in item)
            self._env["PYTHONPATH"] += os.pathsep + str(self.root)
        return {**self._env, **{k: str(v) for k, v in extra.items()}}


TREE_VARIABLES = (
    "PYTHONPATH",
    "AMENT_PREFIX_PATH",
    "VIRTUAL_ENV",
    "FASTRTPS_DEFAULT_PROFILES_FILE",
    "FASTDDS_DEFAULT_PROFILES_FILE",
)


def export_tree(rev: str, parent: Path) -> Tree:
    root = parent / f"baseline_{rev.replace('/', '_')}"
    root.mkdir()
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev], capture_output=True)
    if archive.returncode:
        sys.exit(f"bench_nodes: --baseline {rev}: {archive.stderr.decode().strip()}")
    subprocess.run(["tar", "-x", "-C", str(root)], input=archive.stdout, check=True)
    (root / ".venv").symlink_to(REPO / ".venv")
    build = "source scripts/env.sh && colcon build --packages-select wmr_controller --base-paths ."
    subprocess.run(["bash", "-c", build], cwd=root, check=True, capture_output=True)
    return Tree(root, rev)


def run_child(on: Tree, section: str, **kwargs) -> dict:
    """One measurement in a fresh process on the package of tree ``on`` (this file's code)."""
    spec = json.dumps({"section": section, "tree": str(on.root), **kwargs})
    proc = subprocess.run(
        [sys.executable, __file__, "--child", spec],
        env=on.env(),
        capture_output=True,
        text=True,
        timeout=900,
    )
    if proc.returncode:
        return {"error": (proc.stderr.strip().splitlines() or ["?"])[-1]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ---- measurements (run in a child process: rclpy and the tree's package imported there) ------
def child_main(spec: dict) -> dict:
    import inspect  # noqa: PLC0415

    sys.path[:0] = [spec["tree"], str(REPO / "test")]
    measure = globals()[f"measure_{spec.pop('section')}"]
    if "tree" not in inspect.signature(measure).parameters:
        del spec["tree"]
    return measure(**spec)


def _percentiles(values_us) -> dict:
    import numpy as np  # noqa: PLC0415

    a = np.asarray(values_us, dtype=float)
    if a.size == 0:
        return {}
    return {
        "p50": round(float(np.percentile(a, 50)), 1),
        "p99": round(float(np.percentile(a, 99)), 1),
        "max": round(float(a.max()), 1),
    }


def measure_ping_pong(processes: int, seconds: float) -> dict:
    import rclpy  # noqa: PLC0415
    from nodes_harness import executor_with, spin_until  # noqa: PLC0415
    from rclpy.node import Node  # noqa: PLC0415
    from std_msgs.msg import Float64MultiArray  # noqa: PLC0415

    domain = next_domain()
    proc = None
    if processes == 2:
        pong = (
            "import rclpy\nfrom rclpy.node import Node\n"
            "from std_msgs.msg import Float64MultiArray\n"
            "from rclpy.experimental import EventsExecutor\nrclpy.init()\nn = Node('pong')\n"
            "pub = n.create_publisher(Float64MultiArray, '/pong', 10)\n"
            "n.create_subscription(Float64MultiArray, '/ping', pub.publish, 10)\n"
            "ex = EventsExecutor(); ex.add_node(n)\n"
            "try:\n    while rclpy.ok():\n        ex.spin_once(timeout_sec=0.1)\n"
            "except Exception:\n    pass\n"
        )
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        proc = subprocess.Popen([sys.executable, "-c", pong], env=env)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        a = Node("ping", context=ctx)
        nodes = [a]
        pub = a.create_publisher(Float64MultiArray, "/ping", 10)
        if processes == 1:
            b = Node("pong", context=ctx)
            pub_b = b.create_publisher(Float64MultiArray, "/pong", 10)
            b.create_subscription(Float64MultiArray, "/ping", pub_b.publish, 10)
            nodes.append(b)
        count = [0]

        def on_pong(msg):
            count[0] += 1
            pub.publish(msg)

        a.create_subscription(Float64MultiArray, "/pong", on_pong, 10)
        ex = executor_with(ctx, nodes, "events")
        spin_until(
            ex, lambda: pub.get_subscription_count() > 0 and a.count_publishers("/pong") > 0, 30
        )
        time.sleep(0.3)
        pub.publish(Float64MultiArray(data=[0.0, 0.0]))
        start = time.perf_counter()
        while time.perf_counter() < start + seconds:
            ex.spin_once(timeout_sec=0.1)
        rate = count[0] / (time.perf_counter() - start)
        ex.shutdown()
        return {"round_trips_per_s": round(rate)}
    finally:
        rclpy.shutdown(context=ctx)
        if proc is not None:
            proc.terminate()
            proc.wait(timeout=10)


def measure_lockstep_in_process(duration: float) -> dict:
    """The three nodes on one EventsExecutor, nobody else: wall time per sample."""
    import rclpy  # noqa: PLC0415
    from nodes_harness import executor_with, make_nodes, spin_until  # noqa: PLC0415

    from wmr_controller.sim.scenario import parse_scenario  # noqa: PLC0415
    from wmr_controller.tools.scenario_params import node_parameters  # noqa: PLC0415

    params = node_parameters(parse_scenario(SCENARIO), "lockstep", duration)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=next_domain())
    nodes = make_nodes(ctx, params)
    ex = executor_with(ctx, list(nodes.values()), "events")
    plant = nodes["plant_sim"]
    spin_until(ex, lambda: plant.samples_published > 0, 60)
    start, first = time.perf_counter(), plant.samples_published
    cpu = time.process_time()  # every thread of this process: rclpy's and the DDS's too
    ex.spin_until_future_complete(plant.done, timeout_sec=600)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    n = plant.samples_published - first
    ex.shutdown()
    rclpy.shutdown(context=ctx)
    return {
        "samples": n,
        "us_per_sample": round(wall / n * 1e6, 1),
        "cpu_us_per_sample": round(cpu / n * 1e6, 1),
        "real_time_factor": round(n * 0.02 / wall, 1),
    }


def _cdr_stamp_ns(data: bytes) -> int:
    """The header stamp of a stamped message's CDR (after the 4-byte encapsulation)."""
    sec, nanosec = struct.unpack_from("<iI", data, 4)
    return sec * 1_000_000_000 + nanosec


def _cdr_command_t_ns(data: bytes) -> int | None:
    """t_k of a command labelled ``ct_controller@<t_k ns>`` (Float64MultiArray's CDR: layout.dim
    count, then the first dimension's label), or None without a label."""
    (dims,) = struct.unpack_from("<I", data, 4)
    if not dims:
        return None
    (n,) = struct.unpack_from("<I", data, 8)
    label = data[12 : 12 + n - 1].decode()
    at = label.rpartition("@")[2]
    return int(at) if at.isdigit() else None


class _Observer:
    """Raw subscriptions to /odom and the commands with 2-argument callbacks: the DDS source
    timestamps (when the plant and the controller published) keyed by the sample they are of
    (the odometry's stamp, the command's label): an observer that matched one publisher later
    than the other (discovery) misses some of the first messages, so pairing is by sample."""

    def __init__(self, ctx, depth: int = 1000):
        from nav_msgs.msg import Odometry  # noqa: PLC0415
        from rclpy.node import Node  # noqa: PLC0415
        from std_msgs.msg import Float64MultiArray  # noqa: PLC0415

        self.node = Node("bench_observer", context=ctx)
        self.odom, self.cmd = [], []
        self.odom_at, self.cmd_at = {}, {}  # t_k ns -> DDS source timestamp ns

        def on_odom(data, info):
            self.odom.append(info)
            self.odom_at.setdefault(_cdr_stamp_ns(data), info["source_timestamp"])

        def on_cmd(data, info):
            self.cmd.append(info)
            t_k = _cdr_command_t_ns(data)
            if t_k is not None:
                self.cmd_at.setdefault(t_k, info["source_timestamp"])

        self.node.create_subscription(Odometry, "/odom", on_odom, depth, raw=True)
        self.node.create_subscription(Float64MultiArray, CMD, on_cmd, depth, raw=True)

    def lockstep_figures(self) -> dict:
        """Latency = source time of the command labelled t_k - of /odom stamped t_k."""
        common = sorted(set(self.odom_at) & set(self.cmd_at))
        if len(common) < 10:
            return {"samples": len(self.odom), "paired": len(common)}
        t_odom = [i["source_timestamp"] for i in self.odom]
        wall = (t_odom[-1] - t_odom[0]) / 1e9
        lat = [(self.cmd_at[t] - self.odom_at[t]) / 1e3 for t in common]
        return {
            "samples": len(self.odom),
            "paired": len(common),
            "real_time_factor": round((len(self.odom) - 1) * 0.02 / wall, 1),
            "odom_to_command_us": _percentiles(lat),
        }


def _start_nodes(tree_root: Path, params: dict, names, tmp: Path, env_extra=None, logs=False):
    """The nodes as processes on ``params``; ``logs``: each one's output in ``tmp/<name>.log``."""
    from wmr_controller.tools.scenario_params import params_file_text  # noqa: PLC0415

    pfile = tmp / "params.yaml"
    pfile.write_text(params_file_text(params))
    exe = tree_root / "install" / "wmr_controller" / "lib" / "wmr_controller"
    env = dict(os.environ, **(env_extra or {}))
    procs = []
    for name in names:
        out = open(tmp / f"{name}.log", "w") if logs else subprocess.DEVNULL  # noqa: SIM115
        procs.append(
            subprocess.Popen(
                [str(exe / name), "--ros-args", "--params-file", str(pfile)],
                env=env,
                stdout=out,
                stderr=subprocess.STDOUT if logs else subprocess.DEVNULL,
            )
        )
        if logs:
            out.close()  # the child has its own copy
    return procs


def _steal_ms() -> float:
    """CPU time stolen from this VM by its host, all CPUs, so far (/proc/stat)."""
    fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
    return int(fields[8]) * 1000 / os.sysconf("SC_CLK_TCK")


def _cpu_seconds(procs) -> list[float] | None:
    """User + system CPU of each process so far (None once one has ended)."""
    out = []
    for p in procs:
        try:
            fields = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            return None
        out.append((int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK"))  # utime+stime
    return out


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            p.send_signal(2)
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()


ROBOT_TIME_LOG = re.compile(r"\[(\d+\.\d+)\] \[plant_sim\]: (robot time starts|finished at)")


def measure_lockstep_processes(
    duration: float, priority: int = 0, tree: str = str(REPO), observer_nice: int = 0
) -> dict:
    """path_publisher, ct_controller, plant_sim and the recorder as processes (``priority``:
    SCHED_FIFO for the loop's critical path, the plant and the controller), observed: a node
    of this process takes /odom and the commands for the odometry-to-command latency. That is
    a fifth process on the same two cores and two deliveries more a sample, which slows the
    loop it measures: its speed and CPU alone are measure_lockstep_alone's. ``observer_nice``:
    every thread of this process (the observer's DDS threads too) that much nicer once the loop
    is started, so that it competes less with what it measures (its figures are the DDS source
    timestamps of the loop's own publications, not when it takes them). No CPU figure: the
    observer takes its messages late, so the samples it has seen between two CPU readings are
    fewer than those run (up to 3 cores' worth a sample in Round 14's runs)."""
    import rclpy  # noqa: PLC0415
    from nodes_harness import executor_with  # noqa: PLC0415

    params = _lockstep_params(duration)
    params["plant_sim"]["min_odom_subscribers"] += 1  # the observer sees every sample
    if priority:
        for name in ("ct_controller", "plant_sim"):
            params[name].update(thread_priority=priority, lock_memory=True)
    domain = next_domain()
    with tempfile.TemporaryDirectory() as tmp:
        params["recorder"]["output"] = str(Path(tmp) / "bag")
        ctx = rclpy.context.Context()
        rclpy.init(context=ctx, domain_id=domain)
        # a history as long as the run: a niced observer may fall behind by 1,000 samples
        # (Round 14: it took 1,802 of 2,001 with 1,000), and the latency would miss those
        samples = round(duration / params["plant_sim"]["sample_period"]) + 1
        observer = _Observer(ctx, depth=samples + 10)
        ex = executor_with(ctx, [observer.node], "single")
        procs = _start_nodes(
            Path(tree), params, LOOP_PROCESSES, Path(tmp), {"ROS_DOMAIN_ID": str(domain)}
        )
        if observer_nice:  # Linux: each thread has its own nice value
            for tid in os.listdir("/proc/self/task"):
                os.setpriority(os.PRIO_PROCESS, int(tid), observer_nice)
        deadline = time.monotonic() + duration * 5 + 60
        try:
            while procs[-1].poll() is None and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
            # the observer (normally scheduled: behind SCHED_FIFO nodes it lags) takes what is
            # still queued for it: every sample of the run, or until 1 s brings nothing new
            expected = samples
            seen, quiet_since = None, time.monotonic()
            while time.monotonic() - quiet_since < 1.0 and (
                len(observer.odom) < expected or len(observer.cmd) < expected - 1
            ):
                ex.spin_once(timeout_sec=0.05)
                if (len(observer.odom), len(observer.cmd)) != seen:
                    seen, quiet_since = (len(observer.odom), len(observer.cmd)), time.monotonic()
        finally:
            _stop(procs)
        out = observer.lockstep_figures()
        out["plant_exit"] = procs[-1].returncode
        ex.shutdown()
        rclpy.shutdown(context=ctx)
    return out


LOOP_PROCESSES = ("recorder", "path_publisher", "ct_controller", "plant_sim")


def _lockstep_params(duration: float) -> dict:
    from wmr_controller.sim.scenario import parse_scenario  # noqa: PLC0415
    from wmr_controller.tools.scenario_params import node_parameters  # noqa: PLC0415

    return node_parameters(parse_scenario(SCENARIO), "lockstep", duration, recording=True)


def _cpu_figures(cpu_before, cpu_after, samples: float) -> dict:
    per = [(b - a) / samples * 1e6 for a, b in zip(cpu_before, cpu_after, strict=True)]
    return {
        "cpu_us_per_sample": round(sum(per)),
        "cpu_us_per_sample_by_process": {
            name: round(us) for name, us in zip(LOOP_PROCESSES, per, strict=True)
        },
    }


def _layout(name: str) -> dict:
    """cpu_affinity by node of the layout ``name`` on this machine's last two CPUs: the run's
    own (scenario_params: the plant and the controller on one CPU, the others on the rest),
    none, or the plant and the controller on different CPUs."""
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        return {}
    a, b = cpus[-2:]
    return {
        "run": {},
        "none": dict.fromkeys(LOOP_PROCESSES, []),
        "pair_split": {
            "plant_sim": [a],
            "path_publisher": [a],
            "ct_controller": [b],
            "recorder": [b],
        },
    }[name]


def measure_lockstep_alone(
    duration: float, tree: str = str(REPO), layout: str = "run", hog: bool = False
) -> dict:
    """The four processes with nothing else on the loop's topics: the real-time factor from
    plant_sim's log (the wall-clock stamps rcutils gives its "robot time starts" and
    "finished at" lines); the CPU of each from /proc when the log says robot time started
    and last before it says it finished, over the samples of that wall time at the run's
    mean rate; the round trip from each /odom's publication to the plant's taking of the
    command answering it, as the plant logs it (a bound from above on the latency).
    ``layout``: the processes' CPUs (``_layout``; "run": as scenario_params lays them out);
    ``hog``: with a busy loop on every core."""
    try:  # the tree measured: one before 2026-12-24 does not log its round trip
        from wmr_controller.runtime.tick_stats import ROUND_TRIP_LOG  # noqa: PLC0415
    except ImportError:
        ROUND_TRIP_LOG = None  # noqa: N806 - the constant of the trees that have it

    params = _lockstep_params(duration)
    for node, cpus in _layout(layout).items():
        params[node]["cpu_affinity"] = cpus
    period = params["plant_sim"]["sample_period"]
    with _hogs(hog), tempfile.TemporaryDirectory() as tmp:
        params["recorder"]["output"] = str(Path(tmp) / "bag")
        env = {"ROS_DOMAIN_ID": str(next_domain())}
        procs = _start_nodes(Path(tree), params, LOOP_PROCESSES, Path(tmp), env, logs=True)
        plant_log = Path(tmp) / "plant_sim.log"
        first = last = None  # (monotonic s, CPU s of the four processes) while robot time runs
        deadline = time.monotonic() + duration * 5 + 60
        try:
            while procs[-1].poll() is None and time.monotonic() < deadline:
                time.sleep(0.02)
                said = {m[2] for m in ROBOT_TIME_LOG.finditer(plant_log.read_text())}
                cpu = _cpu_seconds(procs)
                if cpu is None or "robot time starts" not in said or "finished at" in said:
                    continue
                first = first or (time.monotonic(), cpu)
                last = (time.monotonic(), cpu)
        finally:
            _stop(procs)
        log = plant_log.read_text()
        stamps = {m[2]: float(m[1]) for m in ROBOT_TIME_LOG.finditer(log)}
        round_trip = ROUND_TRIP_LOG and re.search(
            re.escape(ROUND_TRIP_LOG) + r" p50 (\d+) us, p99 (\d+) us, max (\d+) us", log
        )
    if len(stamps) < 2 or not (first and last and last[0] > first[0]):
        code = procs[-1].returncode
        return {"error": f"plant_sim's log has no robot time start and end (exit {code})"}
    wall = stamps["finished at"] - stamps["robot time starts"]
    out = {
        "samples": round(duration / period) + 1,
        "real_time_factor": round(duration / wall, 1),
        "wall_us_per_sample": round(wall / (duration / period) * 1e6),
    }
    out.update(_cpu_figures(first[1], last[1], (last[0] - first[0]) / wall * duration / period))
    if round_trip:  # the plant's /odom publication to its taking of the answer: >= the latency
        out["odom_to_command_round_trip_us"] = dict(
            zip(("p50", "p99", "max"), map(float, round_trip.groups()), strict=True)
        )
    out["plant_exit"] = procs[-1].returncode
    return out


def measure_jitter(duration: float, priority: int, hog: bool, tree: str = str(REPO)) -> dict:
    """Realtime, the three processes: ct_controller's tick jitter (its metrics file)."""
    from wmr_controller.sim.scenario import parse_scenario  # noqa: PLC0415
    from wmr_controller.tools.scenario_params import node_parameters  # noqa: PLC0415

    params = node_parameters(parse_scenario(SCENARIO), "realtime", duration)
    for name in ("ct_controller", "plant_sim"):
        if priority:
            params[name].update(thread_priority=priority, lock_memory=True)
    steal = _steal_ms()
    with _hogs(hog), tempfile.TemporaryDirectory() as tmp:
        metrics = Path(tmp) / "metrics.json"
        params["ct_controller"]["metrics_file"] = str(metrics)
        env = {"ROS_DOMAIN_ID": str(next_domain())}
        names = ("path_publisher", "ct_controller", "plant_sim")
        procs = _start_nodes(Path(tree), params, names, Path(tmp), env)
        try:
            procs[-1].wait(timeout=duration * 5 + 60)
        finally:
            _stop(procs)
        if not metrics.exists():
            return {"error": "no controller metrics"}
        data = json.loads(metrics.read_text())
        return {
            "jitter_ms": data["timing"]["jitter"],
            "samples": data["samples"],
            # time the hypervisor ran something else on our vCPUs: no priority helps there
            "steal_ms_during_run": _steal_ms() - steal,
        }


@contextlib.contextmanager
def _hogs(on: bool):
    """A busy loop on every core while the block runs (``on``)."""
    hogs = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"])
        for _ in range((os.cpu_count() or 1) if on else 0)
    ]
    try:
        yield
    finally:
        for h in hogs:
            h.kill()
            h.wait()


def measure_startup(node: str, tree: str = str(REPO)) -> dict:
    """Process start to the first message of ``node`` on its topic, the rest of what it needs
    stood in by this process: s."""
    import rclpy  # noqa: PLC0415
    from nav_msgs.msg import Odometry  # noqa: PLC0415
    from nodes_harness import executor_with, spin_until  # noqa: PLC0415
    from rclpy.node import Node  # noqa: PLC0415
    from rosgraph_msgs.msg import Clock  # noqa: PLC0415
    from sensor_msgs.msg import TimeReference  # noqa: PLC0415
    from std_msgs.msg import Float64MultiArray  # noqa: PLC0415
    from trajectory_msgs.msg import JointTrajectory  # noqa: PLC0415

    from wmr_controller.nodes.qos import contract_qos  # noqa: PLC0415

    domain = next_domain()
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain)
    me = Node("bench_startup", context=ctx)
    seen = []
    topic, kind = {
        "path_publisher": ("/desired_trajectory", JointTrajectory),
        "ct_controller": (CMD, Float64MultiArray),
        "plant_sim": ("/odom", Odometry),
        "recorder": ("/lockstep/ack", TimeReference),
    }[node]
    qos = contract_qos(topic)
    me.create_subscription(kind, topic, lambda d: seen.append(time.perf_counter()), qos, raw=True)
    # what the node waits for: a command publisher (plant), /odom and /clock publishers (recorder)
    me.create_publisher(Float64MultiArray, CMD, 10)
    odom = me.create_publisher(Odometry, "/odom", contract_qos("/odom"))
    me.create_publisher(Clock, "/clock", 10)
    if node == "path_publisher":  # on the wall clock its first window waits for the robot's /odom
        robot = Odometry()
        robot.pose.pose.orientation.w = 1.0

        def send_odometry():
            robot.header.stamp = me.get_clock().now().to_msg()
            odom.publish(robot)

        me.create_timer(0.02, send_odometry)
    ex = executor_with(ctx, [me], "single")
    params = {
        "path_publisher": {},
        "ct_controller": {},
        "plant_sim": {"min_odom_subscribers": 1},
        "recorder": {"lockstep.participate": True, "topics": ["/odom"], "use_sim_time": True},
    }
    with tempfile.TemporaryDirectory() as tmp:
        if node == "recorder":
            params["recorder"]["output"] = str(Path(tmp) / "bag")
        from wmr_controller.tools.scenario_params import params_file_text  # noqa: PLC0415

        pfile = Path(tmp) / "p.yaml"
        pfile.write_text(params_file_text({node: params[node]}))
        exe = Path(tree) / "install" / "wmr_controller" / "lib" / "wmr_controller" / node
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        spin_until(ex, lambda: False, 0.3)
        start = time.perf_counter()
        proc = subprocess.Popen(
            [str(exe), "--ros-args", "--params-file", str(pfile)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            spin_until(ex, lambda: bool(seen), 30)
        finally:
            _stop([proc])
    ex.shutdown()
    rclpy.shutdown(context=ctx)
    return {"first_message_s": round(seen[0] - start, 3) if seen else None}


LOG_STAMP = re.compile(r"^\[\w+\] \[(\d+\.\d+)\] \[\w+\]: (.*)$")
RUN_NODES = ("recorder", "path_publisher", "ct_controller", "plant_sim")


def run_phases(run: Path, start: float) -> dict:
    """Where a run.sh's seconds went, from its folder: the parameters written, each node's
    first log line (imports and init done), robot time's start and end, the bag closed and the
    report's last plot, each in seconds after run.sh started."""
    out = {}
    if (run / "params.yaml").exists():
        out["params_written"] = (run / "params.yaml").stat().st_mtime - start
    for name in RUN_NODES:
        log = run / "logs" / f"{name}.log"
        lines = log.read_text(errors="replace").splitlines() if log.exists() else []
        stamped = [(float(m[1]), m[2]) for m in map(LOG_STAMP.match, lines) if m]
        if stamped:
            out[f"{name}_up"] = stamped[0][0] - start
        for stamp, text in stamped:
            if name == "plant_sim" and text.startswith("robot time starts"):
                out["robot_time_starts"] = stamp - start
            elif name == "plant_sim" and text.startswith("finished at"):
                out["robot_time_ends"] = stamp - start
            elif name == "recorder" and text.startswith("wrote "):
                out["bag_closed"] = stamp - start
    plots = list((run / "report").glob("*.png"))
    if plots:
        out["report_written"] = max(p.stat().st_mtime for p in plots) - start
    return {k: round(v, 3) for k, v in out.items()}


def measure_run_sh(tree: str = str(REPO)) -> dict:
    """scripts/run.sh (set up already: only its checks run) for the default scenario, 10 s,
    where its seconds went (``run_phases``), and the CPU seconds of all its processes (user and
    system; over the machine's cores, the floor of its wall time)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as tmp:
        env = {k: v for k, v in os.environ.items() if k not in TREE_VARIABLES}
        env["ROS_DOMAIN_ID"] = str(next_domain())
        start, epoch = time.perf_counter(), time.time()
        proc = subprocess.run(
            ["bash", "scripts/run.sh", "--output", str(Path(tmp) / "run")],
            cwd=tree,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        wall = time.perf_counter() - start
        phases = run_phases(Path(tmp) / "run", epoch)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {
        "seconds": round(wall, 2),
        "cpu_s": round(cpu, 2),
        "exit": proc.returncode,
        "phases_s": phases,
    }


# ---- the run -----------------------------------------------------------------------------------
def summarize(rows: list[dict]) -> dict:
    """The median of every number over the repetitions (nested dicts too)."""
    if not rows:
        return {}
    if any("error" in r for r in rows):
        return next(r for r in rows if "error" in r)
    out = {}
    for key, value in max(rows, key=len).items():
        if isinstance(value, dict):
            out[key] = summarize([r[key] for r in rows if isinstance(r.get(key), dict)])
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            values = [r[key] for r in rows if isinstance(r.get(key), (int, float))]
            out[key] = round(statistics.median(values), 3) if values else None
        else:
            out[key] = value
    if len(rows) > 1:
        out["repeats"] = len(rows)
    return out


def alternate(cases: dict, section: str, repeat: int) -> dict:
    """``section`` in each case ({name: (tree, arguments)}), alternately, ``repeat`` times:
    {name: medians}."""
    rows = {name: [] for name in cases}
    for _ in range(repeat):
        for name, (tree, kwargs) in cases.items():
            rows[name].append(run_child(tree, section, **kwargs))
    return {name: summarize(r) for name, r in rows.items()}


def compare(trees, section: str, repeat: int, **kwargs) -> dict:
    """``section`` on each tree, alternately, ``repeat`` times: {tree name: medians}."""
    return alternate({t.name: (t, kwargs) for t in trees}, section, repeat)


LAYOUTS = ("run", "none", "pair_split")  # measure_lockstep_alone's layouts (_layout)


def goals(result: dict) -> dict:
    """Each target beside this tree's figure of the run and whether it is met (the sections
    measured only). The latency: the loop alone has the plant's round trip, a bound from
    above; the observed figures (a fifth process on the loop, SCHED_FIFO or not) are beside."""
    out = {}

    def goal(name, figure, met, **beside):
        if figure is not None:
            out[name] = {"target": TARGETS[name], "figure": figure, "met": met(figure), **beside}

    def ours(section):
        return (result.get(section) or {}).get("working_tree") or {}

    def at_most(limit):
        return lambda v: v <= limit

    one = ours("lockstep_one_process")
    goal("lockstep_us_per_sample_one_process", one.get("cpu_us_per_sample"), at_most(200))
    goal(
        "lockstep_rtf_three_processes_recorded",
        ours("lockstep_processes_recorded").get("real_time_factor"),
        lambda v: v >= 50,
    )
    bound = ours("lockstep_processes_recorded").get("odom_to_command_round_trip_us") or {}
    observed = ours("lockstep_processes_recorded_observed").get("odom_to_command_us") or {}
    niced = ours("lockstep_processes_recorded_observed_niced").get("odom_to_command_us") or {}
    fifo = (result.get("lockstep_processes_recorded_fifo") or {}).get("odom_to_command_us") or {}
    goal(
        "lockstep_latency_p99_us",
        bound.get("p99"),
        at_most(973),
        observed_p99=observed.get("p99"),
        observed_niced_p99=niced.get("p99"),
        observed_fifo_p99=fifo.get("p99"),
    )
    jitter = (result.get("realtime_tick_jitter") or {}).get("hog_fifo") or {}
    goal(
        "realtime_jitter_p99_ms_hog_fifo",
        (jitter.get("jitter_ms") or {}).get("p99_ms"),
        at_most(0.5),
    )
    firsts = {
        node: rows["working_tree"].get("first_message_s")
        for node, rows in (result.get("first_message_s") or {}).items()
    }
    if firsts and None not in firsts.values():
        goal("first_message_s", max(firsts.values()), at_most(1.0), by_node=firsts)
    goal("run_sh_s", ours("run_sh").get("seconds"), at_most(3.0))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (a smoke test)")
    parser.add_argument(
        "--baseline", help="git revision(s), comma-separated, measured alongside the working tree"
    )
    parser.add_argument("--repeat", type=int, default=3, help="repetitions of each figure")
    parser.add_argument(
        "--duration",
        type=float,
        help="robot seconds of each lockstep run (default 20, 5 with --quick): longer runs "
        "average out a loaded machine's noise in the CPU per sample",
    )
    parser.add_argument("--only", default="ceiling,lockstep,jitter,startup")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child_main(json.loads(args.child))))
        return
    sections = set(args.only.split(","))
    duration = args.duration or (5.0 if args.quick else 20.0)
    repeat = 1 if args.quick else args.repeat
    result = {
        "machine_cpus": os.cpu_count(),
        "load_average_at_start": [round(v, 2) for v in os.getloadavg()],
        "scenario_duration_s": duration,
    }
    with tempfile.TemporaryDirectory() as tmp:
        trees = [Tree(REPO, "working_tree")]
        for rev in filter(None, (args.baseline or "").split(",")):
            trees.append(export_tree(rev, Path(tmp)))
        if "ceiling" in sections:
            seconds = 1.0 if args.quick else 3.0
            result["ceiling_ping_pong"] = {
                f"{n}_process{'es' if n > 1 else ''}": summarize(
                    [
                        run_child(trees[0], "ping_pong", processes=n, seconds=seconds)
                        for _ in range(repeat)
                    ]
                )
                for n in (1, 2)
            }
        if "lockstep" in sections:
            result["lockstep_one_process"] = compare(
                trees, "lockstep_in_process", repeat, duration=duration
            )
            # unobserved: the speed and the CPU; observed (a fifth process): the latency
            result["lockstep_processes_recorded"] = compare(
                trees, "lockstep_alone", repeat, duration=duration
            )
            result["lockstep_processes_recorded_observed"] = compare(
                trees, "lockstep_processes", repeat, duration=duration
            )
            # the same with the observer niced 10: what it measures competes less with it
            result["lockstep_processes_recorded_observed_niced"] = compare(
                trees, "lockstep_processes", repeat, duration=duration, observer_nice=10
            )
            # the same with the plant and the controller on SCHED_FIFO (thread_priority 80)
            result["lockstep_processes_recorded_fifo"] = compare(
                trees[:1], "lockstep_processes", repeat, duration=duration, priority=80
            )["working_tree"]
        if "layouts" in sections:  # this tree only: a tree before 2026-12-24 has no layout
            result["lockstep_layouts"] = {
                "hog" if hog else "idle": alternate(
                    {
                        name: (trees[0], {"duration": duration, "hog": hog, "layout": name})
                        for name in LAYOUTS
                    },
                    "lockstep_alone",
                    repeat,
                )
                for hog in (False, True)
            }
        if "jitter" in sections:
            rt = 5.0 if args.quick else 10.0
            result["realtime_tick_jitter"] = {
                f"{'hog' if hog else 'idle'}_{'fifo' if prio else 'normal'}": compare(
                    trees[:1], "jitter", repeat, duration=rt, priority=prio, hog=hog
                )["working_tree"]
                for hog in (False, True)
                for prio in (0, 80)
            }
        if "startup" in sections:
            result["first_message_s"] = {
                node: compare(trees, "startup", repeat, node=node)
                for node in ("path_publisher", "ct_controller", "plant_sim", "recorder")
            }
        if sections & {"startup", "run_sh"}:
            result["run_sh"] = compare(trees, "run_sh", repeat)
    result["load_average_at_end"] = [round(v, 2) for v in os.getloadavg()]
    result["targets"] = TARGETS
    result["goals"] = goals(result)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
