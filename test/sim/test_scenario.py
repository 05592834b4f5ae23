"""Scenario files: every paper scenario loads; bad files name the offending field."""

import copy
from pathlib import Path

import pytest

from wmr_controller.common.errors import ConfigError
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.sim.closed_loop import simulate
from wmr_controller.sim.scenario import load_scenario, parse_scenario
from wmr_controller.tools.experiment import main as experiment

CONFIG = Path(__file__).resolve().parents[2] / "config"
GOOD = {
    "controller": {
        "type": "pd_digital",
        "gains": {a: {"p": 2.0, "d": 1.0} for a in ("x", "y", "theta")},
        "sample_period": 0.02,
    },
    "trajectory": {"type": "sinusoid", "c": 0.01},
    "duration": 1.0,
}


def with_change(path: str, value):
    data = copy.deepcopy(GOOD)
    keys = path.split(".")
    node = data
    for key in keys[:-1]:
        node = node[key]
    if value is KeyError:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return data


@pytest.mark.parametrize(
    "path",
    sorted((CONFIG / "paper").glob("*.yaml")) + sorted((CONFIG / "controllers").glob("*.yaml")),
    ids=lambda p: p.stem,
)
def test_shipped_scenarios_load(path):
    scenario = load_scenario(path)
    assert scenario.duration > 0 and scenario.law() is not None


@pytest.mark.parametrize(
    "path,value,match",
    [
        ("controller.type", "lqr", r"controller\.type: unknown 'lqr'"),
        ("controller.gains.x.p", -1.0, r"controller\.gains\.x\.p: must be >= 0"),
        ("controller.gains.y", [1.0, 2.0], r"controller\.gains\.y: expected a mapping of d, p"),
        ("controller.sample_period", 0.0, r"controller\.sample_period"),
        ("controller.sample_period", -0.02, r"controller\.sample_period"),
        ("controller.kp", 1.0, r"controller\.kp: renamed gains\.<axis>\.p"),
        ("trajectory.type", "spiral", r"trajectory\.type: unknown 'spiral'"),
        ("trajectory.c", KeyError, r"trajectory\.c: missing"),
        ("trajectory.c", float("nan"), r"trajectory\.c"),
        ("duration", 0.0, r"duration: must be > 0"),
        ("duration", KeyError, r"duration: missing"),
        ("controller", KeyError, r"controller\.type: missing"),
        ("integration_step", -0.001, r"integration_step: must be >= 1e-06"),
        ("initial_state", {"x": float("inf")}, r"initial_state\.x: must be finite"),
        ("robot", {"mass": 150.0}, r"robot\.inertia_z: missing"),
    ],
)
def test_bad_scenarios_name_the_field(path, value, match):
    with pytest.raises(ConfigError, match=match):
        parse_scenario(with_change(path, value), CONFIG)


@pytest.mark.parametrize(
    "path,value,match",
    [  # an unknown key is a warning (test_scenario_spec.py), with strict an error
        ("controller.gains.x.i", 1.0, r"controller\.gains\.x\.i: unknown scenario key"),
        ("initial_state", {"z": 1.0}, r"initial_state\.z: unknown scenario key"),
        ("speed", 1.0, r"speed: unknown scenario key"),
    ],
)
def test_unknown_keys_with_strict_name_the_field(path, value, match):
    with pytest.raises(ConfigError, match=match):
        parse_scenario(with_change(path, value), CONFIG, strict=True)


def test_integration_step_must_divide_the_sample_period():
    with pytest.raises(ConfigError, match="integration_step: 0.003 must divide the sample period"):
        parse_scenario({**GOOD, "integration_step": 0.003}, CONFIG)
    scenario = parse_scenario(GOOD, CONFIG)
    with pytest.raises(ConfigError, match="integration_step"):
        simulate(
            DiffDriveModel(scenario.plant),
            scenario.law(),
            scenario.trajectory(),
            1.0,
            0.003,
        )


@pytest.mark.parametrize(
    "text,match",
    [
        ("controller: [unclosed", "not valid YAML at line"),
        ("- just\n- a list\n", "mapping"),
        ("controller: {type: pd_ct}\n", "trajectory.type: missing"),
        ("", "expected a mapping"),
    ],
)
def test_malformed_or_incomplete_files_are_one_line_errors(tmp_path, capsys, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert experiment([str(path), "--output", str(tmp_path / "out"), "--no-plots"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and match in err


def test_missing_file_is_one_line_error(tmp_path, capsys):
    assert experiment([str(tmp_path / "nope.yaml")]) == 2
    assert "not found" in capsys.readouterr().err
