"""scenario_params: a scenario's node parameters as a params file rcl can read."""

import pytest
import yaml

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.tools.scenario_params import (
    apply_parameter_files,
    node_parameters,
    params_file_text,
)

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


@pytest.mark.parametrize(
    ("cpus", "critical", "others"),
    [((0, 1), [1], [0]), ((3, 1, 2, 0), [3], [0, 1, 2]), ((5, 7), [7], [5])],
)
def test_a_lockstep_run_puts_the_plant_and_the_controller_on_one_cpu_the_rest_elsewhere(
    cpus, critical, others
):
    """The two that take the CPU in turn share one; nothing else may run there."""
    scenario = load_scenario(SCENARIO)
    params = node_parameters(scenario, "lockstep", recording=True, live=True, cpus=cpus)
    affinity = {node: values["cpu_affinity"] for node, values in params.items()}
    assert affinity == {
        "plant_sim": critical,
        "ct_controller": critical,
        "path_publisher": others,
        "recorder": others,
        "foxglove_bridge": others,
    }
    assert set(critical).isdisjoint(others) and set(critical) | set(others) == set(cpus)


@pytest.mark.parametrize(("mode", "cpus"), [("lockstep", (0,)), ("realtime", (0, 1))])
def test_one_cpu_or_a_clocked_run_leaves_the_affinity_alone(mode, cpus):
    """On one CPU there is nothing to lay out; realtime and fast runs are not a hand-off."""
    params = node_parameters(load_scenario(SCENARIO), mode, recording=True, cpus=cpus)
    assert all("cpu_affinity" not in values for values in params.values())


@pytest.mark.parametrize("recording", [True, False])
def test_the_affinity_off_file_undoes_the_layout_recorded_or_not(recording):
    """Its recorder section is checked but not used by a run with no recorder."""
    scenario = load_scenario(SCENARIO)
    params = node_parameters(scenario, "lockstep", recording=recording, live=True, cpus=(0, 1))
    out = apply_parameter_files(params, [CONFIG_DIR / "cpu_affinity_off.yaml"])
    assert set(out) == set(params) and all(v["cpu_affinity"] == [] for v in out.values())


def test_a_params_file_naming_an_unknown_node_or_a_bad_value_is_refused(tmp_path):
    params = node_parameters(load_scenario(SCENARIO), "lockstep", cpus=(0, 1))
    for text, why in (
        (
            "plant_simm: {ros__parameters: {duration: 1.0}}",
            r"plant_simm: unknown node of this run \(nearest valid name: plant_sim\)",
        ),
        ("recorder: {ros__parameters: {cpu_affinity: [-2]}}", r"recorder: cpu_affinity\[0\]"),
    ):
        path = tmp_path / "bad.yaml"
        path.write_text(text)
        with pytest.raises(ConfigError, match=why):
            apply_parameter_files(params, [path])
