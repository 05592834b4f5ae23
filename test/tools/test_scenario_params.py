"""scenario_params: a scenario's node parameters as a params file rcl can read."""

import pytest
import yaml

from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.tools.scenario_params import node_parameters, params_file_text

SCENARIO = CONFIG_DIR / "paper" / "pd_digital_case1.yaml"


@pytest.mark.parametrize("mode", ["lockstep", "fast", "realtime"])
def test_the_params_file_has_no_yaml_alias_and_reads_back(mode):
    """rcl refuses YAML aliases ("Will not support aliasing"): a recorded run gives two nodes
    equal lists (lockstep.readers, in every clock mode), written out in full each time."""
    params = node_parameters(load_scenario(SCENARIO), mode, recording=True)
    text = params_file_text(params)
    assert "&id" not in text and "*id" not in text
    back = yaml.safe_load(text)
    assert back == {node: {"ros__parameters": values} for node, values in params.items()}
    readers = [back[n]["ros__parameters"].get("lockstep.readers") for n in back]
    assert readers.count(["recorder"]) == 2
