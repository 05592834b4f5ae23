"""One sample period for the loop, through the nodes in-process: a ct_controller with another
sample_period than plant_sim's is refused by the plant in fast and realtime, with a warning
naming both periods, and the robot gets no torque from it; with the same period every command
is taken."""

import pytest

pytest.importorskip("rclpy")

from nodes_harness import executor_with, make_nodes, spin_until  # noqa: E402

from wmr_controller.sim.scenario import load_scenario  # noqa: E402
from wmr_controller.tools.scenario_params import node_parameters  # noqa: E402


class Lines:
    """Stands in for the plant's warnings logger."""

    def __init__(self):
        self.lines = []

    def warning(self, text):
        self.lines.append(text)


def run(ros_context, clock: str, controller_period: float):
    params = node_parameters(load_scenario("paper/pd_digital_case1"), clock, 1.0)
    params["plant_sim"]["min_odom_subscribers"] = 1
    params["ct_controller"]["sample_period"] = controller_period
    nodes = make_nodes(ros_context, params)
    plant = nodes["plant_sim"]
    plant.warnings.logger = Lines()
    executor = executor_with(ros_context, nodes.values())
    try:
        assert spin_until(executor, lambda: plant.finished, 60.0), "the run did not finish"
    finally:
        executor.shutdown()
        for node in nodes.values():
            node.destroy_node()
    return plant


@pytest.mark.timeout(120)
@pytest.mark.parametrize("clock", ["fast", "realtime"])
def test_a_controller_with_another_sample_period_is_refused_naming_both(ros_context, clock):
    plant = run(ros_context, clock, 0.04)
    refused = plant.core.off_grid.get("ct_controller", 0)
    assert refused > 0 and plant.sim.accepted == 0
    text = (
        "command refused: ct_controller samples every 0.04 s, plant_sim every 0.02 s "
        "(sample_period): the loop has one sample period"
    )
    assert any(line.startswith(text) for line in plant.warnings.logger.lines)
    assert plant.warnings.counts["off_grid_command"] == refused


@pytest.mark.timeout(120)
def test_with_one_sample_period_every_command_is_taken_in_fast(ros_context):
    plant = run(ros_context, "fast", 0.02)
    assert plant.core.off_grid == {} and plant.sim.accepted > 10
