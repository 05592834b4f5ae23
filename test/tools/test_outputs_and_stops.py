"""Nothing lost, nothing silent (issue 33, items 2, 7, 8 for experiment, tune, sweep,
scenario_params): no output is replaced without --force, an unusable output folder is refused
before the work, Ctrl-C is one line (no Dask traceback, no worker left), a closed pipe ends
--help quietly, sweep says what it does after its chunks, and experiment on a sweep's worst
case shows the law's period."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import fresh_domain_id

from wmr_controller.laws.parameters import axis_gains
from wmr_controller.tools import experiment, scenario_params, sweep, tune
from wmr_controller.tuning import sweep_run

REPO = Path(__file__).resolve().parents[2]
TOOLS = REPO / "wmr_controller" / "tools"
PREFIX = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller"
SHORT = {
    "name": "short",
    "controller": {
        "type": "pd_digital",
        "gains": axis_gains(kp=4.0, kv=4.0),
        "sample_period": 0.02,
    },
    "trajectory": {"type": "figure_eight", "size": 2.0, "peak_speed": 0.5},
    "duration": 1.0,
    "integration_step": 0.005,
    "initial_state": {"x": 0.07071068, "y": 0.07071068, "theta": 0.78539816},
}
DISTRIBUTION = """\
count: 6
seed: 2
chunk_size: 3
worst_cases: 1
vary:
  mass: {uniform: [-0.2, 0.2]}
  latency: {uniform: [0.0, 0.01]}
"""
FAST_TUNE = ["--candidates", "4", "--generations", "1", "--variations", "2", "--quiet"]


@pytest.fixture
def files(tmp_path):
    scenario, dist = tmp_path / "short.yaml", tmp_path / "dist.yaml"
    scenario.write_text(yaml.safe_dump(SHORT))
    dist.write_text(DISTRIBUTION)
    return scenario, dist


def err_lines(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if line.strip()]


# ---- no output replaced without --force ------------------------------------------------------
def test_tune_leaves_an_existing_output_unchanged_unless_forced(files, tmp_path, capsys):
    scenario, _ = files
    out = tmp_path / "f"
    out.write_text("hello\n")
    argv = [str(scenario), "--output", str(out), "--in-process", *FAST_TUNE]
    assert tune.main(argv) == 2
    assert err_lines(capsys) == [f"tune: --output: {out} exists (--force replaces it)"]
    assert out.read_text() == "hello\n"
    assert tune.main([*argv, "--force"]) == 0
    assert out.read_text().startswith("# ct_controller gains found by `tune`")
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".f")] == []  # no temp left


def test_experiment_and_scenario_params_leave_their_outputs_unless_forced(files, tmp_path, capsys):
    scenario, _ = files
    folder = tmp_path / "run"
    argv = [str(scenario), "--output", str(folder), "--no-plots"]
    assert experiment.main(argv) == 0
    before = (folder / "metrics.json").read_bytes()
    capsys.readouterr()
    assert experiment.main(argv) == 2
    assert "is not empty (--force replaces" in err_lines(capsys)[0]
    assert (folder / "metrics.json").read_bytes() == before
    assert experiment.main([*argv, "--force"]) == 0
    params = tmp_path / "params.yaml"
    params.write_text("mine\n")
    assert scenario_params.main([str(scenario), "--output", str(params)]) == 2
    assert params.read_text() == "mine\n"
    assert scenario_params.main([str(scenario), "--output", str(params), "--force"]) == 0
    assert "ct_controller" in yaml.safe_load(params.read_text())


def test_sweep_replaces_a_previous_result_only_with_force(files, tmp_path, capsys):
    scenario, dist = files
    out = tmp_path / "s"
    argv = [str(scenario), "--distribution", str(dist), "--output", str(out), "--in-process"]
    assert sweep.main([*argv, "--quiet", "--no-plots"]) == 0
    before = (out / "report.json").read_bytes()
    capsys.readouterr()
    assert sweep.main([*argv, "--quiet", "--no-plots"]) == 2
    assert err_lines(capsys) == [
        f"sweep: --output: {out} holds a previous sweep result (--force replaces it)"
    ]
    assert (out / "report.json").read_bytes() == before
    assert sweep.main([*argv, "--quiet", "--no-plots", "--force", "--seed", "3"]) == 0
    assert json.loads((out / "report.json").read_text())["distribution"]["seed"] == 3


@pytest.mark.parametrize("where", ["/proc/no/such/dir", "a_file/out"])
def test_sweep_into_an_unusable_folder_fails_before_the_work(files, tmp_path, capsys, monkeypatch,
                                                              where):  # fmt: skip
    scenario, dist = files
    (tmp_path / "a_file").write_text("")
    out = where if where.startswith("/") else str(tmp_path / where)

    def no_work(task):
        raise AssertionError("a chunk was evaluated")

    monkeypatch.setattr(sweep_run, "evaluate_chunk", no_work)
    argv = [str(scenario), "--distribution", str(dist), "--output", out, "--in-process"]
    assert sweep.main(argv) == 2
    lines = err_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("sweep: --output: "), lines


# ---- what is shown -----------------------------------------------------------------------------
def test_sweep_says_each_step_after_its_chunks_and_experiment_shows_the_laws_period(
    files, tmp_path, capsys
):
    scenario, dist = files
    out = tmp_path / "s"
    argv = [str(scenario), "--distribution", str(dist), "--output", str(out), "--in-process"]
    assert sweep.main(argv) == 0
    err = capsys.readouterr().err
    assert (
        "sweep: short: pd_digital at T = 0.02 s, integration step 0.005 s (the scenario's)" in err
    )
    assert "sweep: short: statistics of 6 variations, the nominal run" in err
    assert "sweep: short: 1 worst cases rerun through experiment's loop and plotted" in err
    report = json.loads((out / "report.json").read_text())
    worst = out / report["scenarios"][0]["worst"][0]["file"]
    assert "actuation_delay" in worst.read_text()  # the law runs every step in experiment
    assert experiment.main([str(worst), "--output", str(tmp_path / "e"), "--no-plots"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert "control period 20 ms" in first and "integration step 5 ms" in first, first


TOOL_MODULES = sorted(
    f"wmr_controller.tools.{p.stem}" for p in TOOLS.glob("*.py") if "def main(" in p.read_text()
)


@pytest.mark.parametrize("module", TOOL_MODULES)
def test_help_into_a_closed_pipe_ends_quietly(module):
    """``tool --help | head``: the reader is gone before the help is written."""
    read, write = os.pipe()
    os.close(read)
    env = dict(os.environ, PYTHONPATH=f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    proc = subprocess.run(
        [sys.executable, "-m", module, "--help"], stdout=write, stderr=subprocess.PIPE,
        text=True, timeout=120, env=env,
    )  # fmt: skip
    os.close(write)
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr
    assert proc.returncode == 0, proc.stderr


# ---- Ctrl-C ------------------------------------------------------------------------------------
def ctrl_c(command, delay, cwd):
    """The command started as a terminal starts it (its own process group, SIGINT at its
    default), Ctrl-C'd after ``delay`` s (SIGINT to the whole group): (exit code, stderr
    lines, seconds it took to end)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    proc = subprocess.Popen(
        command, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    time.sleep(delay)
    if proc.poll() is not None:  # the moment this test is about never came
        pytest.fail(f"{command[0]} ended (exit {proc.returncode}) before its Ctrl-C at {delay} s")
    os.killpg(proc.pid, signal.SIGINT)
    start = time.monotonic()
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    took = time.monotonic() - start
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:  # every worker of its group ends with it
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail(f"{command[0]}: processes of its group outlived it")
    lines = [line.strip() for line in err.replace("\r", "\n").splitlines() if line.strip()]
    return proc.returncode, lines, took


@pytest.mark.timeout(300)
@pytest.mark.parametrize("delay", [0.3, 3.0, 7.0])
@pytest.mark.parametrize("tool", ["sweep", "tune"])
def test_ctrl_c_of_tune_and_sweep_is_one_line_at_any_moment(tool, delay, tmp_path):
    """While it imports (0.3 s), while its local cluster starts (~3 s) or while it computes:
    one line, exit 130, nothing written, no worker left."""
    exe = PREFIX / tool
    if not exe.exists():
        pytest.skip(f"{exe} missing: run bash scripts/setup.sh")
    dist = tmp_path / "dist.yaml"  # far more work than 7 s on any machine: it never ends first
    dist.write_text(
        "count: 100000\nseed: 1\nchunk_size: 500\nvary: {mass: {uniform: [-0.2, 0.2]}}\n"
    )
    out = tmp_path / "out"
    args = {
        "sweep": ["pd_digital_case1", "--distribution", str(dist), "--output", str(out)],
        "tune": ["pd_digital_case1", "--output", str(out)],
    }[tool]
    code, lines, took = ctrl_c([str(exe), *args, "--workers", "1"], delay, tmp_path)
    assert code == 130, lines
    assert not any("Traceback" in line or "distributed" in line for line in lines), lines
    stops = [line for line in lines if "interrupted (Ctrl-C)" in line]
    assert len(stops) == 1 and stops[0].startswith(f"{tool}: "), lines
    others = [line for line in lines if line not in stops]
    assert all(line.startswith(f"{tool}") for line in others), lines  # its own lines only
    assert not out.exists()
    assert took < 30.0
