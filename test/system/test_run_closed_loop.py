"""scripts/run_closed_loop.sh: three processes (plus the recorder), clean stop, metrics.

The digital PD cases of the paper run through the nodes in lockstep, recorded to a bag; the
bag report's numbers equal the offline simulator's at the sample instants.
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import fresh_domain_id

from wmr_controller.sim.closed_loop import run_scenario
from wmr_controller.sim.metrics import tracking_metrics
from wmr_controller.sim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "run_closed_loop.sh"
INSTALL = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller"

pytestmark = pytest.mark.skipif(
    not (INSTALL / "plant_sim").exists(), reason="no colcon install: run scripts/setup.sh"
)


def run_script(tmp_path, *args, timeout=120):
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    proc = subprocess.run(
        ["bash", str(SCRIPT), "--output", str(tmp_path), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    leftovers = subprocess.run(
        ["pgrep", "-f", f"params-file {tmp_path}/params.yaml"], capture_output=True, text=True
    ).stdout.split()
    assert not leftovers, f"orphan processes {leftovers}"
    return proc


def offline_sample_metrics(scenario_file, duration):
    scenario = load_scenario(scenario_file)
    result = run_scenario(scenario, duration)
    ratio = round(result.control_period / result.integration_step)
    return tracking_metrics(result.t[::ratio], result.error[::ratio])


@pytest.mark.timeout(180)
@pytest.mark.parametrize("scenario", ["pd_digital_case1.yaml", "pd_digital_case4.yaml"])
def test_lockstep_run_recorded_report_equals_offline(tmp_path, scenario):
    path = REPO / "config" / "paper" / scenario
    proc = run_script(tmp_path, "--scenario", str(path), "--duration", "4", "--clock", "lockstep")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "max|e|" in proc.stdout
    controller = json.loads((tmp_path / "controller_metrics.json").read_text())
    report = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert controller["samples"] == report["samples"] == 201
    assert controller["zero_torque_samples"] == 0
    expected = offline_sample_metrics(path, 4.0)
    for source in (controller["metrics"], report["metrics"]):
        for axis, values in expected.items():
            for key in ("max_abs", "min", "max", "rms"):
                assert source[axis][key] == pytest.approx(values[key], abs=1e-9), (axis, key)
    for png in ("tracking_errors.png", "desired_vs_actual.png", "xy_path.png"):
        assert (tmp_path / "report" / png).stat().st_size > 1000
    assert (tmp_path / "bag" / "metadata.yaml").exists()
    if scenario == "pd_digital_case1.yaml":
        check_replay(tmp_path / "bag")


def check_replay(bag):
    """Replay as regression: the same gains give the same torques; another gain does not."""
    from wmr_controller.tools.replay_check import main as replay_check  # noqa: PLC0415

    assert replay_check([str(bag)]) == 0
    assert replay_check([str(bag), "--set", "gains.y.p:=5.0"]) == 1


@pytest.mark.timeout(120)
def test_realtime_run_of_a_few_seconds_tracks(tmp_path):
    path = REPO / "config" / "controllers" / "figure_eight_pd_digital.yaml"
    proc = run_script(
        tmp_path, "--scenario", str(path), "--duration", "3", "--clock", "realtime", "--no-record"
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = json.loads((tmp_path / "controller_metrics.json").read_text())
    # 3 s of robot time at 50 Hz on the wall clock: each tick of the controller's timer either
    # ran a sample on fresh odometry or was one the loaded machine made it skip (counted)
    ran = data["samples"] - data["zero_torque_samples"]
    assert ran + data["timing"]["missed_ticks"] >= 0.9 * 3.0 / 0.02 and ran > 0.5 * 3.0 / 0.02
    errors = np.array([data["metrics"][a]["max_abs"] for a in ("x", "y", "theta")])
    assert np.all(np.isfinite(errors)) and errors.max() < 0.5


def test_bad_option_is_one_line_and_exit_2(tmp_path):
    proc = subprocess.run(
        ["bash", str(SCRIPT), "--clock", "warp"], capture_output=True, text=True, timeout=30
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "--clock" in proc.stderr
