"""One answer per input (issue 30's one spec, issue 33's item 6): the same bad value is refused
with the same line by experiment, tune, sweep, scenario_params (what
scripts/run_closed_loop.sh runs first, tried through the script too) and by the nodes that
take it as a parameter; and a value one of them accepts, each accepts."""

import os
import subprocess
from pathlib import Path

import pytest
import yaml
from conftest import fresh_domain_id

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import flatten, unflatten
from wmr_controller.laws.parameters import axis_gains
from wmr_controller.tools import experiment, scenario_params, sweep, tune

REPO = Path(__file__).resolve().parents[2]
GOOD = {
    "name": "one_answer",
    "controller": {
        "type": "pd_digital",
        "gains": axis_gains(kp=2.0, kv=1.0),
        "sample_period": 0.02,
    },
    "trajectory": {"type": "sinusoid", "c": 0.01},
    "duration": 1.0,
    "integration_step": 0.001,
    "initial_state": {"x": 0.0, "y": 0.01, "theta": 0.0},
}
DISTRIBUTION = (
    "count: 4\nseed: 0\nchunk_size: 4\nworst_cases: 1\nvary: {mass: {uniform: [-0.1, 0.1]}}\n"
)
# name: (what the scenario changes, the reason every tool gives, the nodes that take it as a
# parameter: {node: (parameters, the reason the node gives)})
CASES = {
    "integration_step above its range": (
        {"integration_step": 0.2},
        "integration_step: must be <= 0.1, got 0.2",
        {"plant_sim": ({"integration_step": 0.2}, "integration_step: must be <= 0.1, got 0.2")},
    ),
    "sample_period above its range": (
        {"controller.sample_period": 20.0},
        "controller.sample_period: must be <= 10, got 20.0",
        {"ct_controller": ({"sample_period": 20.0}, "sample_period: must be <= 10, got 20.0")},
    ),
    "a gain above its range": (
        {"controller.gains.x.p": 2e6},
        "controller.gains.x.p: must be <= 1e+06, got 2000000.0",
        {"ct_controller": ({"gains.x.p": 2e6}, "gains.x.p: must be <= 1e+06, got 2000000.0")},
    ),
    "a negative gain": (
        {"controller.gains.y.d": -1.0},
        "controller.gains.y.d: must be >= 0, got -1.0",
        {"ct_controller": ({"gains.y.d": -1.0}, "gains.y.d: must be >= 0, got -1.0")},
    ),
    "T not whole integration steps": (
        {"controller.sample_period": 0.0215},
        "integration_step: 0.001 must divide the sample period 0.0215 into whole steps",
        {
            "plant_sim": (
                {"sample_period": 0.0215},
                "integration_step: 0.001 must divide the sample period 0.0215 into whole steps",
            )
        },
    ),
    "a duration of fewer than 2 samples": (
        {"duration": 0.001},
        "duration: 0.001 s is shorter than one sample period (0.02 s): a run needs at least 2 "
        "samples",
        {},
    ),
    "metrics_from at the end": (
        {"metrics_from": 1.0},
        "metrics_from: 1 s is not before the end of the run (duration 1 s): no sample would be "
        "measured",
        {},
    ),
}


def scenario_file(folder: Path, changes: dict) -> Path:
    data = unflatten({**flatten(GOOD), **changes})
    path = folder / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def entry_points(path: Path, folder: Path) -> dict:
    """{tool: (main, argv)} of every tool that reads a scenario."""
    dist = folder / "dist.yaml"
    dist.write_text(DISTRIBUTION)
    return {
        "experiment": (experiment.main, [str(path), "--output", str(folder / "e"), "--no-plots"]),
        "tune": (
            tune.main,
            [
                str(path),
                "--output",
                str(folder / "t.yaml"),
                "--quiet",
                "--in-process",
                "--candidates",
                "4",
                "--generations",
                "1",
                "--variations",
                "1",
            ],
        ),  # fmt: skip
        "sweep": (
            sweep.main,
            [
                str(path),
                "--distribution",
                str(dist),
                "--output",
                str(folder / "s"),
                "--quiet",
                "--in-process",
                "--no-plots",
            ],
        ),  # fmt: skip
        "scenario_params": (
            scenario_params.main,
            [str(path), "--output", str(folder / "p.yaml")],
        ),
    }


def one_line(capsys) -> str:
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


@pytest.mark.parametrize("case", list(CASES))
def test_every_tool_refuses_the_same_value_with_the_same_line(case, tmp_path, capsys):
    changes, reason, _ = CASES[case]
    path = scenario_file(tmp_path, changes)
    for prog, (main, argv) in entry_points(path, tmp_path).items():
        assert main(argv) == 2, prog
        assert one_line(capsys) == f"{prog}: {reason}", prog
    assert not any(p.name in ("e", "s", "t.yaml", "p.yaml") for p in tmp_path.iterdir())


def test_every_tool_accepts_the_good_scenario(tmp_path, capsys):
    path = scenario_file(tmp_path, {})
    for prog, (main, argv) in entry_points(path, tmp_path).items():
        assert main(argv) == 0, (prog, capsys.readouterr().err)


@pytest.mark.parametrize(
    ("option", "value", "reason"),
    [
        ("--integration-step", "0.2", "--integration-step: must be <= 0.1, got 0.2"),
        (
            "--integration-step",
            "0.003",
            "integration_step: 0.003 must divide the sample period 0.02 into whole steps",
        ),
    ],
)
def test_tune_and_sweep_refuse_a_bad_step_option_alike(option, value, reason, tmp_path, capsys):
    path = scenario_file(tmp_path, {})
    points = entry_points(path, tmp_path)
    for prog in ("tune", "sweep"):
        main, argv = points[prog]
        assert main([*argv, option, value]) == 2
        assert one_line(capsys) == f"{prog}: {reason}"


@pytest.mark.parametrize("value", ["0.001", "0.03"])
def test_a_duration_option_is_checked_as_the_scenarios_duration(value, tmp_path, capsys):
    path = scenario_file(tmp_path, {})
    points = entry_points(path, tmp_path)
    lines = []
    for prog in ("experiment", "scenario_params"):
        main, argv = points[prog]
        assert main([*argv, "--duration", value]) == 2
        lines.append(one_line(capsys).removeprefix(f"{prog}: "))
    assert lines[0] == lines[1] and lines[0].startswith(f"--duration: {value} s is ")


@pytest.mark.parametrize("case", [name for name, (_, _, nodes) in CASES.items() if nodes], ids=str)
def test_the_nodes_refuse_the_same_value_in_the_same_words(case, ros_context):
    from nodes_harness import NODE_CLASSES, overrides

    _, reason, nodes = CASES[case]
    for node, (params, node_reason) in nodes.items():
        with pytest.raises(ConfigError) as info:
            NODE_CLASSES[node](context=ros_context, parameter_overrides=overrides(params))
        assert str(info.value) == node_reason
        # the same reason as the file's, the key named as each input names it
        assert reason.split(": ", 1)[1] == node_reason.split(": ", 1)[1]


@pytest.mark.timeout(300)
def test_run_closed_loop_refuses_them_before_any_node_starts(tmp_path):
    """Through the script (it runs scenario_params first): exit 2 with the same line, no run
    folder, for every case (T = 0.0215 at h = 0.001 ran 467 samples before)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    for name, (changes, reason, _) in CASES.items():
        folder = tmp_path / name.replace(" ", "_")
        folder.mkdir()
        path = scenario_file(folder, changes)
        proc = subprocess.run(
            ["bash", str(REPO / "scripts" / "run_closed_loop.sh"), "--scenario", str(path),
             "--output", str(folder / "run"), "--no-record"],
            capture_output=True, text=True, timeout=120, env=env,
        )  # fmt: skip
        assert proc.returncode == 2, (name, proc.stderr)
        assert f"scenario_params: {reason}" in proc.stderr.splitlines(), (name, proc.stderr)
        assert not (folder / "run").exists()
