"""The distributed engine: the same report in process, on one and on two local workers and on
a cluster started from the shell; a worker killed mid-sweep costs only its chunk; an
unreachable scheduler is one line; the progress bar; tune's results kept on the engine."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cloudpickle
import numpy as np
import pytest
import yaml

from wmr_controller.common.errors import ConfigError
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.tools import sweep as cli
from wmr_controller.tools import tune
from wmr_controller.tuning import sweep_file, sweep_run
from wmr_controller.tuning.engine import Engine, ProgressBar, scheduler_address

pytestmark = pytest.mark.process("starts Dask schedulers and worker processes")
ROOT = Path(__file__).resolve().parents[2]
SCENARIO = """\
name: engine_case
robot: bearcat_iii.yaml
controller:
  type: pd_digital
  sample_period: 0.02
  gains: {x: {p: 4.0, d: 4.0}, y: {p: 4.0, d: 4.0}, theta: {p: 4.0, d: 4.0}}
trajectory: {type: figure_eight, size: 2.0, peak_speed: 0.5}
duration: 3.0
initial_state: {x: 0.07071068, y: 0.07071068, theta: 0.78539816, v: 0.0, omega: 0.0}
"""
DISTRIBUTION = """\
count: 30
seed: 11
integration_step: 0.005
chunk_size: 8
worst_cases: 2
vary:
  mass: {uniform: [-0.2, 0.2]}
  cg_offset: {normal: [0.0, 0.02], clip: [-0.04, 0.04]}
  max_wheel_torque: {uniform: [-0.5, 0.0]}
  initial_y: {normal: [0.0, 0.05]}
  noise_position: {uniform: [0.0, 0.002]}
  latency: {uniform: [0.0, 0.03]}
  sample_jitter: {uniform: [0.0, 0.015]}
"""
cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers need not import tests


@pytest.fixture
def files(tmp_path):
    scenario, dist = tmp_path / "engine_case.yaml", tmp_path / "dist.yaml"
    scenario.write_text(SCENARIO)
    dist.write_text(DISTRIBUTION)
    return scenario, dist


def sweep_dir(files, out, *engine):
    scenario, dist = files
    argv = [str(scenario), "--distribution", str(dist), "--output", str(out), "--quiet"]
    assert cli.main([*argv, *engine]) == 0
    return out


def result_of(out: Path) -> dict:
    """The report without its run section (engine, timing) and every worst-case file."""
    report = json.loads((out / "report.json").read_text())
    report.pop("run")
    files = {p.name: p.read_bytes() for p in sorted((out / "worst").iterdir())}
    return {"report": report, "files": files}


def test_same_report_in_process_and_on_one_and_two_local_workers(files, tmp_path):
    results = {}
    engines = {"in": ["--in-process"], "one": ["--workers", "1"], "two": ["--workers", "2"]}
    for name, engine in engines.items():
        out = sweep_dir(files, tmp_path / name, *engine, "--no-plots")
        results[name] = result_of(out)
        run = json.loads((out / "report.json").read_text())["run"]
        assert run["workers"] == {"in": 1, "one": 1, "two": 2}[name] and run["chunks"] == 4
    assert results["in"] == results["one"] == results["two"]
    assert results["in"]["report"]["scenarios"][0]["variations"] == 30


def test_progress_bar_counts_chunks_with_an_eta(files, tmp_path, capsys):
    scenario, dist = files
    argv = [str(scenario), "--distribution", str(dist), "--output", str(tmp_path / "o")]
    assert cli.main([*argv, "--in-process", "--no-plots"]) == 0
    err = capsys.readouterr().err
    assert "chunks 0/4" in err and "chunks 4/4" in err and "ETA" in err
    bar = ProgressBar("x", stream=__import__("io").StringIO())
    bar(0, 4)
    bar(2, 4)
    assert "chunks 2/4" in bar.stream.getvalue() and "ETA" in bar.stream.getvalue()


class LoggedChunk:
    """evaluate_chunk that leaves start/end marks (pid, chunk) in a folder."""

    def __init__(self, folder):
        self.folder = str(folder)

    def __call__(self, task):
        mark = f"{task[2]}-{os.getpid()}-{time.monotonic_ns()}"
        Path(self.folder, mark + ".start").touch()
        result = sweep_run.evaluate_chunk(task)
        Path(self.folder, mark + ".end").touch()
        return result, os.getpid()


def marks(folder):
    """[(chunk i0, pid, key, finished, start ns)] of every execution started (CLOCK_MONOTONIC
    is one clock for every process of the machine)."""
    out = []
    for start in Path(folder).glob("*.start"):
        i0, pid, ns = start.stem.split("-")
        done = start.with_suffix(".end").exists()
        out.append((int(i0), int(pid), start.stem, done, int(ns)))
    return out


def test_a_worker_killed_mid_sweep_costs_only_its_chunk(files, tmp_path):
    scenario, _ = files
    scenario.write_text(SCENARIO.replace("duration: 3.0", "duration: 12.0"))
    data = yaml.safe_load(DISTRIBUTION)
    data.update(count=1600, chunk_size=200)  # 8 chunks of ~0.3 s (more under load)
    spec = sweep_file.parse_spec(data)
    case = sweep_run.prepare_case(load_scenario(scenario), spec, "engine_case")
    tasks = sweep_run.chunk_tasks([case], spec)
    expected = [sweep_run.evaluate_chunk(t) for t in tasks]
    log = tmp_path / "log"
    log.mkdir()
    killed = {}

    def kill_one_in_flight(done, total):
        if done != 1 or killed:
            return
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:  # a worker that has just started a chunk
            now = time.monotonic_ns()
            running = [m for m in marks(log) if not m[3] and now - m[4] < 50_000_000]
            if running:
                killed.update(pid=running[0][1], chunk=running[0][0])
                os.kill(running[0][1], signal.SIGKILL)
                return
            time.sleep(0.01)

    with Engine(workers=2) as engine:
        out = engine.map(LoggedChunk(log), tasks, kill_one_in_flight)
    assert killed, "no chunk was in flight to kill"
    results, pids = [r for r, _ in out], [p for _, p in out]
    for got, want in zip(results, expected, strict=True):  # the same numbers, bit for bit
        for key in want:
            np.testing.assert_array_equal(got[key], want[key])
    runs = marks(log)
    lost = [m for m in runs if m[1] == killed["pid"] and not m[3]]
    assert [m[0] for m in lost] == [killed["chunk"]]  # it was inside exactly that chunk
    assert pids[[t[2] for t in tasks].index(killed["chunk"])] != killed["pid"]  # rerun elsewhere
    # Only the killed chunk ran twice (a result finished but not yet fetched may be the other).
    assert len(runs) - len(tasks) <= 2
    assert sum(1 for m in runs if m[0] == killed["chunk"]) == 2


def wait_for(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def test_cluster_started_from_the_shell_gives_the_same_report(files, tmp_path):
    """`dask scheduler` and two `dask worker` processes, as on real hosts; `sweep --scheduler`
    (the installed executable, with the source tree first on its path) runs on them."""
    env = dict(os.environ, PYTHONPATH=f"{ROOT}:{os.environ.get('PYTHONPATH', '')}")
    bin_dir = Path(sys.executable).parent
    sched_file = tmp_path / "scheduler.json"
    procs = [
        subprocess.Popen(
            [bin_dir / "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", sched_file],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
    ]  # fmt: skip
    try:
        # dask writes the file in place: it exists, empty, before its JSON is in it
        wait_for(lambda: scheduler_address(sched_file), 60, "the scheduler file's address")
        address = scheduler_address(sched_file)
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [bin_dir / "dask", "worker", address, "--nthreads", "1", "--nworkers", "1",
                     "--no-dashboard"],
                    env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                )
            )  # fmt: skip
        with Engine(scheduler=address) as engine:
            wait_for(lambda: engine.worker_count() == 2, 90, "two workers")
        scenario, dist = files
        exe = ROOT / "install" / "wmr_controller" / "lib" / "wmr_controller" / "sweep"
        out = tmp_path / "cluster"
        done = subprocess.run(
            [exe, scenario, "--distribution", dist, "--output", out, "--scheduler", address,
             "--quiet", "--no-plots"],
            env=env, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        run = json.loads((out / "report.json").read_text())["run"]
        assert run["mode"] == "scheduler" and run["workers"] == 2 and run["address"] == address
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    local = sweep_dir(files, tmp_path / "local", "--in-process", "--no-plots")
    assert result_of(out) == result_of(local)


def test_unreachable_scheduler_is_one_config_error_within_the_timeout():
    start = time.monotonic()
    with pytest.raises(ConfigError, match=r"^--scheduler: cannot connect to tcp://127\.0\.0\.1:9"):
        Engine(scheduler="tcp://127.0.0.1:9", connect_timeout=2.0).start()
    assert time.monotonic() - start < 60.0
    with pytest.raises(ConfigError, match="neither an address nor a file"):
        Engine(scheduler="no-such-file").start()
    with pytest.raises(ConfigError, match="--workers: not with --scheduler"):
        Engine(scheduler="tcp://x:1", workers=2)


SHORT_TUNE = """\
name: short_case
robot: bearcat_iii.yaml
controller:
  type: pd_digital
  sample_period: 0.02
  gains: {x: {p: 2.0, d: 1.0}, y: {p: 2.0, d: 1.0}, theta: {p: 2.0, d: 1.0}}
trajectory: {type: sinusoid, c: 0.01}
duration: 2.0
initial_state: {x: 0.0, y: 0.01, theta: 0.0, v: 0.0, omega: 0.0}
"""


def test_tune_on_the_engine_writes_the_file_of_the_single_batch_search(tmp_path):
    """Chunks of candidates in process and on two workers give the file byte for byte that
    one batched evaluation per generation (the search before the engine) gives."""
    path = tmp_path / "short_case.yaml"
    path.write_text(SHORT_TUNE)
    fast = ["--candidates", "40", "--generations", "3", "--variations", "4", "--quiet"]
    fast += ["--law", "pid_ct", "--chunk-candidates", "16"]
    engines = {
        "single": ["--chunk-candidates", "0", "--in-process"],  # one batch per generation
        "in": ["--in-process"],  # chunks of 16 candidates, one after another
        "two": ["--workers", "2"],  # chunks of 16 candidates on a local cluster
    }
    files = {}
    for name, engine in engines.items():
        out = tmp_path / f"{name}.yaml"
        assert tune.main([str(path), "--output", str(out), *fast, *engine]) == 0
        files[name] = out.read_bytes()
    assert files["single"] == files["in"] == files["two"]


def test_a_scheduler_file_gives_its_address_only_once_written(tmp_path):
    """dask creates the scheduler file, then writes its JSON: missing, empty or half written,
    it has no address yet (the shell-cluster test once read it empty)."""
    path = tmp_path / "scheduler.json"
    assert scheduler_address(path) is None
    for partial in ("", '{"address": "tcp://127.0', '{"type": "Scheduler"}'):
        path.write_text(partial)
        assert scheduler_address(path) is None, partial
    path.write_text(json.dumps({"type": "Scheduler", "address": "tcp://127.0.0.1:4242"}))
    assert scheduler_address(path) == "tcp://127.0.0.1:4242"
