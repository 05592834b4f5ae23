"""Robot-steps per second of a sweep: in process, on a local cluster of 1 and 2 workers, and on
a scheduler with two workers started as separate processes (as ``dask scheduler`` / ``dask
worker`` on real hosts); the per-chunk cost and overhead; a 10^6-variation projection.

    python bench/bench_sweep.py [--count 8192] [--chunk-size 1024] [--workers-projected 100]
                                [--skip-shell]

All modes run the same chunks of config/sweeps/bearcat_robustness.yaml's first scenario (the
in-process run is the baseline, in the same run). Cluster start-up is timed apart from the
sweep. The overhead per chunk is measured by mapping empty tasks on the 2-worker cluster and
by comparing the clustered wall time with the in-process chunk cost.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.tuning import sweep_file, sweep_run
from wmr_controller.tuning.engine import Engine, scheduler_address

ROOT = Path(__file__).resolve().parent.parent


def _noop(task):
    return task


def timed_chunks(tasks):
    """In process, chunk by chunk: (wall s, per-chunk s list)."""
    per = []
    for t in tasks:
        start = time.perf_counter()
        sweep_run.evaluate_chunk(t)
        per.append(time.perf_counter() - start)
    return sum(per), per


def timed_engine(engine, tasks, workers, noop_tasks=0):
    """Start-up (cluster up, ``workers`` joined), warm-up (one small chunk per worker: imports),
    then the sweep's chunks; seconds."""
    start = time.perf_counter()
    engine.start()
    engine.client.wait_for_workers(workers, timeout=90)
    startup = time.perf_counter() - start
    case, spec = tasks[0][0], tasks[0][1]
    start = time.perf_counter()
    engine.map(sweep_run.evaluate_chunk, [(case, spec, 0, 8)] * workers)
    warmup = time.perf_counter() - start
    start = time.perf_counter()
    engine.map(sweep_run.evaluate_chunk, tasks)
    wall = time.perf_counter() - start
    out = {"startup_s": round(startup, 2), "warmup_s": round(warmup, 2), "wall_s": round(wall, 3)}
    out["workers"] = engine.worker_count()
    if noop_tasks:
        start = time.perf_counter()
        engine.map(_noop, list(range(noop_tasks)))
        out["empty_task_overhead_ms"] = round(1e3 * (time.perf_counter() - start) / noop_tasks, 2)
    return out


def shell_cluster(env, tmp):
    """A scheduler and two single-threaded workers as separate processes; (procs, address)."""
    bin_dir = Path(sys.executable).parent
    sched_file = Path(tmp) / "scheduler.json"
    quiet = {"env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    cmd = [bin_dir / "dask", "scheduler", "--host", "127.0.0.1", "--port", "0"]
    procs = [subprocess.Popen([*cmd, "--no-dashboard", "--scheduler-file", sched_file], **quiet)]
    deadline = time.monotonic() + 60
    while scheduler_address(sched_file) is None and time.monotonic() < deadline:
        time.sleep(0.1)  # the file exists, empty, before its JSON is written
    address = scheduler_address(sched_file)
    if address is None:
        raise RuntimeError(f"dask scheduler: no address in {sched_file} after 60 s")
    for _ in range(2):
        cmd = [bin_dir / "dask", "worker", address, "--nthreads", "1", "--nworkers", "1"]
        procs.append(subprocess.Popen([*cmd, "--no-dashboard"], **quiet))
    return procs, address


def stop(procs):
    for p in reversed(procs):
        p.send_signal(signal.SIGTERM)
    for p in reversed(procs):
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=8192)
    p.add_argument("--chunk-size", type=int, default=1024)
    p.add_argument("--workers-projected", type=int, default=100)
    p.add_argument("--variations-projected", type=int, default=1_000_000)
    p.add_argument("--skip-shell", action="store_true")
    args = p.parse_args(argv)
    spec = sweep_file.load_spec(CONFIG_DIR / "sweeps" / "bearcat_robustness.yaml")
    spec = sweep_file.with_overrides(spec, count=args.count, chunk_size=args.chunk_size)
    source = spec.scenarios[0]
    case = sweep_run.prepare_case(load_scenario(source), spec, source)
    tasks = sweep_run.chunk_tasks([case], spec)
    steps = round(case.scenario.duration / case.step) * spec.count
    sweep_run.evaluate_chunk((case, spec, 0, 8))  # imports and caches warm
    wall, per = timed_chunks(tasks)
    out = {
        "load_average_1min_at_start": round(os.getloadavg()[0], 2),
        "cores": os.cpu_count(),
        "scenario": f"{source} ({case.scenario.duration:g} s, T = {case.period:g} s, "
        f"h = {case.step:g} s, {len(spec.vary)} varied quantities)",
        "variations": spec.count,
        "chunk_size": spec.chunk_size,
        "chunks": len(tasks),
        "robot_steps": steps,
        "in_process": {"wall_s": round(wall, 3), "robot_steps_per_s": round(steps / wall)},
        "chunk_cost_s": {"mean": round(sum(per) / len(per), 3), "max": round(max(per), 3)},
    }
    for n in (1, 2):
        engine = Engine(workers=n)
        try:
            r = timed_engine(engine, tasks, n, noop_tasks=200 if n == 2 else 0)
        finally:
            engine.close()
        r["robot_steps_per_s"] = round(steps / r["wall_s"])
        r["speedup_vs_in_process"] = round(wall / r["wall_s"], 2)
        out[f"local_{n}_workers"] = r
    if not args.skip_shell:
        env = dict(os.environ, PYTHONPATH=f"{ROOT}:{os.environ.get('PYTHONPATH', '')}")
        with tempfile.TemporaryDirectory() as tmp:
            procs, address = shell_cluster(env, tmp)
            engine = Engine(scheduler=address)
            try:
                r = timed_engine(engine, tasks, 2)
            finally:
                engine.close()
                stop(procs)
        r["robot_steps_per_s"] = round(steps / r["wall_s"])
        r["speedup_vs_in_process"] = round(wall / r["wall_s"], 2)
        out["shell_scheduler_2_workers"] = r
    # Projection: per-chunk cost c on one core of this machine, overhead o per chunk measured
    # on the 2-worker cluster (wall x workers / chunks - c, at least the empty-task cost).
    c = sum(per) / len(per)
    two = out["local_2_workers"]
    dispatch = two["empty_task_overhead_ms"] / 1e3  # scheduler round trip of one task
    seen = max(two["wall_s"] * 2 / len(tasks) - c, dispatch)  # incl. contention on 2 cores
    n_var, w = args.variations_projected, args.workers_projected
    n_chunks = math.ceil(n_var / spec.chunk_size)
    rounds = math.ceil(n_chunks / w)
    result_mb = n_var * 19 * 8 / 1e6  # 19 float64 per variation come back to the client
    out["projection"] = {
        "variations": n_var,
        "workers": w,
        "chunks": n_chunks,
        "per_chunk_cost_s": round(c, 3),
        "per_chunk_dispatch_overhead_s": round(dispatch, 4),
        "per_chunk_overhead_seen_here_s": round(seen, 4),
        "rounds_of_chunks": rounds,
        "sweep_s": round(rounds * (c + dispatch), 1),
        "sweep_s_with_overhead_seen_here": round(rounds * (c + seen), 1),
        "single_core_in_process_s": round(n_chunks * c, 1),
        "results_to_client_mb": round(result_mb, 1),
        "note": "one scenario of this size; cluster start-up (s) and the client's aggregation "
        "(concatenation, quantiles: < 1 s for 10^6) not included",
    }
    out["load_average_1min_at_end"] = round(os.getloadavg()[0], 2)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
