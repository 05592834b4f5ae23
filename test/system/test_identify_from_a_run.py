"""``identify`` on a bag recorded through the processes: the altered Bearcat III driven by the
excitation reference in lockstep (scripts/run_closed_loop.sh), its parameters recovered from
/joint_states and /odom alone, and the file written loads as a robot file."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import fresh_domain_id

from wmr_controller.model import identification as ident
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.tools import identify

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "run_closed_loop.sh"
SCENARIO = REPO / "config" / "identification" / "excitation.yaml"
INSTALL = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller"

pytestmark = pytest.mark.skipif(
    not (INSTALL / "plant_sim").exists(), reason="no colcon install: run scripts/setup.sh"
)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("excitation") / "run"
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    command = ["bash", str(SCRIPT), "--scenario", str(SCENARIO), "--duration", "60"]
    proc = subprocess.run(
        [*command, "--output", str(out)],
        env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out / "bag"


def test_identify_recovers_the_plant_from_the_bag(recording, tmp_path, capsys):
    plant = load_scenario(SCENARIO).plant
    truth = ident.reduced_parameters(plant)
    output = tmp_path / "id"
    assert identify.main([str(recording), "--output", str(output), "--no-plots"]) == 0
    report = json.loads((output / "identification.json").read_text())
    theta = np.array([report["theta"][n] for n in ident.THETA_NAMES])
    assert np.all(np.abs(theta / truth - 1.0) < 0.005), theta / truth - 1.0
    # the file written is a robot file, and its robot has the plant's reduced parameters
    robot = robot_from_parameter_file(output / "robot.yaml")
    assert np.allclose(ident.reduced_parameters(robot), theta, rtol=1e-12)
    assert robot.mass == pytest.approx(plant.mass, rel=0.005)  # J fixed at the nominal 0.18
    valid = report["validation"]
    assert valid["identified"]["free_run"]["v"] < 0.01 * valid["nominal"]["free_run"]["v"]
    assert "condition" in capsys.readouterr().out


@pytest.mark.parametrize("seed", [1, 2])
def test_noisy_odometry_from_the_bag_within_3_percent(recording, seed):
    """The bag's twists with Gaussian noise of 1 % of their peak added (what a real robot's
    odometry gives), read and fitted as the tool does."""
    plant = load_scenario(SCENARIO).plant
    truth = ident.reduced_parameters(plant)
    warnings = []
    samples = identify.read_samples(
        recording, "/joint_states", "/odom", "left_wheel_joint", "right_wheel_joint", warnings
    )
    noisy = samples.with_noise(
        0.01 * np.abs(samples.v).max(), 0.01 * np.abs(samples.omega).max(), seed
    )
    result = ident.identify(noisy, plant.wheel_radius, 0.5 * plant.wheel_separation)
    assert np.all(np.abs(result.theta / truth - 1.0) < 0.03)
    assert np.all(np.abs(result.theta - truth) < 3.0 * result.standard_error)
    assert warnings == []


def test_identify_refuses_bad_input_in_one_line(recording, tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "keep.txt").write_text("mine")
    assert identify.main([str(recording), "--output", str(taken)]) == 2
    assert (taken / "keep.txt").read_text() == "mine"  # nothing lost
    assert (
        identify.main([str(recording), "--odom", "/nothing", "--output", str(tmp_path / "a")]) == 2
    )
    assert (
        identify.main([str(recording), "--fix", "colour=3", "--output", str(tmp_path / "b")]) == 2
    )
    lines = [line for line in capsys.readouterr().err.splitlines() if line]
    assert len(lines) == 3 and all(line.startswith("identify: ") for line in lines), lines
    assert "not empty" in lines[0] and "/nothing" in lines[1] and "--fix" in lines[2]
