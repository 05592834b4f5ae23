"""scenario_params --planner: a planner takes part in a lockstep run (docs/nodes.md,
"Lockstep handshake"): plant_sim waits for it, path_publisher handles every sample's plans."""

import pytest
import yaml

from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.tools.scenario_params import main

SCENARIO = CONFIG_DIR / "paper" / "pd_digital_case1.yaml"


def written(tmp_path, *args):
    out = tmp_path / "params.yaml"
    assert main([str(SCENARIO), "--output", str(out), *args]) == 0
    return {node: v["ros__parameters"] for node, v in yaml.safe_load(out.read_text()).items()}


@pytest.mark.parametrize("planner", ["nav_client", "my_planner"])
def test_a_planner_is_a_participant_and_path_publisher_handles_each_sample(tmp_path, planner):
    alone = written(tmp_path / "alone")
    params = written(tmp_path / "with", "--planner", planner)
    plant = params["plant_sim"]
    assert plant["lockstep.participants"] == [*alone["plant_sim"]["lockstep.participants"], planner]
    assert plant["min_odom_subscribers"] == alone["plant_sim"]["min_odom_subscribers"] + 1
    assert alone["path_publisher"]["lockstep.lag"] > 0.0
    assert params["path_publisher"]["lockstep.lag"] == 0.0
    # nav_client gets its parameters here; a planner of one's own brings its own
    assert ("nav_client" in params) == (planner == "nav_client")
    if planner == "nav_client":
        client = params["nav_client"]
        assert client["lockstep.participate"] is True and client["use_sim_time"] is True
        assert client["robot.cg_offset"] == params["path_publisher"]["robot.cg_offset"]


def test_a_params_file_for_nav_client_is_checked_by_its_spec(tmp_path, capsys):
    good = tmp_path / "good.yaml"
    good.write_text("nav_client:\n  ros__parameters:\n    source: grid_5cm\n    period: 0.5\n")
    params = written(tmp_path, "--planner", "nav_client", "--params-file", str(good))
    assert params["nav_client"]["source"] == "grid_5cm" and params["nav_client"]["period"] == 0.5
    bad = tmp_path / "bad.yaml"
    bad.write_text("nav_client:\n  ros__parameters:\n    period: -1.0\n")
    out = tmp_path / "refused.yaml"
    args = [str(SCENARIO), "--output", str(out), "--planner", "nav_client"]
    assert main([*args, "--params-file", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nav_client" in err[0] and "period" in err[0], err
    assert not out.exists()
